#include "client/localize_client.h"

#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <charconv>
#include <chrono>
#include <cstdio>
#include <optional>
#include <random>

namespace citypose::client {
namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = asio::ip::tcp;

std::string RandomBoundary() {
  std::random_device device;
  std::mt19937_64 rng(device());
  static constexpr char kHex[] = "0123456789abcdef";
  std::string b = "citypose-";
  for (int i = 0; i < 24; ++i) b += kHex[rng() % 16];
  return b;
}

}  // namespace

StatusOr<ServerUrl> ParseServerUrl(std::string_view url) {
  std::string_view rest = url;
  if (rest.starts_with("https://")) {
    return InvalidArgumentError("https is not supported by citypose-client (" + std::string(url) +
                                "): talk to the server directly, or through a local proxy");
  }
  if (rest.starts_with("http://")) rest.remove_prefix(7);
  if (rest.find("://") != std::string_view::npos) {
    return InvalidArgumentError("unsupported URL scheme in '" + std::string(url) + "'");
  }
  ServerUrl out;
  const size_t slash = rest.find('/');
  std::string_view authority = rest.substr(0, slash);
  if (slash != std::string_view::npos) {
    std::string_view path = rest.substr(slash);
    while (!path.empty() && path.back() == '/') path.remove_suffix(1);
    out.path_prefix = std::string(path);
  }
  if (authority.empty()) return InvalidArgumentError("no host in URL '" + std::string(url) + "'");
  if (authority.front() == '[') {  // [IPv6]:port
    const size_t close = authority.find(']');
    if (close == std::string_view::npos) {
      return InvalidArgumentError("unterminated IPv6 address in '" + std::string(url) + "'");
    }
    out.host = std::string(authority.substr(1, close - 1));
    authority.remove_prefix(close + 1);
    if (!authority.empty() && authority.front() != ':') {
      return InvalidArgumentError("bad port in URL '" + std::string(url) + "'");
    }
  } else {
    const size_t colon = authority.rfind(':');
    out.host = std::string(authority.substr(0, colon));
    authority = colon == std::string_view::npos ? std::string_view() : authority.substr(colon);
  }
  if (!authority.empty()) {
    const std::string_view port = authority.substr(1);
    int value = 0;
    const auto [end, ec] = std::from_chars(port.data(), port.data() + port.size(), value);
    if (ec != std::errc() || end != port.data() + port.size() || value < 1 || value > 65535) {
      return InvalidArgumentError("bad port in URL '" + std::string(url) + "'");
    }
    out.port = std::string(port);
  }
  if (out.host.empty()) return InvalidArgumentError("no host in URL '" + std::string(url) + "'");
  return out;
}

std::string LocalizeMultipartBody(std::string_view request_json, std::string_view image,
                                  std::string_view image_content_type, std::string_view boundary) {
  const std::string_view filename = image_content_type == "image/png" ? "photo.png" : "photo.jpg";
  std::string body;
  body.reserve(request_json.size() + image.size() + 512);
  body += "--";
  body += boundary;
  body += "\r\nContent-Disposition: form-data; name=\"request\"\r\n";
  body += "Content-Type: application/json\r\n\r\n";
  body += request_json;
  body += "\r\n--";
  body += boundary;
  body += "\r\nContent-Disposition: form-data; name=\"image\"; filename=\"";
  body += filename;
  body += "\"\r\nContent-Type: ";
  body += image_content_type;
  body += "\r\n\r\n";
  body += image;
  body += "\r\n--";
  body += boundary;
  body += "--\r\n";
  return body;
}

namespace {

// One request, one answer, on a fresh connection. Asynchronous operations on one thread, run for
// at most the timeout: Beast's own timeouts only apply to asynchronous calls.
StatusOr<HttpAnswer> Exchange(const ServerUrl& url, http::request<http::string_body> request,
                              const LocalizeCallOptions& options) {
  if (options.timeout_ms <= 0) return InvalidArgumentError("timeout must be positive");
  // RFC 7230: an IPv6 literal goes in brackets in the Host header.
  const bool ipv6 = url.host.find(':') != std::string::npos;
  request.set(http::field::host, (ipv6 ? "[" + url.host + "]" : url.host) + ":" + url.port);
  request.set(http::field::user_agent, "citypose-client");
  request.set(http::field::accept, "application/json");
  if (!options.api_key.empty()) {
    request.set(http::field::authorization, "Bearer " + options.api_key);
  }
  if (!options.request_id.empty()) request.set("X-Request-Id", options.request_id);
  request.prepare_payload();

  asio::io_context io;
  tcp::resolver resolver(io);
  beast::tcp_stream stream(io);
  beast::flat_buffer buffer;
  http::response_parser<http::string_body> parser;
  parser.body_limit(64 * 1024 * 1024);
  beast::error_code failure;
  std::string failed_step;
  bool done = false;
  const auto start = std::chrono::steady_clock::now();
  const auto deadline = start + std::chrono::milliseconds(options.timeout_ms);
  auto fail = [&](const char* step, beast::error_code ec) {
    failure = ec;
    failed_step = step;
  };
  resolver.async_resolve(
      url.host, url.port, [&](beast::error_code ec, tcp::resolver::results_type endpoints) {
        if (ec) return fail("resolving", ec);
        stream.expires_at(deadline);
        stream.async_connect(endpoints, [&](beast::error_code ec2, const tcp::endpoint&) {
          if (ec2) return fail("connecting to", ec2);
          http::async_write(stream, request, [&](beast::error_code ec3, size_t) {
            if (ec3) return fail("sending to", ec3);
            http::async_read(stream, buffer, parser, [&](beast::error_code ec4, size_t) {
              if (ec4) return fail("reading the answer of", ec4);
              done = true;
            });
          });
        });
      });
  io.run_until(deadline);
  const std::string where = url.host + ":" + url.port;
  if (!done && (failed_step.empty() || failure == beast::error::timeout)) {
    return DeadlineExceededError("no answer from " + where + " within " +
                                 std::to_string(options.timeout_ms) + " ms" +
                                 (failed_step.empty() ? "" : " (" + failed_step + " it)"));
  }
  if (!done) {
    // An HTTP parse error (not a dropped connection) means the peer is not a citypose server.
    if (failure.category() == http::make_error_code(http::error::bad_version).category() &&
        failure != http::error::end_of_stream) {
      return InternalError("malformed HTTP answer from " + where + ": " + failure.message());
    }
    return UnavailableError(failed_step + " " + where + " failed: " + failure.message());
  }
  beast::error_code ignored;
  stream.socket().shutdown(tcp::socket::shutdown_both, ignored);
  const http::response<http::string_body>& response = parser.get();
  HttpAnswer answer;
  answer.status = static_cast<int>(response.result_int());
  answer.content_type = std::string(response[http::field::content_type]);
  answer.request_id = std::string(response["X-Request-Id"]);
  answer.retry_after = std::string(response[http::field::retry_after]);
  answer.body = response.body();
  answer.elapsed_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return answer;
}

}  // namespace

StatusOr<HttpAnswer> PostLocalize(const ServerUrl& url, std::string_view request_json,
                                  std::string_view image, std::string_view image_content_type,
                                  const LocalizeCallOptions& options) {
  std::string boundary = RandomBoundary();
  while (request_json.find(boundary) != std::string_view::npos ||
         image.find(boundary) != std::string_view::npos) {
    boundary = RandomBoundary();
  }
  http::request<http::string_body> request{http::verb::post, url.path_prefix + "/v1/localize", 11};
  request.set(http::field::content_type, "multipart/form-data; boundary=" + boundary);
  request.body() = LocalizeMultipartBody(request_json, image, image_content_type, boundary);
  return Exchange(url, std::move(request), options);
}

StatusOr<HttpAnswer> GetBuildings(const ServerUrl& url, double latitude_deg, double longitude_deg,
                                  double radius_m, const LocalizeCallOptions& options) {
  char query[160];
  std::snprintf(query, sizeof(query), "/v1/buildings?lat=%.8f&lon=%.8f&radiusM=%.1f", latitude_deg,
                longitude_deg, radius_m);
  http::request<http::string_body> request{http::verb::get, url.path_prefix + query, 11};
  return Exchange(url, std::move(request), options);
}

}  // namespace citypose::client
