// The service over real sockets on 127.0.0.1, started in-process on an ephemeral port: every
// route, both upload encodings, every error row of DESIGN.md §3 (exact code and body shape,
// checked with protobuf's own JSON parser), limits, keep-alive, load shedding, disconnects and
// the graceful drain.

#include <gmock/gmock.h>
#include <google/protobuf/util/json_util.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <future>
#include <nlohmann/json.hpp>
#include <thread>

#include "citypose/v1/localize.pb.h"
#include "core/map/map_pack.h"
#include "core/vision/cnn_segmenter.h"
#include "proto/localize_codec.h"
#include "proto/map_file.h"
#include "server/city_map_backend.h"
#include "server/http_server.h"
#include "server/service.h"
#include "tests/integration/http_client.h"
#include "tests/integration/test_city.h"

namespace citypose::server {
namespace {

using citypose::testing::BuildRequest;
using citypose::testing::Fetch;
using citypose::testing::FormPart;
using citypose::testing::Headers;
using citypose::testing::HttpConnection;
using citypose::testing::HttpReply;
using ::testing::HasSubstr;
using json = nlohmann::json;
using namespace std::chrono_literals;

// Wraps the real backend; Localize() can be held at a gate (to fill the queue, to be in flight
// during a drain, to outlive a deadline) and it records what it saw.
class GatedBackend final : public Backend {
 public:
  explicit GatedBackend(const Backend* inner) : inner_(inner) {}

  MapInfo map_info() const override { return inner_->map_info(); }
  CacheInfo cache_info() const override { return inner_->cache_info(); }
  Status CheckCoverage(const LatLon& p) const override { return inner_->CheckCoverage(p); }
  StatusOr<std::vector<Building>> BuildingsWithin(const LatLon& c, double r) const override {
    return inner_->BuildingsWithin(c, r);
  }
  StatusOr<LocalizeResult> Localize(const LocalizeQuery& query) const override {
    std::unique_lock<std::mutex> lock(mutex_);
    ++entered_;
    changed_.notify_all();
    while (!open_) {
      if (query.cancelled != nullptr && query.cancelled->load()) {
        ++cancelled_;
        changed_.notify_all();
        return CancelledError("cancelled at the gate");
      }
      if (query.deadline && std::chrono::steady_clock::now() >= *query.deadline) {
        return DeadlineExceededError("deadline passed at the gate");
      }
      changed_.wait_for(lock, 5ms);
    }
    if (fail_) return InternalError("injected failure");
    lock.unlock();
    return inner_->Localize(query);
  }

  void Close() {
    std::lock_guard<std::mutex> lock(mutex_);
    open_ = false;
  }
  void Open() {
    std::lock_guard<std::mutex> lock(mutex_);
    open_ = true;
    changed_.notify_all();
  }
  void Fail(bool fail) {
    std::lock_guard<std::mutex> lock(mutex_);
    fail_ = fail;
  }
  bool WaitEntered(int n, std::chrono::milliseconds timeout = 10s) const {
    std::unique_lock<std::mutex> lock(mutex_);
    return changed_.wait_for(lock, timeout, [&] { return entered_ >= n; });
  }
  bool WaitCancelled(int n, std::chrono::milliseconds timeout = 10s) const {
    std::unique_lock<std::mutex> lock(mutex_);
    return changed_.wait_for(lock, timeout, [&] { return cancelled_ >= n; });
  }
  int entered() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return entered_;
  }

 private:
  const Backend* inner_;
  mutable std::mutex mutex_;
  mutable std::condition_variable changed_;
  bool open_ = true;
  bool fail_ = false;
  mutable int entered_ = 0;
  mutable int cancelled_ = 0;
};

class CityFixture {
 public:
  static const CityMapBackend& Backend() {
    static const std::unique_ptr<CityMapBackend> backend = [] {
      const std::string path = ::testing::TempDir() + "/citypose_server_test_city_" +
                               std::to_string(::getpid()) + ".osm";
      // One file per process: ctest runs each test in its own process, two at a time.
      citypose::testing::WriteTestCityOsm(path);
      auto loaded = CityMapBackend::Load(path, {});
      std::remove(path.c_str());  // imported into memory
      if (!loaded.ok()) {
        ADD_FAILURE() << loaded.status().ToString();
        std::abort();
      }
      return std::move(loaded).value();
    }();
    return *backend;
  }
};

class ServerTest : public ::testing::Test {
 protected:
  void SetUp() override { gated_ = std::make_unique<GatedBackend>(&CityFixture::Backend()); }
  void TearDown() override { Stop(); }

  void Start(std::vector<std::string> keys = {}) {
    options_.listen_address = "127.0.0.1";
    options_.port = 0;
    options_.access_log = false;
    pool_ = std::make_unique<WorkerPool>(options_.workers, options_.queue_capacity);
    service_ = std::make_unique<Service>(options_, gated_.get(), pool_.get(), &metrics_,
                                         ApiKeys(std::move(keys)));
    http_ = std::make_unique<HttpServer>(options_, service_.get(), &metrics_);
    ASSERT_TRUE(http_->Start().ok());
    port_ = http_->port();
  }

  void Stop() {
    if (gated_) gated_->Open();
    if (http_) http_->Shutdown(2s);
    if (pool_) pool_->Shutdown();  // before the HTTP server (and its I/O context) goes away
    http_.reset();
    service_.reset();
    pool_.reset();
  }

  static json Request(double lat = citypose::testing::kCenterLat,
                      double lon = citypose::testing::kCenterLon) {
    return {{"intrinsics", {{"horizontalFovDeg", 60.0}}},
            {"sensor",
             {{"latitude", lat},
              {"longitude", lon},
              {"orientation", {{"headingDeg", 45.0}, {"pitchDeg", 2.0}, {"rollDeg", 0.0}}}}},
            {"options", {{"returnDiagnostics", true}}}};
  }
  static std::string Photo() {
    static const std::string photo = citypose::testing::TestPhoto(320, 240, ".jpg");
    return photo;
  }
  static std::string JsonBody(json request = Request(), const std::string& image = Photo()) {
    request["image"] = wire::EncodeBase64(image);
    return request.dump();
  }
  std::optional<HttpReply> PostJson(const std::string& body, Headers headers = {},
                                    const std::string& target = "/v1/localize") {
    headers.emplace_back("Content-Type", "application/json");
    return Fetch(port_, "POST", target, headers, body);
  }

  // Closes the gate and sends n localize requests, each from its own thread: they are held at
  // the gate (or in the queue behind it) until gated_->Open().
  std::vector<std::future<std::optional<HttpReply>>> SendHeld(int n) {
    gated_->Close();
    std::vector<std::future<std::optional<HttpReply>>> replies;
    for (int i = 0; i < n; ++i) {
      replies.push_back(std::async(std::launch::async, [this] { return PostJson(JsonBody()); }));
    }
    return replies;
  }

  ServerOptions options_ = [] {
    ServerOptions o;
    o.workers = 2;
    o.queue_capacity = 2;
    o.max_body_bytes = 4 << 20;
    o.max_header_bytes = 8192;
    o.max_image_pixels = 4'000'000;
    return o;
  }();
  Metrics metrics_;
  std::unique_ptr<GatedBackend> gated_;
  std::unique_ptr<WorkerPool> pool_;
  std::unique_ptr<Service> service_;
  std::unique_ptr<HttpServer> http_;
  uint16_t port_ = 0;
};

template <typename Message>
::testing::AssertionResult ParsesAs(const std::string& body, Message* message) {
  google::protobuf::util::JsonParseOptions options;
  options.ignore_unknown_fields = false;
  const auto status = google::protobuf::util::JsonStringToMessage(body, message, options);
  if (status.ok()) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << status.ToString() << " in " << body.substr(0, 500);
}

// The error body of DESIGN.md §3, checked with protobuf's parser, with the expected values.
void ExpectError(const std::optional<HttpReply>& reply, int code, const std::string& status,
                 const std::string& reason, const std::string& field = "") {
  ASSERT_TRUE(reply.has_value()) << "no response";
  EXPECT_EQ(reply->status, code) << reason << " " << field << ": " << reply->body.substr(0, 300);
  EXPECT_EQ(reply->Header("Content-Type"), "application/json");
  v1::ErrorResponse error;
  ASSERT_TRUE(ParsesAs(reply->body, &error));
  EXPECT_EQ(error.error().code(), code);
  EXPECT_EQ(v1::Error::Status_Name(error.error().status()), status) << reply->body;
  EXPECT_FALSE(error.error().message().empty());
  if (reason.empty()) {
    EXPECT_EQ(error.error().details_size(), 0) << reply->body;
  } else {
    ASSERT_EQ(error.error().details_size(), 1) << reply->body;
    EXPECT_EQ(error.error().details(0).reason(), reason) << reply->body;
    EXPECT_EQ(error.error().details(0).field(), field) << reply->body;
  }
  EXPECT_FALSE(reply->Header("X-Request-Id").empty());
}

void ExpectLocalized(const std::optional<HttpReply>& reply, v1::LocalizeResponse* response) {
  ASSERT_TRUE(reply.has_value()) << "no response";
  ASSERT_EQ(reply->status, 200) << reply->body;
  ASSERT_TRUE(ParsesAs(reply->body, response));
  // Whatever the estimator managed, it says so honestly; the sensor pose is echoed.
  EXPECT_NE(response->quality().status(), v1::Quality::STATUS_UNSPECIFIED);
  EXPECT_NEAR(response->sensor_pose().latitude(), citypose::testing::kCenterLat, 1e-9);
  EXPECT_NEAR(response->sensor_pose().orientation().heading_deg(), 45.0, 1e-6);
  if (response->quality().status() == v1::Quality::SENSOR_ONLY) {
    EXPECT_EQ(response->correction().horizontal_m(), 0.0);
    EXPECT_NEAR(response->correction().rotation_deg(), 0.0, 1e-6);
  }
  // Every answer says how far to trust its position: the semi-major axis of its ellipse.
  const v1::ErrorEllipse& ellipse = response->quality().error_ellipse();
  EXPECT_GT(response->quality().horizontal_accuracy_m(), 0.0);
  EXPECT_DOUBLE_EQ(ellipse.semi_major_m(), response->quality().horizontal_accuracy_m());
  EXPECT_LE(ellipse.semi_minor_m(), ellipse.semi_major_m());
  EXPECT_GE(ellipse.major_axis_heading_deg(), 0.0);
  EXPECT_LT(ellipse.major_axis_heading_deg(), 180.0);
  if (response->quality().status() != v1::Quality::LOCALIZED) {
    // The sensor position kept: as uncertain as the fix (the default 10 m without a reported
    // accuracy, the reported one otherwise, never below 3 m).
    EXPECT_NEAR(ellipse.semi_minor_m(), ellipse.semi_major_m(), 1e-3);
    EXPECT_GE(ellipse.semi_major_m(), 3.0 - 1e-3);
  }
}

void ExpectAllLocalized(std::vector<std::future<std::optional<HttpReply>>>* replies) {
  for (auto& f : *replies) {
    v1::LocalizeResponse response;
    ExpectLocalized(f.get(), &response);
  }
}

TEST_F(ServerTest, HealthReadinessMetricsMapAndBuildings) {
  Start();
  auto health = Fetch(port_, "GET", "/healthz");
  ASSERT_TRUE(health);
  EXPECT_EQ(health->status, 200);
  EXPECT_EQ(json::parse(health->body)["status"], "ok");

  auto ready = Fetch(port_, "GET", "/readyz");
  ASSERT_TRUE(ready);
  EXPECT_EQ(ready->status, 200);

  auto map = Fetch(port_, "GET", "/v1/map");
  ASSERT_TRUE(map);
  ASSERT_EQ(map->status, 200);
  const json info = json::parse(map->body);
  EXPECT_EQ(info["loaded"], true);
  EXPECT_EQ(info["buildings"], 9);
  EXPECT_LT(info["coverage"]["minLatitude"].get<double>(), citypose::testing::kCenterLat);
  EXPECT_GT(info["coverage"]["maxLongitude"].get<double>(), citypose::testing::kCenterLon);
  EXPECT_TRUE(info["cache"].contains("hits"));

  auto buildings = Fetch(port_, "GET", "/v1/buildings?lat=47.0&lon=8.0&radiusM=40");
  ASSERT_TRUE(buildings);
  ASSERT_EQ(buildings->status, 200) << buildings->body;
  EXPECT_EQ(buildings->Header("Content-Type"), "application/geo+json");
  const json geo = json::parse(buildings->body);
  EXPECT_EQ(geo["type"], "FeatureCollection");
  ASSERT_FALSE(geo["features"].empty());
  const json& feature = geo["features"][0];
  EXPECT_EQ(feature["geometry"]["type"], "Polygon");
  const json& ring = feature["geometry"]["coordinates"][0];
  EXPECT_EQ(ring.front(), ring.back());  // closed, [lon, lat]
  EXPECT_NEAR(ring[0][0].get<double>(), 8.0, 0.01);
  EXPECT_GT(feature["properties"]["heightM"].get<double>(), 0.0);
  auto all = Fetch(port_, "GET", "/v1/buildings?lat=47.0&lon=8.0&radiusM=200");
  ASSERT_TRUE(all);
  EXPECT_EQ(json::parse(all->body)["features"].size(), 9u);

  ExpectError(Fetch(port_, "GET", "/v1/buildings?lat=47.0"), 400, "INVALID_ARGUMENT",
              "REQUIRED_FIELD_MISSING", "lon");
  ExpectError(Fetch(port_, "GET", "/v1/buildings?lat=47.0&lon=8.0&radiusM=5000"), 400,
              "INVALID_ARGUMENT", "FIELD_OUT_OF_RANGE", "radiusM");
  ExpectError(Fetch(port_, "GET", "/v1/buildings?lat=abc&lon=8.0"), 400, "INVALID_ARGUMENT",
              "INVALID_TYPE", "lat");
  ExpectError(Fetch(port_, "GET", "/v1/buildings?lat=48.85&lon=2.35"), 400, "FAILED_PRECONDITION",
              "NO_MAP_COVERAGE", "lat");

  // A localize first, so that the metrics have something to count.
  v1::LocalizeResponse response;
  ExpectLocalized(PostJson(JsonBody()), &response);
  // A request is counted when its response has been written, which can be just after the
  // client has read it: poll briefly instead of racing the server's write completion.
  auto metrics = Fetch(port_, "GET", "/metrics");
  for (int attempt = 0;
       attempt < 100 && metrics &&
       metrics->body.find("route=\"/v1/localize\",method=\"POST\",code=\"200\"} 1") ==
           std::string::npos;
       ++attempt) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    metrics = Fetch(port_, "GET", "/metrics");
  }
  ASSERT_TRUE(metrics);
  EXPECT_EQ(metrics->status, 200);
  EXPECT_THAT(metrics->Header("Content-Type"), HasSubstr("text/plain; version=0.0.4"));
  EXPECT_THAT(
      metrics->body,
      HasSubstr("citypose_http_requests_total{route=\"/healthz\",method=\"GET\",code=\"200\"} 1"));
  EXPECT_THAT(
      metrics->body,
      HasSubstr(
          "citypose_http_requests_total{route=\"/v1/localize\",method=\"POST\",code=\"200\"} 1"));
  EXPECT_THAT(
      metrics->body,
      HasSubstr(
          "citypose_http_request_duration_seconds_bucket{route=\"/v1/localize\",le=\"+Inf\"} 1"));
  EXPECT_THAT(metrics->body,
              HasSubstr("citypose_estimator_stage_duration_seconds_count{stage=\"decode\"} 1"));
  EXPECT_THAT(metrics->body,
              HasSubstr("citypose_estimator_stage_duration_seconds_count{stage=\"queue\"} 1"));
  EXPECT_THAT(metrics->body, HasSubstr("citypose_queue_depth 0"));
  EXPECT_THAT(metrics->body,
              HasSubstr("citypose_localize_horizontal_accuracy_meters_count{status=\"" +
                        v1::Quality::Status_Name(response.quality().status()) + "\"} 1"));
  EXPECT_THAT(metrics->body, HasSubstr("citypose_tile_cache_misses_total"));
  EXPECT_THAT(metrics->body, HasSubstr("citypose_build_info{version=\"0.1.0\""));
  EXPECT_THAT(metrics->body, HasSubstr("citypose_workers 2"));
}

TEST_F(ServerTest, LocalizeWithBase64JsonAndTheAlias) {
  Start();
  for (const char* target : {"/v1/localize", "/localize"}) {
    auto reply = PostJson(JsonBody(), {{"X-Request-Id", "test-request-1"}}, target);
    v1::LocalizeResponse response;
    ExpectLocalized(reply, &response);
    EXPECT_EQ(reply->Header("X-Request-Id"), "test-request-1");
    EXPECT_EQ(response.diagnostics().request_id(), "test-request-1");
    EXPECT_EQ(response.diagnostics().image_width(), 320);
    EXPECT_TRUE(response.diagnostics().timings_ms().contains("total"));
    EXPECT_TRUE(response.diagnostics().timings_ms().contains("decode"));
    EXPECT_FALSE(response.quality().message().empty());
  }
  // PNG too, and no diagnostics unless asked.
  json request = Request();
  request.erase("options");
  auto reply = PostJson(JsonBody(request, citypose::testing::TestPhoto(200, 150, ".png")));
  v1::LocalizeResponse response;
  ExpectLocalized(reply, &response);
  EXPECT_FALSE(response.has_diagnostics());
  // A generated request id is 32 hex digits.
  EXPECT_EQ(reply->Header("X-Request-Id").size(), 32u);
}

TEST_F(ServerTest, LocalizeWithMultipart) {
  Start();
  const std::string boundary = "------------------------9051914041544843365972754266";
  json request = Request();
  const std::string body = citypose::testing::MultipartBody(
      {{"request", "request.json", "application/json", request.dump()},
       {"image", "photo.jpg", "image/jpeg", Photo()}},
      boundary);
  auto reply = Fetch(port_, "POST", "/v1/localize",
                     {{"Content-Type", "multipart/form-data; boundary=" + boundary}}, body);
  v1::LocalizeResponse response;
  ExpectLocalized(reply, &response);

  // The multipart rows of the error table.
  auto post = [&](const std::vector<FormPart>& parts) {
    return Fetch(port_, "POST", "/v1/localize",
                 {{"Content-Type", "multipart/form-data; boundary=" + boundary}},
                 citypose::testing::MultipartBody(parts, boundary));
  };
  ExpectError(post({{"request", "", "", request.dump()}}), 400, "INVALID_ARGUMENT",
              "REQUIRED_FIELD_MISSING", "image");
  ExpectError(post({{"image", "p.jpg", "image/jpeg", Photo()}}), 400, "INVALID_ARGUMENT",
              "REQUIRED_FIELD_MISSING", "request");
  ExpectError(post({{"request", "", "", request.dump()},
                    {"image", "", "", Photo()},
                    {"extra", "", "", "x"}}),
              400, "INVALID_ARGUMENT", "UNKNOWN_FIELD", "extra");
  ExpectError(post({{"request", "", "", JsonBody()}, {"image", "", "", Photo()}}), 400,
              "INVALID_ARGUMENT", "CONFLICTING_FIELDS", "image");
  ExpectError(Fetch(port_, "POST", "/v1/localize",
                    {{"Content-Type", "multipart/form-data; boundary=" + boundary}},
                    body.substr(0, body.size() / 2)),
              400, "INVALID_ARGUMENT", "INVALID_MULTIPART");
  ExpectError(Fetch(port_, "POST", "/v1/localize", {{"Content-Type", "multipart/form-data"}}, body),
              400, "INVALID_ARGUMENT", "INVALID_MULTIPART");
}

TEST_F(ServerTest, EveryErrorRowHasItsCodeAndBody) {
  Start();
  // 400 INVALID_ARGUMENT: bad JSON, missing / out-of-range fields, NaN, undecodable image.
  ExpectError(PostJson("{\"sensor\": "), 400, "INVALID_ARGUMENT", "INVALID_JSON");
  ExpectError(PostJson(JsonBody(Request(91.0, 8.0))), 400, "INVALID_ARGUMENT", "FIELD_OUT_OF_RANGE",
              "sensor.latitude");
  json no_sensor = Request();
  no_sensor.erase("sensor");
  ExpectError(PostJson(JsonBody(no_sensor)), 400, "INVALID_ARGUMENT", "REQUIRED_FIELD_MISSING",
              "sensor");
  json nan = Request();
  nan["sensor"]["longitude"] = "NaN";
  ExpectError(PostJson(JsonBody(nan)), 400, "INVALID_ARGUMENT", "NON_FINITE_NUMBER",
              "sensor.longitude");
  json bad_enum = Request();
  bad_enum["options"]["estimate"] = "EVERYTHING";
  ExpectError(PostJson(JsonBody(bad_enum)), 400, "INVALID_ARGUMENT", "UNKNOWN_ENUM_VALUE",
              "options.estimate");
  ExpectError(PostJson(JsonBody(Request(), "definitely not a photo")), 400, "INVALID_ARGUMENT",
              "UNDECODABLE_IMAGE", "image");
  const std::string jpeg = Photo();
  ExpectError(PostJson(JsonBody(Request(), jpeg.substr(0, jpeg.size() / 2))), 400,
              "INVALID_ARGUMENT", "UNDECODABLE_IMAGE", "image");
  // A 60000 x 60000 PNG header: refused from the header, nothing allocated.
  std::string huge = citypose::testing::TestPhoto(8, 8, ".png");
  for (int at : {16, 20}) {
    huge[at] = 0;
    huge[at + 1] = 0;
    huge[at + 2] = static_cast<char>(0xEA);
    huge[at + 3] = 0x60;
  }
  ExpectError(PostJson(JsonBody(Request(), huge)), 400, "INVALID_ARGUMENT", "IMAGE_TOO_LARGE",
              "image");
  json bad_cx = Request();
  bad_cx["intrinsics"] = {{"fx", 300.0}, {"cx", 1000.0}};
  ExpectError(PostJson(JsonBody(bad_cx)), 400, "INVALID_ARGUMENT", "FIELD_OUT_OF_RANGE",
              "intrinsics.cx");

  // 400 FAILED_PRECONDITION: outside the map, and the message says where the map is.
  auto outside = PostJson(JsonBody(Request(48.8566, 2.3522)));
  ExpectError(outside, 400, "FAILED_PRECONDITION", "NO_MAP_COVERAGE", "sensor");
  EXPECT_THAT(outside->body, HasSubstr("47.0"));

  // 404 / 405.
  ExpectError(Fetch(port_, "GET", "/v2/nothing"), 404, "NOT_FOUND", "UNKNOWN_ROUTE");
  auto wrong_method = Fetch(port_, "GET", "/v1/localize");
  ExpectError(wrong_method, 405, "INVALID_ARGUMENT", "METHOD_NOT_ALLOWED");
  EXPECT_EQ(wrong_method->Header("Allow"), "POST");
  auto post_map = Fetch(port_, "POST", "/v1/map");
  ExpectError(post_map, 405, "INVALID_ARGUMENT", "METHOD_NOT_ALLOWED");
  EXPECT_EQ(post_map->Header("Allow"), "GET, HEAD");

  // 415: decided from the headers.
  ExpectError(Fetch(port_, "POST", "/v1/localize", {{"Content-Type", "text/plain"}}, "hello"), 415,
              "INVALID_ARGUMENT", "UNSUPPORTED_MEDIA_TYPE");

  // 413 from Content-Length alone: the body is never sent, the answer comes anyway.
  {
    HttpConnection connection;
    ASSERT_TRUE(connection.Connect(port_));
    ASSERT_TRUE(connection.Send(BuildRequest(
        "POST", "/v1/localize", {{"Content-Type", "application/json"}}, "", size_t{100} << 20)));
    auto reply = connection.Read(5000);
    ExpectError(reply, 413, "INVALID_ARGUMENT", "BODY_TOO_LARGE");
    EXPECT_EQ(reply->Header("Connection"), "close");
  }
  // 413 for a chunked body that grows past the limit.
  {
    HttpConnection connection;
    ASSERT_TRUE(connection.Connect(port_));
    std::string chunked =
        "POST /v1/localize HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
        "Transfer-Encoding: chunked\r\n\r\n";
    ASSERT_TRUE(connection.Send(chunked));
    const std::string chunk(1 << 20, 'a');
    char size_line[32];
    std::snprintf(size_line, sizeof(size_line), "%zx\r\n", chunk.size());
    for (int i = 0; i < 6 && connection.Send(std::string(size_line) + chunk + "\r\n"); ++i) {
    }
    ExpectError(connection.Read(5000), 413, "INVALID_ARGUMENT", "BODY_TOO_LARGE");
  }
  // 431: headers over --max-header-bytes.
  ExpectError(Fetch(port_, "GET", "/healthz", {{"X-Padding", std::string(10000, 'p')}}), 431,
              "INVALID_ARGUMENT", "HEADERS_TOO_LARGE");

  // 500 INTERNAL.
  gated_->Fail(true);
  ExpectError(PostJson(JsonBody()), 500, "INTERNAL", "");
  gated_->Fail(false);

  // 504 DEADLINE_EXCEEDED: the estimator is held past the request's own deadline.
  gated_->Close();
  json quick = Request();
  quick["options"]["deadlineMs"] = 100;
  ExpectError(PostJson(JsonBody(quick)), 504, "DEADLINE_EXCEEDED", "DEADLINE_EXCEEDED");
  gated_->Open();
  // ... and a deadline above the server's maximum is refused up front.
  quick["options"]["deadlineMs"] = options_.max_deadline_ms + 1;
  ExpectError(PostJson(JsonBody(quick)), 400, "INVALID_ARGUMENT", "FIELD_OUT_OF_RANGE",
              "options.deadlineMs");

  // The server is still fine after all of that.
  v1::LocalizeResponse response;
  ExpectLocalized(PostJson(JsonBody()), &response);
}

TEST_F(ServerTest, ApiKeys) {
  Start({"key-alpha", "key-beta"});
  const std::string body = JsonBody();
  auto missing = PostJson(body);
  ExpectError(missing, 401, "UNAUTHENTICATED", "API_KEY_INVALID");
  EXPECT_EQ(missing->Header("WWW-Authenticate"), "Bearer realm=\"citypose\"");
  EXPECT_THAT(missing->body, ::testing::Not(HasSubstr("key-")));
  ExpectError(PostJson(body, {{"Authorization", "Bearer key-alph"}}), 401, "UNAUTHENTICATED",
              "API_KEY_INVALID");
  ExpectError(PostJson(body, {{"X-API-Key", "key-alpha-and-more"}}), 401, "UNAUTHENTICATED",
              "API_KEY_INVALID");
  ExpectError(Fetch(port_, "GET", "/v1/map"), 401, "UNAUTHENTICATED", "API_KEY_INVALID");
  v1::LocalizeResponse response;
  ExpectLocalized(PostJson(body, {{"Authorization", "Bearer key-alpha"}}), &response);
  ExpectLocalized(PostJson(body, {{"X-API-Key", "key-beta"}}), &response);
  // Probes and scrapers need no key.
  EXPECT_EQ(Fetch(port_, "GET", "/healthz")->status, 200);
  EXPECT_EQ(Fetch(port_, "GET", "/readyz")->status, 200);
  EXPECT_EQ(Fetch(port_, "GET", "/metrics")->status, 200);
}

TEST_F(ServerTest, ExpectContinueAndKeepAlive) {
  Start();
  const std::string body = JsonBody();
  HttpConnection connection;
  ASSERT_TRUE(connection.Connect(port_));
  ASSERT_TRUE(connection.Send(BuildRequest(
      "POST", "/v1/localize", {{"Content-Type", "application/json"}, {"Expect", "100-continue"}},
      "", body.size())));
  auto interim = connection.Read(5000);
  ASSERT_TRUE(interim);
  EXPECT_EQ(interim->status, 100);
  ASSERT_TRUE(connection.Send(body));
  v1::LocalizeResponse response;
  ExpectLocalized(connection.Read(), &response);
  // The same connection serves more requests.
  ASSERT_TRUE(connection.Send(BuildRequest("GET", "/healthz", {}, "")));
  auto health = connection.Read(5000);
  ASSERT_TRUE(health);
  EXPECT_EQ(health->status, 200);
  // HEAD: GET's status and Content-Length, no body (the next response on the connection
  // starts right after the header, which the exchange after this one checks).
  ASSERT_TRUE(connection.Send(BuildRequest("HEAD", "/v1/map", {}, "")));
  auto head = connection.Read(5000, /*no_body=*/true);
  ASSERT_TRUE(head);
  EXPECT_EQ(head->status, 200);
  EXPECT_EQ(head->Header("Content-Type"), "application/json");
  EXPECT_GT(std::stoul(head->Header("Content-Length")), 10u);
  ASSERT_TRUE(connection.Send(
      BuildRequest("POST", "/v1/localize", {{"Content-Type", "application/json"}}, body)));
  ExpectLocalized(connection.Read(), &response);

  // Refused from its headers: no "100 Continue", just the answer.
  HttpConnection refused;
  ASSERT_TRUE(refused.Connect(port_));
  ASSERT_TRUE(refused.Send(BuildRequest(
      "POST", "/v1/localize", {{"Content-Type", "application/json"}, {"Expect", "100-continue"}},
      "", size_t{50} << 20)));
  ExpectError(refused.Read(5000), 413, "INVALID_ARGUMENT", "BODY_TOO_LARGE");
}

// Over --max-connections a new connection gets 503 TOO_MANY_CONNECTIONS and is closed; the
// open ones keep working, and once one closes a newcomer is served again.
TEST_F(ServerTest, ConnectionCapRefusesTheExtraOnesOnly) {
  options_.max_connections = 2;
  Start();
  HttpConnection a, b, extra;
  ASSERT_TRUE(a.Connect(port_));
  ASSERT_TRUE(b.Connect(port_));
  ASSERT_TRUE(a.Send(BuildRequest("GET", "/healthz", {}, "")));
  auto first = a.Read(5000);  // a is surely counted before the next connect
  ASSERT_TRUE(first);
  EXPECT_EQ(first->status, 200);
  ASSERT_TRUE(b.Send(BuildRequest("GET", "/healthz", {}, "")));
  ASSERT_TRUE(b.Read(5000));
  ASSERT_TRUE(extra.Connect(port_));
  ExpectError(extra.Read(5000), 503, "UNAVAILABLE", "TOO_MANY_CONNECTIONS");
  EXPECT_TRUE(extra.WaitForClose(3000));
  // The two open connections are unaffected.
  ASSERT_TRUE(a.Send(BuildRequest("GET", "/v1/map", {}, "")));
  auto map = a.Read(5000);
  ASSERT_TRUE(map);
  EXPECT_EQ(map->status, 200);
  // One leaves: a newcomer is served (the server notices the close asynchronously).
  b.Close();
  bool served = false;
  for (int attempt = 0; attempt < 50 && !served; ++attempt) {
    HttpConnection late;
    if (!late.Connect(port_) || !late.Send(BuildRequest("GET", "/healthz", {}, ""))) continue;
    auto reply = late.Read(5000);
    served = reply && reply->status == 200;
    if (!served) std::this_thread::sleep_for(50ms);
  }
  EXPECT_TRUE(served);
  // Over the connection that stayed open (a new one could meet the cap again).
  ASSERT_TRUE(a.Send(BuildRequest("GET", "/metrics", {}, "")));
  auto metrics = a.Read(5000);
  ASSERT_TRUE(metrics);
  EXPECT_THAT(metrics->body,
              ::testing::ContainsRegex("citypose_http_connections_rejected_total [1-9]"));
}

TEST_F(ServerTest, TimeoutsCloseStalledConnections) {
  options_.idle_timeout = 300ms;
  options_.header_timeout = 300ms;
  options_.body_timeout = 300ms;
  Start();
  // Idle: connected, never sends a byte.
  HttpConnection idle;
  ASSERT_TRUE(idle.Connect(port_));
  EXPECT_TRUE(idle.WaitForClose(3000));
  // Slow headers (slowloris): the header timeout runs from the first byte.
  HttpConnection slow_headers;
  ASSERT_TRUE(slow_headers.Connect(port_));
  ASSERT_TRUE(slow_headers.Send("GET /healthz HTTP/1.1\r\nHost: x\r\n"));
  EXPECT_TRUE(slow_headers.WaitForClose(3000));
  // Slow body: headers complete, the body stalls.
  HttpConnection slow_body;
  ASSERT_TRUE(slow_body.Connect(port_));
  ASSERT_TRUE(slow_body.Send(
      BuildRequest("POST", "/v1/localize", {{"Content-Type", "application/json"}}, "", 1000)));
  ASSERT_TRUE(slow_body.Send("{\"sensor\":"));
  EXPECT_TRUE(slow_body.WaitForClose(3000));
  // A keep-alive connection that goes quiet after a request is closed after the idle time.
  HttpConnection keep;
  ASSERT_TRUE(keep.Connect(port_));
  ASSERT_TRUE(keep.Send(BuildRequest("GET", "/healthz", {}, "")));
  ASSERT_TRUE(keep.Read(3000).has_value());
  EXPECT_TRUE(keep.WaitForClose(3000));
  EXPECT_EQ(gated_->entered(), 0);
  auto metrics = Fetch(port_, "GET", "/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_THAT(metrics->body, HasSubstr("route=\"/v1/localize\",method=\"POST\",code=\"408\"} 1"));
}

TEST_F(ServerTest, QueueFullAnswers503WhileAcceptedRequestsSucceed) {
  Start();  // 2 workers + 2 waiting
  const std::string body = JsonBody();
  auto accepted = SendHeld(4);
  ASSERT_TRUE(gated_->WaitEntered(2));
  // Up to 10 s: on a loaded 2-core machine the two queued uploads can take a while to arrive.
  for (int i = 0; i < 1000 && pool_->queue_depth() < 2; ++i) std::this_thread::sleep_for(10ms);
  ASSERT_EQ(pool_->queue_depth(), 2u);
  for (int i = 0; i < 3; ++i) {
    auto refused = PostJson(body);
    ExpectError(refused, 503, "UNAVAILABLE", "QUEUE_FULL");
    EXPECT_EQ(refused->Header("Retry-After"), "1");
  }
  gated_->Open();
  ExpectAllLocalized(&accepted);
  auto metrics = Fetch(port_, "GET", "/metrics");
  EXPECT_THAT(metrics->body,
              HasSubstr("citypose_rejected_requests_total{reason=\"queue_full\"} 3"));
  EXPECT_THAT(metrics->body, HasSubstr("code=\"503\"} 3"));
}

TEST_F(ServerTest, QueuedRequestHears504AtItsDeadlineNotWhenAWorkerFrees) {
  Start();  // 2 workers + 2 waiting
  auto held = SendHeld(2);
  ASSERT_TRUE(gated_->WaitEntered(2));
  // Both workers are held (for up to the default 10 s deadline); this one waits in the queue.
  json quick = Request();
  quick["options"]["deadlineMs"] = 300;
  const auto sent = std::chrono::steady_clock::now();
  auto reply = PostJson(JsonBody(quick));
  const auto waited = std::chrono::steady_clock::now() - sent;
  ExpectError(reply, 504, "DEADLINE_EXCEEDED", "DEADLINE_EXCEEDED");
  EXPECT_THAT(reply->body, HasSubstr("waited for a worker"));
  EXPECT_GE(waited, 300ms);
  EXPECT_LT(waited, 3s);  // the held workers are still held: it did not wait for them
  EXPECT_EQ(gated_->entered(), 2);
  EXPECT_EQ(pool_->queue_depth(), 0u);  // its place in the queue is free again
  gated_->Open();
  ExpectAllLocalized(&held);
  auto metrics = Fetch(port_, "GET", "/metrics");
  EXPECT_THAT(metrics->body,
              HasSubstr("citypose_rejected_requests_total{reason=\"deadline_in_queue\"} 1"));
}

TEST_F(ServerTest, ClientThatHangsUpMidUploadCostsNothing) {
  Start();
  const std::string body = JsonBody();
  for (int i = 0; i < 5; ++i) {
    HttpConnection connection;
    ASSERT_TRUE(connection.Connect(port_));
    ASSERT_TRUE(connection.Send(BuildRequest(
        "POST", "/v1/localize", {{"Content-Type", "application/json"}}, "", body.size())));
    ASSERT_TRUE(connection.Send(body.substr(0, body.size() / 3)));
    connection.Close();
  }
  for (int i = 0; i < 200 && service_->counters().inflight_requests.load() > 0; ++i) {
    std::this_thread::sleep_for(10ms);
  }
  EXPECT_EQ(service_->counters().inflight_requests.load(), 0);
  EXPECT_EQ(gated_->entered(), 0);  // nothing reached a worker
  EXPECT_EQ(pool_->queue_depth(), 0u);
  v1::LocalizeResponse response;
  ExpectLocalized(PostJson(body), &response);
}

TEST_F(ServerTest, ClientThatHangsUpMidEstimateCancelsIt) {
  Start();
  gated_->Close();
  HttpConnection connection;
  ASSERT_TRUE(connection.Connect(port_));
  ASSERT_TRUE(connection.Send(
      BuildRequest("POST", "/v1/localize", {{"Content-Type", "application/json"}}, JsonBody())));
  ASSERT_TRUE(gated_->WaitEntered(1));
  connection.Close();
  // The estimator sees its cancellation flag and stops; the worker is free again.
  EXPECT_TRUE(gated_->WaitCancelled(1, 5s));
  EXPECT_TRUE(pool_->WaitIdle(5s));
  gated_->Open();
  v1::LocalizeResponse response;
  ExpectLocalized(PostJson(JsonBody()), &response);
}

TEST_F(ServerTest, ShutdownDrainsInFlightRequests) {
  Start();
  gated_->Close();
  HttpConnection connection;
  ASSERT_TRUE(connection.Connect(port_));
  ASSERT_TRUE(connection.Send(
      BuildRequest("POST", "/v1/localize", {{"Content-Type", "application/json"}}, JsonBody())));
  ASSERT_TRUE(gated_->WaitEntered(1));
  // A request whose headers are in but whose body is still coming is in flight too.
  HttpConnection slow;
  ASSERT_TRUE(slow.Connect(port_));
  const std::string body = JsonBody();
  ASSERT_TRUE(slow.Send(BuildRequest("POST", "/v1/localize", {{"Content-Type", "application/json"}},
                                     "", body.size())));
  ASSERT_TRUE(slow.Send(body.substr(0, 100)));
  std::this_thread::sleep_for(100ms);

  auto drained = std::async(std::launch::async, [&] { return http_->Shutdown(10s); });
  std::this_thread::sleep_for(200ms);
  EXPECT_TRUE(service_->draining());
  EXPECT_FALSE(service_->ready());
  HttpConnection late;
  EXPECT_FALSE(late.Connect(port_) && late.Send(BuildRequest("GET", "/healthz", {}, "")) &&
               late.Read(1000).has_value());  // no longer accepting
  ASSERT_TRUE(slow.Send(body.substr(100)));
  gated_->Open();
  for (HttpConnection* c : {&connection, &slow}) {
    auto reply = c->Read();
    v1::LocalizeResponse response;
    ExpectLocalized(reply, &response);
    EXPECT_EQ(reply->Header("Connection"), "close");
  }
  EXPECT_TRUE(drained.get());
}

TEST_F(ServerTest, ShutdownCancelsWhatOutlivesTheDrain) {
  Start();
  gated_->Close();
  HttpConnection connection;
  ASSERT_TRUE(connection.Connect(port_));
  ASSERT_TRUE(connection.Send(
      BuildRequest("POST", "/v1/localize", {{"Content-Type", "application/json"}}, JsonBody())));
  ASSERT_TRUE(gated_->WaitEntered(1));
  const auto start = std::chrono::steady_clock::now();
  EXPECT_FALSE(http_->Shutdown(300ms));
  EXPECT_LT(std::chrono::steady_clock::now() - start, 3s);
  EXPECT_TRUE(gated_->WaitCancelled(1, 5s));
}

TEST(ResolveFacadeModelTest, NoneAutoAndAPath) {
  EXPECT_EQ(ResolveFacadeModel("none", {""}), "");
  EXPECT_EQ(ResolveFacadeModel("/some/model.yml.gz", {}), "/some/model.yml.gz");
  // auto: the first directory that has models/cnn_segmenter.onnx, else nothing.
  const std::string missing =
      ::testing::TempDir() + "/citypose_no_models_" + std::to_string(::getpid());
  EXPECT_EQ(ResolveFacadeModel("auto", {missing}), "");
  EXPECT_EQ(ResolveFacadeModel("auto", {missing, CITYPOSE_SOURCE_DIR}),
            std::string(CITYPOSE_SOURCE_DIR) + "/" + kDefaultCnnModelRelativePath);
}

TEST(ServerMapPackTest, AMapPackServesTheSameCity) {
  const std::string osm =
      ::testing::TempDir() + "/citypose_pack_city_" + std::to_string(::getpid()) + ".osm";
  const std::string pack =
      ::testing::TempDir() + "/citypose_pack_city_" + std::to_string(::getpid()) + ".cpmap";
  citypose::testing::WriteTestCityOsm(osm);
  auto imported = ImportMapFile(osm, ImportOptions{});
  ASSERT_TRUE(imported.ok()) << imported.status().ToString();
  ASSERT_TRUE(WriteMapPack(pack, imported->buildings).ok());
  auto backend = CityMapBackend::Load(pack, {});
  ASSERT_TRUE(backend.ok()) << backend.status().ToString();
  EXPECT_EQ((*backend)->map_info().buildings, 9u);

  ServerOptions options;
  options.listen_address = "127.0.0.1";
  options.port = 0;
  options.workers = 1;
  options.access_log = false;
  Metrics metrics;
  WorkerPool pool(options.workers, options.queue_capacity);
  Service service(options, backend->get(), &pool, &metrics, ApiKeys());
  HttpServer http(options, &service, &metrics);
  ASSERT_TRUE(http.Start().ok());
  auto buildings = Fetch(http.port(), "GET", "/v1/buildings?lat=47.0&lon=8.0&radiusM=200");
  ASSERT_TRUE(buildings);
  EXPECT_EQ(json::parse(buildings->body)["features"].size(), 9u);
  auto map = Fetch(http.port(), "GET", "/v1/map");
  ASSERT_TRUE(map);
  EXPECT_GT(json::parse(map->body)["cache"]["misses"].get<int>(), 0);  // tiles read from the pack
  EXPECT_TRUE(http.Shutdown(1s));
  pool.Shutdown();

  // A damaged pack is refused at load.
  std::string bytes;
  {
    std::ifstream in(pack, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  bytes.resize(bytes.size() / 2);
  std::ofstream(pack, std::ios::binary | std::ios::trunc) << bytes;
  EXPECT_FALSE(CityMapBackend::Load(pack, {}).ok());
}

}  // namespace
}  // namespace citypose::server
