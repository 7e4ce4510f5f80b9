#pragma once

// A deliberately small blocking HTTP/1.1 client over POSIX sockets for the integration tests.
// It is not Beast on purpose: it must be able to misbehave (send half a body, lie about
// Content-Length, hang up mid-request) and it costs nothing to compile.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace citypose::testing {

struct HttpReply {
  int status = 0;
  std::vector<std::pair<std::string, std::string>> headers;
  std::string body;
  // Case-insensitive; empty when absent.
  std::string Header(std::string_view name) const;
};

using Headers = std::vector<std::pair<std::string, std::string>>;

// "METHOD target HTTP/1.1" with Host, the given headers and, when `body` is not empty or
// `content_length` says so, Content-Length (the real size unless overridden).
std::string BuildRequest(std::string_view method, std::string_view target, const Headers& headers,
                         std::string_view body, std::optional<size_t> content_length = {});

class HttpConnection {
 public:
  HttpConnection() = default;
  ~HttpConnection();
  HttpConnection(const HttpConnection&) = delete;
  HttpConnection& operator=(const HttpConnection&) = delete;

  bool Connect(uint16_t port);
  bool Send(std::string_view bytes);
  // Reads one response (a "100 Continue" is a response too). nullopt on timeout or close.
  // `no_body`: the answer to a HEAD request, whose Content-Length announces a body that is not
  // sent.
  std::optional<HttpReply> Read(int timeout_ms = 15000, bool no_body = false);
  // True when the server closes the connection within the timeout.
  bool WaitForClose(int timeout_ms);
  void Close();
  bool connected() const { return fd_ >= 0; }

 private:
  bool Fill(int timeout_ms);

  int fd_ = -1;
  std::string buffer_;
};

// Connect, send one request, read one response, close.
std::optional<HttpReply> Fetch(uint16_t port, std::string_view method, std::string_view target,
                               const Headers& headers = {}, std::string_view body = "");

// A multipart/form-data body with the given parts: name, filename (may be empty),
// content type, bytes.
struct FormPart {
  std::string name;
  std::string filename;
  std::string content_type;
  std::string data;
};
std::string MultipartBody(const std::vector<FormPart>& parts, const std::string& boundary);

}  // namespace citypose::testing
