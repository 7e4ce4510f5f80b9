#pragma once

// Every limit of the service, with the defaults main.cc documents in --help and the README.

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <string>

namespace citypose::server {

struct ServerOptions {
  std::string listen_address = "0.0.0.0";
  uint16_t port = 8080;  // 0: an ephemeral port (tests); HttpServer::port() says which
  int io_threads = 2;
  // Open connections beyond this are answered 503 and closed at once: idle keep-alive clients
  // must not run the process out of file descriptors (at EMFILE nobody is served).
  size_t max_connections = 1024;
  int workers = 0;                           // estimator threads; 0: one per core
  size_t queue_capacity = 16;                // localize jobs waiting for a worker before 503
  size_t max_header_bytes = 16 * 1024;       // larger: 431
  size_t max_body_bytes = size_t{32} << 20;  // larger: 413, decided from Content-Length
  int64_t max_image_pixels = 50'000'000;     // decoded width * height
  int max_image_side = 30'000;               // pixels, either side
  std::chrono::milliseconds header_timeout{10'000};  // first byte to end of headers
  std::chrono::milliseconds body_timeout{60'000};    // end of headers to end of body
  std::chrono::milliseconds write_timeout{30'000};   // one response
  std::chrono::milliseconds idle_timeout{60'000};    // keep-alive wait for the next request
  int default_deadline_ms = 10'000;                  // when options.deadlineMs is absent
  int max_deadline_ms = 60'000;                      // options.deadlineMs above this is 400
  int retry_after_seconds = 1;                       // Retry-After on 503
  double drain_seconds = 20.0;                       // SIGTERM: how long in-flight work may finish
  double max_buildings_radius_m = 500.0;             // /v1/buildings radiusM limit
  std::string api_keys_file;                         // empty: no authentication
  std::string map_path;
  bool access_log = true;  // one JSON line per request on stderr
};

}  // namespace citypose::server
