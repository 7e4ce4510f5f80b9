// The only translation unit with Beast in it (see http_server.h for why).

#include "server/http_server.h"

#include <atomic>
#include <boost/asio/dispatch.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/strand.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <cstdio>
#include <ctime>
#include <future>
#include <mutex>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <thread>
#include <utility>  // before Asio (GCC 12 + Boost 1.74)
#include <vector>

namespace citypose::server {
namespace {

namespace beast = boost::beast;
namespace http = beast::http;
namespace net = boost::asio;
using tcp = net::ip::tcp;
using Clock = std::chrono::steady_clock;

constexpr std::string_view kContinue = "HTTP/1.1 100 Continue\r\n\r\n";
// After refusing a request whose body is still arriving, keep reading (and dropping) it this
// long before closing, so the client reads our response instead of a connection reset.
constexpr auto kLingerTime = std::chrono::seconds(2);

bool ValidRequestId(std::string_view id) {
  if (id.empty() || id.size() > 128) return false;
  for (char c : id) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '.' || c == '_' || c == ':' || c == '-';
    if (!ok) return false;
  }
  return true;
}

std::string NewRequestId() {
  thread_local std::mt19937_64 rng{std::random_device{}()};
  char buffer[33];
  std::snprintf(buffer, sizeof(buffer), "%016llx%016llx", static_cast<unsigned long long>(rng()),
                static_cast<unsigned long long>(rng()));
  return buffer;
}

// Status line and headers of `response` on a Beast message (any body type).
template <class Message>
void FillHeader(const HttpResponse& response, const std::string& request_id, bool close,
                Message* res) {
  res->version(11);
  res->result(static_cast<unsigned>(response.status));
  res->set(http::field::server, "citypose");
  res->set(http::field::content_type, response.content_type);
  res->set("X-Request-Id", request_id);
  for (const auto& [name, value] : response.headers) res->set(name, value);
  res->keep_alive(!close);
}

std::string UtcNow() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  const auto ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()) % 1000;
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buffer[96];
  std::snprintf(buffer, sizeof(buffer), "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec,
                static_cast<int>(ms.count()));
  return buffer;
}

std::mutex g_log_mutex;

struct Shared {
  const ServerOptions& options;
  Service* service;
  Metrics* metrics;
};

class Session : public std::enable_shared_from_this<Session> {
 public:
  Session(tcp::socket&& socket, Shared* shared) : stream_(std::move(socket)), shared_(shared) {
    shared_->service->counters().open_connections.fetch_add(1);
    beast::error_code ec;
    stream_.socket().set_option(tcp::no_delay(true), ec);
    remote_ = stream_.socket().remote_endpoint(ec).address().to_string(ec);
  }
  ~Session() { shared_->service->counters().open_connections.fetch_sub(1); }

  void Start() {
    net::dispatch(stream_.get_executor(), [self = shared_from_this()] { self->ReadNext(); });
  }

 private:
  const ServerOptions& options() const { return shared_->options; }

  // Waits for the next request's first byte under the idle timeout, then reads its headers
  // under the header timeout.
  void ReadNext() {
    if (buffer_.size() > 0) {
      ReadHeader();
      return;
    }
    stream_.expires_after(options().idle_timeout);
    stream_.async_read_some(buffer_.prepare(4096),
                            [self = shared_from_this()](beast::error_code ec, size_t n) {
                              if (ec) return self->Close();
                              self->buffer_.commit(n);
                              self->ReadHeader();
                            });
  }

  void ReadHeader() {
    parser_.emplace();
    parser_->header_limit(static_cast<std::uint32_t>(options().max_header_bytes));
    parser_->body_limit(options().max_body_bytes);
    stream_.expires_after(options().header_timeout);
    http::async_read_header(
        stream_, buffer_, *parser_,
        [self = shared_from_this()](beast::error_code ec, size_t) { self->OnHeader(ec); });
  }

  void OnHeader(beast::error_code ec) {
    if (ec == http::error::end_of_stream || ec == beast::error::timeout || ec == net::error::eof ||
        ec == net::error::connection_reset || ec == net::error::operation_aborted) {
      return Close();
    }
    BeginRequest();
    if (ec == http::error::body_limit) {
      // Beast compares Content-Length with the limit while parsing the headers.
      return Refuse(wire::ApiError::Make(
          413, "INVALID_ARGUMENT", "BODY_TOO_LARGE",
          "the body exceeds " + std::to_string(options().max_body_bytes) + " bytes"));
    }
    if (ec == http::error::header_limit) {
      return Refuse(wire::ApiError::Make(
          431, "INVALID_ARGUMENT", "HEADERS_TOO_LARGE",
          "the request headers exceed " + std::to_string(options().max_header_bytes) + " bytes"));
    }
    if (ec) {
      return Refuse(wire::ApiError::InvalidArgument("", "MALFORMED_HTTP",
                                                    "malformed HTTP request: " + ec.message()));
    }
    const auto& req = parser_->get();
    head_.method = std::string(req.method_string());
    head_.target = std::string(req.target());
    head_.content_type = std::string(req[http::field::content_type]);
    if (auto length = parser_->content_length()) head_.content_length = *length;
    head_.authorization = std::string(req[http::field::authorization]);
    head_.x_api_key = std::string(req["X-API-Key"]);
    std::string id(req["X-Request-Id"]);
    head_.request_id = ValidRequestId(id) ? std::move(id) : NewRequestId();
    user_agent_ = std::string(req[http::field::user_agent]).substr(0, 200);
    keep_alive_ = req.keep_alive();

    if (std::optional<HttpResponse> refused = shared_->service->OnHeaders(head_)) {
      return Write(std::move(*refused));
    }
    if (parser_->is_done()) return OnBody({});
    const bool expects_continue = beast::iequals(req[http::field::expect], "100-continue");
    if (expects_continue) {
      stream_.expires_after(options().write_timeout);
      net::async_write(stream_, net::buffer(kContinue.data(), kContinue.size()),
                       [self = shared_from_this()](beast::error_code write_ec, size_t) {
                         if (write_ec) return self->Abandon(write_ec);
                         self->ReadBody();
                       });
      return;
    }
    ReadBody();
  }

  void ReadBody() {
    stream_.expires_after(options().body_timeout);
    http::async_read(
        stream_, buffer_, *parser_,
        [self = shared_from_this()](beast::error_code ec, size_t) { self->OnBody(ec); });
  }

  void OnBody(beast::error_code ec) {
    if (ec == http::error::body_limit) {
      return Refuse(wire::ApiError::Make(
          413, "INVALID_ARGUMENT", "BODY_TOO_LARGE",
          "the body exceeds " + std::to_string(options().max_body_bytes) + " bytes"));
    }
    if (ec) return Abandon(ec);  // the client went away or stalled mid-upload: nothing ran
    auto req = parser_->release();
    HttpRequest request = head_;  // head_ keeps the id, method and target for the response
    request.body = std::move(req.body());
    bytes_in_ = request.body.size();
    cancelled_ = std::make_shared<std::atomic<bool>>(false);
    WatchForDisconnect();
    auto self = shared_from_this();
    shared_->service->Handle(std::move(request), cancelled_, [self](HttpResponse response) {
      // From a worker or from this strand: either way, continue on the connection's strand.
      net::post(self->stream_.get_executor(),
                [self, r = std::move(response)]() mutable { self->Write(std::move(r)); });
    });
  }

  // While the request is being answered nothing is read, but the socket turns readable when
  // the client closes it: then the job is cancelled. (Readable because of pipelined bytes is
  // not a close: those wait in the kernel for the next ReadNext.)
  void WatchForDisconnect() {
    watching_ = true;
    stream_.socket().async_wait(
        tcp::socket::wait_read, [self = shared_from_this()](beast::error_code ec) {
          if (ec || !self->watching_) return;
          char byte;
          beast::error_code peek_ec;
          // Non-blocking: a stale wakeup must never block an I/O thread in receive().
          self->stream_.socket().non_blocking(true, peek_ec);
          const size_t n = self->stream_.socket().receive(net::buffer(&byte, 1),
                                                          tcp::socket::message_peek, peek_ec);
          const bool closed = (n == 0 && !peek_ec) || peek_ec == net::error::eof ||
                              peek_ec == net::error::connection_reset;
          if (closed) self->cancelled_->store(true);
        });
  }

  void BeginRequest() {
    start_ = Clock::now();
    head_ = HttpRequest{};
    head_.received = start_;
    bytes_in_ = 0;
    in_request_ = true;
    shared_->service->counters().inflight_requests.fetch_add(1);
  }

  void Refuse(const wire::ApiError& error) {
    HttpResponse response = shared_->service->ErrorResponse(error);
    response.close = true;
    if (head_.request_id.empty()) head_.request_id = NewRequestId();
    Write(std::move(response));
  }

  void Write(HttpResponse response) {
    if (watching_) {
      watching_ = false;
      beast::error_code ec;
      stream_.socket().cancel(ec);  // ends the disconnect watch
    }
    close_after_write_ = response.close || !keep_alive_ || shared_->service->draining();
    status_ = response.status;
    stream_.expires_after(options().write_timeout);
    if (head_.method == "HEAD") {
      // The GET response's header with its Content-Length, and no body.
      auto res = std::make_shared<http::response<http::empty_body>>();
      FillHeader(response, head_.request_id, close_after_write_, res.get());
      res->content_length(response.body.size());
      bytes_out_ = 0;
      http::async_write(
          stream_, *res,
          [self = shared_from_this(), res](beast::error_code ec, size_t) { self->OnWrite(ec); });
      return;
    }
    auto res = std::make_shared<http::response<http::string_body>>();
    FillHeader(response, head_.request_id, close_after_write_, res.get());
    res->body() = std::move(response.body);
    res->prepare_payload();
    bytes_out_ = res->body().size();
    http::async_write(
        stream_, *res,
        [self = shared_from_this(), res](beast::error_code ec, size_t) { self->OnWrite(ec); });
  }

  void OnWrite(beast::error_code ec) {
    EndRequest(ec ? 499 : status_);
    if (ec) return Close();
    if (close_after_write_) return Linger();
    ReadNext();
  }

  // The request ends without a response: the client hung up (logged as 499, nginx's "client
  // closed request") or stalled past the body timeout (408). Nothing was queued for it.
  void Abandon(beast::error_code ec) {
    EndRequest(status_ != 0 ? status_ : ec == beast::error::timeout ? 408 : 499);
    Close();
  }

  void EndRequest(int status) {
    if (!in_request_) return;
    in_request_ = false;
    shared_->service->counters().inflight_requests.fetch_sub(1);
    const double seconds = std::chrono::duration<double>(Clock::now() - start_).count();
    const std::string_view route = Service::RouteTemplate(head_.target);
    shared_->metrics->RecordRequest(route, head_.method.empty() ? "?" : head_.method, status,
                                    seconds);
    if (options().access_log) {
      const std::string_view path =
          std::string_view(head_.target)
              .substr(
                  0,
                  std::string_view(head_.target).find('?'));  // queries carry locations: not logged
      const nlohmann::json line = {
          {"time", UtcNow()},        {"requestId", head_.request_id},
          {"remote", remote_},       {"method", head_.method},
          {"route", route},          {"path", std::string(path.substr(0, 200))},
          {"status", status},        {"bytesIn", bytes_in_},
          {"bytesOut", bytes_out_},  {"durationMs", seconds * 1000.0},
          {"userAgent", user_agent_}};
      const std::string text =
          line.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
      std::lock_guard<std::mutex> lock(g_log_mutex);
      std::fwrite(text.data(), 1, text.size(), stderr);
    }
    status_ = 0;
    bytes_out_ = 0;
  }

  // Half-close, then drain what the client still sends for a moment (see kLingerTime).
  void Linger() {
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
    linger_until_ = Clock::now() + kLingerTime;
    DrainSome();
  }

  void DrainSome() {
    const auto left = linger_until_ - Clock::now();
    if (left <= Clock::duration::zero()) return Close();
    stream_.expires_after(std::chrono::duration_cast<std::chrono::milliseconds>(left));
    buffer_.consume(buffer_.size());
    stream_.async_read_some(buffer_.prepare(65536),
                            [self = shared_from_this()](beast::error_code ec, size_t) {
                              if (ec) return self->Close();
                              self->DrainSome();
                            });
  }

  void Close() {
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_both, ec);
    stream_.socket().close(ec);
  }

  beast::tcp_stream stream_;
  Shared* shared_;
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
  HttpRequest head_;
  std::shared_ptr<std::atomic<bool>> cancelled_;
  std::string remote_;
  std::string user_agent_;
  Clock::time_point start_;
  Clock::time_point linger_until_;
  size_t bytes_in_ = 0;
  size_t bytes_out_ = 0;
  int status_ = 0;
  bool keep_alive_ = true;
  bool close_after_write_ = false;
  bool watching_ = false;
  bool in_request_ = false;
};

}  // namespace

struct HttpServer::Impl {
  Impl(const ServerOptions& options, Service* service, Metrics* metrics)
      : shared{options, service, metrics},
        ioc(std::max(1, options.io_threads)),
        acceptor(net::make_strand(ioc)) {}

  void Accept() {
    acceptor.async_accept(net::make_strand(ioc), [this](beast::error_code ec, tcp::socket socket) {
      if (ec == net::error::operation_aborted || !acceptor.is_open()) return;
      if (!ec) {
        shared.metrics->RecordConnection();
        if (static_cast<size_t>(
                std::max<int64_t>(0, shared.service->counters().open_connections.load())) >=
            shared.options.max_connections) {
          RefuseConnection(std::move(socket));
        } else {
          std::make_shared<Session>(std::move(socket), &shared)->Start();
        }
      }
      Accept();  // also after transient errors (e.g. EMFILE): keep serving the others
    });
  }

  // Over the connection cap: one non-blocking write of a canned 503 (it fits any socket buffer,
  // so a client that never reads cannot hold the acceptor), then close.
  void RefuseConnection(tcp::socket socket) {
    shared.metrics->RecordRejectedConnection();
    const HttpResponse refusal = shared.service->ErrorResponse(wire::ApiError::Make(
        503, "UNAVAILABLE", "TOO_MANY_CONNECTIONS",
        "the server has " + std::to_string(shared.options.max_connections) +
            " open connections; retry later"));
    http::response<http::string_body> res;
    FillHeader(refusal, NewRequestId(), /*close=*/true, &res);
    res.body() = refusal.body;
    res.prepare_payload();
    std::ostringstream bytes;
    bytes << res;
    const std::string response = bytes.str();
    beast::error_code ec;
    socket.non_blocking(true, ec);
    if (!ec) socket.write_some(net::buffer(response), ec);
    socket.shutdown(tcp::socket::shutdown_send, ec);
    socket.close(ec);
  }

  Shared shared;
  net::io_context ioc;
  tcp::acceptor acceptor;
  std::vector<std::thread> threads;
  uint16_t port = 0;
  bool stopped = false;
};

HttpServer::HttpServer(const ServerOptions& options, Service* service, Metrics* metrics)
    : impl_(std::make_unique<Impl>(options, service, metrics)) {}

HttpServer::~HttpServer() { Shutdown(std::chrono::milliseconds(0)); }

Status HttpServer::Start() {
  beast::error_code ec;
  const auto address = net::ip::make_address(impl_->shared.options.listen_address, ec);
  if (ec) return InvalidArgumentError("bad --listen address: " + ec.message());
  const tcp::endpoint endpoint(address, impl_->shared.options.port);
  auto& acceptor = impl_->acceptor;
  acceptor.open(endpoint.protocol(), ec);
  if (!ec) acceptor.set_option(net::socket_base::reuse_address(true), ec);
  if (!ec) acceptor.bind(endpoint, ec);
  if (!ec) acceptor.listen(net::socket_base::max_listen_connections, ec);
  if (ec) {
    return UnavailableError("cannot listen on " + impl_->shared.options.listen_address + ":" +
                            std::to_string(impl_->shared.options.port) + ": " + ec.message());
  }
  impl_->port = acceptor.local_endpoint(ec).port();
  impl_->Accept();
  for (int i = 0; i < std::max(1, impl_->shared.options.io_threads); ++i) {
    impl_->threads.emplace_back([this] { impl_->ioc.run(); });
  }
  return Status::Ok();
}

uint16_t HttpServer::port() const { return impl_->port; }

bool HttpServer::Shutdown(std::chrono::milliseconds drain) {
  if (impl_->stopped) return true;
  impl_->stopped = true;
  Service* service = impl_->shared.service;
  service->SetDraining();
  if (!impl_->threads.empty()) {
    std::promise<void> closed;
    net::post(impl_->acceptor.get_executor(), [this, &closed] {
      beast::error_code ec;
      impl_->acceptor.close(ec);
      closed.set_value();
    });
    closed.get_future().wait();
  }
  // Requests already read finish; their responses go out with Connection: close.
  const auto until = Clock::now() + drain;
  bool drained = true;
  while (service->counters().inflight_requests.load() > 0) {
    if (Clock::now() >= until) {
      drained = false;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  if (!drained) service->CancelAll();  // what is left stops at its next stage boundary
  impl_->ioc.stop();
  for (std::thread& t : impl_->threads) t.join();
  impl_->threads.clear();
  return drained;
}

}  // namespace citypose::server
