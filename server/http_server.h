#pragma once

// The HTTP/1.1 front end (Boost.Beast, asynchronous, keep-alive) on its own I/O threads. This
// header is Beast-free on purpose: http_server.cc is the only translation unit that includes
// Beast (25-35 s and ~1 GB to compile), and it changes rarely. Everything about what a request
// means lives in Service.
//
// Per connection: idle timeout while waiting for a request's first byte, header timeout until
// the headers are complete, body timeout for the body, write timeout per response; each is
// re-armed per operation. Header size over the limit is 431; a body whose Content-Length is
// over the limit is 413 before any of it is read (and chunked bodies stop at the limit);
// "Expect: 100-continue" gets "100 Continue" only once the headers were accepted. While a
// request runs on a worker the connection watches its socket, so a client that disconnects
// cancels its estimate. X-Request-Id is accepted (1-128 of [A-Za-z0-9._:-]) or generated,
// echoed, and written into one JSON access-log line per request.

#include <chrono>
#include <cstdint>
#include <memory>

#include "core/base/status.h"
#include "server/server_options.h"
#include "server/service.h"

namespace citypose::server {

class HttpServer {
 public:
  // Neither is owned; both must outlive the server.
  HttpServer(const ServerOptions& options, Service* service, Metrics* metrics);
  ~HttpServer();

  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  // Binds, listens and starts the I/O threads. Unavailable when the address cannot be bound.
  Status Start();
  // The bound port (useful with port 0).
  uint16_t port() const;

  // Graceful stop: the service turns not-ready, the listener closes, requests already read
  // finish (their responses are written, with Connection: close) for up to `drain`; then
  // what is left is cancelled, connections are closed and the I/O threads joined. Returns
  // true when everything in flight finished within `drain`. Idempotent.
  bool Shutdown(std::chrono::milliseconds drain);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace citypose::server
