#include "client/localize_client.h"

#include <arpa/inet.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <thread>

#include "server/multipart.h"

namespace citypose::client {
namespace {

using ::testing::HasSubstr;

TEST(ParseServerUrl, AcceptsHttpHostPortAndPrefix) {
  StatusOr<ServerUrl> u = ParseServerUrl("http://127.0.0.1:8080");
  ASSERT_TRUE(u.ok());
  EXPECT_EQ(u->host, "127.0.0.1");
  EXPECT_EQ(u->port, "8080");
  EXPECT_EQ(u->path_prefix, "");
  u = ParseServerUrl("http://pose.example.org/citypose/");
  ASSERT_TRUE(u.ok());
  EXPECT_EQ(u->host, "pose.example.org");
  EXPECT_EQ(u->port, "80");
  EXPECT_EQ(u->path_prefix, "/citypose");
  u = ParseServerUrl("localhost:9000");
  ASSERT_TRUE(u.ok());
  EXPECT_EQ(u->host, "localhost");
  EXPECT_EQ(u->port, "9000");
  u = ParseServerUrl("http://[::1]:8081");
  ASSERT_TRUE(u.ok());
  EXPECT_EQ(u->host, "::1");
  EXPECT_EQ(u->port, "8081");
}

TEST(ParseServerUrl, RefusesWhatItCannotTalkTo) {
  for (const char* bad : {"", "http://", "https://pose.example.org", "ftp://x", "http://h:0",
                          "http://h:99999", "http://h:80x", "http://[::1", "http://:80"}) {
    SCOPED_TRACE(bad);
    EXPECT_FALSE(ParseServerUrl(bad).ok());
  }
  EXPECT_THAT(ParseServerUrl("https://x").status().message(), HasSubstr("https"));
}

TEST(LocalizeMultipartBody, IsWhatTheServersParserReads) {
  const std::string image = std::string("\xff\xd8\xff\xe0", 4) + std::string(1000, '\x7f');
  const std::string body =
      LocalizeMultipartBody(R"({"sensor":{}})", image, "image/jpeg", "citypose-b0undary");
  StatusOr<std::vector<server::MultipartPart>> parts =
      server::ParseMultipart(body, "citypose-b0undary");
  ASSERT_TRUE(parts.ok()) << parts.status().message();
  ASSERT_EQ(parts->size(), 2u);
  EXPECT_EQ((*parts)[0].name, "request");
  EXPECT_EQ((*parts)[0].content_type, "application/json");
  EXPECT_EQ((*parts)[0].body, R"({"sensor":{}})");
  EXPECT_EQ((*parts)[1].name, "image");
  EXPECT_EQ((*parts)[1].filename, "photo.jpg");
  EXPECT_EQ((*parts)[1].content_type, "image/jpeg");
  EXPECT_EQ((*parts)[1].body, image);
}

// A listening TCP socket on an ephemeral port of 127.0.0.1 that does `behaviour` with each
// connection it accepts: the transport's failures, over real sockets.
class RawServer {
 public:
  enum Behaviour { kSilent, kGarbage, kCloseAtOnce };
  explicit RawServer(Behaviour behaviour) : behaviour_(behaviour) {
    fd_ = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    addr.sin_port = 0;
    bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof(addr));
    listen(fd_, 4);
    socklen_t len = sizeof(addr);
    getsockname(fd_, reinterpret_cast<sockaddr*>(&addr), &len);
    port_ = ntohs(addr.sin_port);
    thread_ = std::thread([this] {
      const int c = accept(fd_, nullptr, nullptr);
      if (c < 0) return;
      char buffer[65536];
      if (behaviour_ == kGarbage) {
        (void)!read(c, buffer, sizeof(buffer));
        const char reply[] = "SPDY/9 banana\r\n\r\n";
        (void)!write(c, reply, sizeof(reply) - 1);
      } else if (behaviour_ == kSilent) {
        while (!stop_ && read(c, buffer, sizeof(buffer)) > 0) {
        }
      }
      close(c);
    });
  }
  ~RawServer() {
    stop_ = true;
    shutdown(fd_, SHUT_RDWR);
    close(fd_);
    thread_.join();
  }
  std::string port() const { return std::to_string(port_); }

 private:
  Behaviour behaviour_;
  int fd_ = -1;
  uint16_t port_ = 0;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

TEST(PostLocalize, ANonAnsweringServerTimesOutOnTime) {
  RawServer server(RawServer::kSilent);
  LocalizeCallOptions options;
  options.timeout_ms = 300;
  const auto start = std::chrono::steady_clock::now();
  StatusOr<HttpAnswer> a =
      PostLocalize({"127.0.0.1", server.port(), ""}, "{}", "img", "image/jpeg", options);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  ASSERT_FALSE(a.ok());
  EXPECT_EQ(a.status().code(), StatusCode::kDeadlineExceeded) << a.status().message();
  EXPECT_GE(ms, 250);
  EXPECT_LT(ms, 5000);
}

TEST(PostLocalize, NotHttpAndHangUpsAreErrorsNotCrashes) {
  {
    RawServer server(RawServer::kGarbage);
    StatusOr<HttpAnswer> a =
        PostLocalize({"127.0.0.1", server.port(), ""}, "{}", "img", "image/jpeg", {});
    ASSERT_FALSE(a.ok());
    EXPECT_EQ(a.status().code(), StatusCode::kInternal) << a.status().message();
  }
  {
    RawServer server(RawServer::kCloseAtOnce);
    StatusOr<HttpAnswer> a =
        PostLocalize({"127.0.0.1", server.port(), ""}, "{}", "img", "image/jpeg", {});
    ASSERT_FALSE(a.ok());
    EXPECT_EQ(a.status().code(), StatusCode::kUnavailable) << a.status().message();
  }
}

TEST(PostLocalize, NobodyListeningIsUnavailable) {
  std::string port;
  {
    RawServer gone(RawServer::kCloseAtOnce);
    port = gone.port();
  }  // closed: nothing listens there now
  StatusOr<HttpAnswer> a = PostLocalize({"127.0.0.1", port, ""}, "{}", "img", "image/jpeg", {});
  ASSERT_FALSE(a.ok());
  EXPECT_EQ(a.status().code(), StatusCode::kUnavailable);
  EXPECT_THAT(a.status().message(), HasSubstr("connecting to 127.0.0.1:" + port));
}

}  // namespace
}  // namespace citypose::client
