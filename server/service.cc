#include "server/service.h"

#include <charconv>
#include <cmath>
#include <nlohmann/json.hpp>

#include "core/estimate/position_uncertainty.h"
#include "core/map/building.h"
#include "proto/image_decode.h"
#include "proto/localize_codec.h"
#include "server/multipart.h"

namespace citypose::server {
namespace {

using json = nlohmann::json;
using Clock = std::chrono::steady_clock;
using wire::ApiError;

enum class Route { kHealthz, kReadyz, kMetrics, kMap, kBuildings, kLocalize, kUnknown };

struct RouteInfo {
  Route route;
  std::string_view path_template;
  std::string_view method;
  bool needs_key;  // health, readiness and metrics stay open for load balancers and scrapers
};

constexpr RouteInfo kRoutes[] = {
    {Route::kHealthz, "/healthz", "GET", false},
    {Route::kReadyz, "/readyz", "GET", false},
    {Route::kMetrics, "/metrics", "GET", false},
    {Route::kMap, "/v1/map", "GET", true},
    {Route::kBuildings, "/v1/buildings", "GET", true},
    {Route::kLocalize, "/v1/localize", "POST", true},
};

std::string_view PathOf(std::string_view target) { return target.substr(0, target.find('?')); }

std::string_view QueryOf(std::string_view target) {
  const size_t q = target.find('?');
  return q == std::string_view::npos ? std::string_view() : target.substr(q + 1);
}

const RouteInfo* Resolve(std::string_view target) {
  std::string_view path = PathOf(target);
  if (path == "/localize") path = "/v1/localize";  // the short alias of DESIGN.md §3
  for (const RouteInfo& info : kRoutes) {
    if (info.path_template == path) return &info;
  }
  return nullptr;
}

double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }
double Millis(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

HttpResponse JsonResponse(int status, const json& body) {
  HttpResponse response;
  response.status = status;
  response.body = body.dump(-1, ' ', false, json::error_handler_t::replace);
  return response;
}

bool HexValue(char c, int* v) {
  if (c >= '0' && c <= '9')
    *v = c - '0';
  else if (c >= 'a' && c <= 'f')
    *v = c - 'a' + 10;
  else if (c >= 'A' && c <= 'F')
    *v = c - 'A' + 10;
  else
    return false;
  return true;
}

// application/x-www-form-urlencoded decoding of one query component; false on a bad escape.
bool PercentDecode(std::string_view in, std::string* out) {
  out->clear();
  for (size_t i = 0; i < in.size(); ++i) {
    if (in[i] == '+') {
      out->push_back(' ');
    } else if (in[i] == '%') {
      int hi = 0, lo = 0;
      if (i + 2 >= in.size() || !HexValue(in[i + 1], &hi) || !HexValue(in[i + 2], &lo)) {
        return false;
      }
      out->push_back(static_cast<char>(hi * 16 + lo));
      i += 2;
    } else {
      out->push_back(in[i]);
    }
  }
  return true;
}

json BoundsJson(const LatLonBox& b) {
  if (b.empty()) return nullptr;
  return {{"minLatitude", b.min_lat},
          {"minLongitude", b.min_lon},
          {"maxLatitude", b.max_lat},
          {"maxLongitude", b.max_lon}};
}

const char* OriginName(BuildingOrigin origin) {
  switch (origin) {
    case BuildingOrigin::kOsmWay:
      return "way";
    case BuildingOrigin::kOsmRelation:
      return "relation";
    case BuildingOrigin::kGeoJson:
      return "geojson";
    case BuildingOrigin::kSynthetic:
      return "synthetic";
  }
  return "unknown";
}

// A RFC 7946 Feature: rings closed (first vertex repeated), outer ring counter-clockwise,
// holes clockwise (as the map stores them), [longitude, latitude] order.
json BuildingFeature(const Building& b) {
  json rings = json::array();
  for (const Ring& ring : b.rings) {
    json coordinates = json::array();
    for (const LatLon& p : ring) coordinates.push_back({p.lon, p.lat});
    if (!ring.empty()) coordinates.push_back({ring.front().lon, ring.front().lat});
    rings.push_back(std::move(coordinates));
  }
  return {{"type", "Feature"},
          {"id", b.source_id},
          {"properties",
           {{"heightM", b.height_m},
            {"minHeightM", b.min_height_m},
            {"heightSource", std::string(HeightSourceName(b.height_source))},
            {"part", b.is_part},
            {"hasParts", b.has_parts},
            {"osmType", OriginName(b.origin)}}},
          {"geometry", {{"type", "Polygon"}, {"coordinates", std::move(rings)}}}};
}

}  // namespace

Service::Service(const ServerOptions& options, const Backend* backend, WorkerPool* pool,
                 Metrics* metrics, ApiKeys api_keys)
    : options_(options),
      backend_(backend),
      pool_(pool),
      metrics_(metrics),
      api_keys_(std::move(api_keys)) {}

std::string_view Service::RouteTemplate(std::string_view target) {
  const RouteInfo* info = Resolve(target);
  return info == nullptr ? "other" : info->path_template;
}

bool Service::ready() const { return !draining_ && backend_->map_info().loaded; }

void Service::CancelAll() {
  std::lock_guard<std::mutex> lock(live_mutex_);
  for (const auto& weak : live_) {
    if (auto flag = weak.lock()) flag->store(true);
  }
}

HttpResponse Service::ErrorResponse(const ApiError& error) const {
  HttpResponse response;
  response.status = error.http_code;
  response.body = wire::WriteErrorJson(error);
  if (error.http_code == 503) {
    response.headers.emplace_back("Retry-After", std::to_string(options_.retry_after_seconds));
  }
  if (error.http_code == 401) {
    // Required by RFC 7235; names the scheme only, never which keys exist.
    response.headers.emplace_back("WWW-Authenticate", "Bearer realm=\"citypose\"");
  }
  return response;
}

std::optional<HttpResponse> Service::OnHeaders(const HttpRequest& head) const {
  return Admit(head, /*check_draining=*/true);
}

std::optional<HttpResponse> Service::Admit(const HttpRequest& head, bool check_draining) const {
  auto refuse = [this](ApiError error) {
    HttpResponse response = ErrorResponse(error);
    response.close = true;
    return std::optional<HttpResponse>(std::move(response));
  };
  const RouteInfo* info = Resolve(head.target);
  if (info == nullptr) {
    return refuse(ApiError::Make(404, "NOT_FOUND", "UNKNOWN_ROUTE",
                                 "no route " + std::string(PathOf(head.target)) +
                                     "; see /v1/localize, /v1/map, /v1/buildings, /healthz, "
                                     "/readyz, /metrics"));
  }
  // HEAD is GET without the body (RFC 9110 §9.3.2): load balancers and `curl -I` probe with it.
  const bool is_get = info->method == "GET";
  if (head.method != info->method && !(is_get && head.method == "HEAD")) {
    const std::string allowed = is_get ? "GET, HEAD" : std::string(info->method);
    HttpResponse response =
        *refuse(ApiError::Make(405, "INVALID_ARGUMENT", "METHOD_NOT_ALLOWED",
                               std::string(info->path_template) + " takes " + allowed));
    response.headers.emplace_back("Allow", allowed);
    return response;
  }
  if (info->needs_key && api_keys_.enabled() &&
      !api_keys_.Accepts(ApiKeys::Presented(head.authorization, head.x_api_key))) {
    return refuse(ApiError::Make(401, "UNAUTHENTICATED", "API_KEY_INVALID",
                                 "a valid API key is required (Authorization: Bearer KEY or "
                                 "X-API-Key: KEY)"));
  }
  if (info->route != Route::kLocalize) return std::nullopt;

  const std::string media = MediaType(head.content_type);
  if (media != "application/json" && media != "multipart/form-data") {
    return refuse(ApiError::Make(
        415, "INVALID_ARGUMENT", "UNSUPPORTED_MEDIA_TYPE",
        "Content-Type must be application/json (base64 image) or multipart/form-data (parts "
        "\"request\" and \"image\"), got \"" +
            head.content_type.substr(0, 100) + "\""));
  }
  if (head.content_length && *head.content_length > options_.max_body_bytes) {
    return refuse(ApiError::Make(413, "INVALID_ARGUMENT", "BODY_TOO_LARGE",
                                 "the body is " + std::to_string(*head.content_length) +
                                     " bytes; the limit is " +
                                     std::to_string(options_.max_body_bytes)));
  }
  if (check_draining && draining_) {
    metrics_->RecordRejection("draining");
    return refuse(ApiError::Make(503, "UNAVAILABLE", "DRAINING",
                                 "the server is shutting down; retry on another replica"));
  }
  return std::nullopt;
}

void Service::Handle(HttpRequest request, std::shared_ptr<std::atomic<bool>> cancelled, Done done) {
  // The HTTP layer already called OnHeaders; checking again keeps Handle() safe to call alone
  // (tests, other front ends). A drain that began since then does not refuse it.
  if (std::optional<HttpResponse> refused = Admit(request, /*check_draining=*/false)) {
    done(std::move(*refused));
    return;
  }
  const RouteInfo* info = Resolve(request.target);
  switch (info->route) {
    case Route::kHealthz:
      done(Healthz());
      return;
    case Route::kReadyz:
      done(Readyz());
      return;
    case Route::kMetrics:
      done(MetricsText());
      return;
    case Route::kMap:
      done(MapInfoJson());
      return;
    case Route::kBuildings:
      done(Buildings(QueryOf(request.target)));
      return;
    case Route::kLocalize:
      Localize(std::move(request), std::move(cancelled), std::move(done));
      return;
    case Route::kUnknown:
      break;
  }
  done(ErrorResponse(ApiError::Make(404, "NOT_FOUND", "UNKNOWN_ROUTE", "no such route")));
}

HttpResponse Service::Healthz() const { return JsonResponse(200, {{"status", "ok"}}); }

HttpResponse Service::Readyz() const {
  if (draining_) {
    return ErrorResponse(ApiError::Make(503, "UNAVAILABLE", "DRAINING", "the server is draining"));
  }
  if (!backend_->map_info().loaded) {
    return ErrorResponse(
        ApiError::Make(503, "UNAVAILABLE", "MAP_NOT_LOADED", "the map is not loaded"));
  }
  return JsonResponse(200, {{"status", "ready"}});
}

HttpResponse Service::MetricsText() const {
  MetricsSnapshot s;
  s.queue_depth = static_cast<double>(pool_->queue_depth());
  s.queue_capacity = static_cast<double>(pool_->queue_capacity());
  s.workers = pool_->num_threads();
  s.workers_busy = pool_->busy();
  s.inflight_requests = static_cast<double>(counters_.inflight_requests.load());
  s.open_connections = static_cast<double>(counters_.open_connections.load());
  s.ready = ready();
  s.draining = draining_;
  const CacheInfo cache = backend_->cache_info();
  s.cache_hits = static_cast<double>(cache.hits);
  s.cache_misses = static_cast<double>(cache.misses);
  s.cache_evictions = static_cast<double>(cache.evictions);
  s.cache_bytes = static_cast<double>(cache.bytes);
  s.cache_capacity_bytes = static_cast<double>(cache.max_bytes);
  s.cache_tiles = static_cast<double>(cache.tiles);
  s.map_buildings = static_cast<double>(backend_->map_info().buildings);
  HttpResponse response;
  response.content_type = "text/plain; version=0.0.4; charset=utf-8";
  response.body = metrics_->Render(s);
  return response;
}

HttpResponse Service::MapInfoJson() const {
  const MapInfo map = backend_->map_info();
  const CacheInfo cache = backend_->cache_info();
  json height_sources = json::object();
  for (const auto& [name, count] : map.height_sources) height_sources[name] = count;
  const uint64_t lookups = cache.hits + cache.misses;
  return JsonResponse(
      200,
      {{"loaded", map.loaded},
       {"source", map.source},
       {"buildings", map.buildings},
       {"tiles", map.tiles},
       {"zoom", map.zoom},
       {"coverage", BoundsJson(map.bounds)},
       {"heightSources", std::move(height_sources)},
       {"cache",
        {{"hits", cache.hits},
         {"misses", cache.misses},
         {"evictions", cache.evictions},
         {"bytes", cache.bytes},
         {"maxBytes", cache.max_bytes},
         {"tiles", cache.tiles},
         {"hitRate",
          lookups == 0 ? 0.0 : static_cast<double>(cache.hits) / static_cast<double>(lookups)}}}});
}

HttpResponse Service::Buildings(std::string_view query) const {
  std::optional<double> lat, lon;
  double radius_m = 100.0;
  std::string key, value;
  while (!query.empty()) {
    const size_t amp = query.find('&');
    const std::string_view pair = query.substr(0, amp);
    query = amp == std::string_view::npos ? std::string_view() : query.substr(amp + 1);
    if (pair.empty()) continue;
    const size_t eq = pair.find('=');
    if (!PercentDecode(pair.substr(0, eq), &key) ||
        !PercentDecode(eq == std::string_view::npos ? "" : pair.substr(eq + 1), &value)) {
      return ErrorResponse(
          ApiError::InvalidArgument("", "INVALID_QUERY", "bad percent-encoding in the query"));
    }
    double number = 0.0;
    const char* end = value.data() + value.size();
    auto [ptr, ec] = std::from_chars(value.data(), end, number);
    if (key != "lat" && key != "lon" && key != "radiusM") {
      return ErrorResponse(ApiError::InvalidArgument(
          key, "UNKNOWN_FIELD", "unknown query parameter \"" + key + "\" (lat, lon, radiusM)"));
    }
    if (value.empty() || ec != std::errc() || ptr != end || !std::isfinite(number)) {
      return ErrorResponse(
          ApiError::InvalidArgument(key, "INVALID_TYPE", key + " must be a finite number"));
    }
    if (key == "lat") lat = number;
    if (key == "lon") lon = number;
    if (key == "radiusM") radius_m = number;
  }
  if (!lat) {
    return ErrorResponse(ApiError::InvalidArgument("lat", "REQUIRED_FIELD_MISSING",
                                                   "lat is required (WGS84 degrees)"));
  }
  if (!lon) {
    return ErrorResponse(ApiError::InvalidArgument("lon", "REQUIRED_FIELD_MISSING",
                                                   "lon is required (WGS84 degrees)"));
  }
  if (*lat < -90 || *lat > 90) {
    return ErrorResponse(
        ApiError::InvalidArgument("lat", "FIELD_OUT_OF_RANGE", "lat must be in [-90, 90]"));
  }
  if (*lon < -180 || *lon > 180) {
    return ErrorResponse(
        ApiError::InvalidArgument("lon", "FIELD_OUT_OF_RANGE", "lon must be in [-180, 180]"));
  }
  if (!(radius_m > 0) || radius_m > options_.max_buildings_radius_m) {
    char limit[32];
    std::snprintf(limit, sizeof(limit), "%g", options_.max_buildings_radius_m);
    return ErrorResponse(ApiError::InvalidArgument(
        "radiusM", "FIELD_OUT_OF_RANGE", std::string("radiusM must be in (0, ") + limit + "]"));
  }
  const LatLon center{*lat, *lon};
  if (Status coverage = backend_->CheckCoverage(center); !coverage.ok()) {
    return ErrorResponse(
        wire::ApiErrorFromStatus(coverage, wire::EstimatorReasonFor(coverage), "lat"));
  }
  StatusOr<std::vector<Building>> buildings = backend_->BuildingsWithin(center, radius_m);
  if (!buildings.ok()) {
    return ErrorResponse(
        wire::ApiErrorFromStatus(buildings.status(), wire::EstimatorReasonFor(buildings.status())));
  }
  json features = json::array();
  for (const Building& b : *buildings) features.push_back(BuildingFeature(b));
  HttpResponse response =
      JsonResponse(200, {{"type", "FeatureCollection"}, {"features", std::move(features)}});
  response.content_type = "application/geo+json";
  return response;
}

namespace {

// Everything a queued localize request carries to its worker.
struct LocalizeJob {
  std::shared_ptr<const std::string> body;  // owns the bytes `image` may point into
  wire::LocalizeRequestData data;
  std::string_view image;
  Clock::time_point received;
  Clock::time_point deadline;
  std::string request_id;
  std::shared_ptr<std::atomic<bool>> cancelled;
  Service::Done done;
};

}  // namespace

void Service::Localize(HttpRequest request, std::shared_ptr<std::atomic<bool>> cancelled,
                       Done done) {
  auto job = std::make_shared<LocalizeJob>();
  job->body = std::make_shared<const std::string>(std::move(request.body));
  job->received = request.received;
  job->request_id = request.request_id;
  job->cancelled = cancelled ? std::move(cancelled) : std::make_shared<std::atomic<bool>>(false);
  job->done = std::move(done);

  wire::RequestParseOptions parse;
  parse.max_deadline_ms = options_.max_deadline_ms;
  std::string_view image_part;
  if (MediaType(request.content_type) == "multipart/form-data") {
    const std::optional<std::string> boundary = MultipartBoundary(request.content_type);
    if (!boundary) {
      job->done(ErrorResponse(ApiError::InvalidArgument(
          "", "INVALID_MULTIPART", "multipart/form-data needs a boundary parameter (1-70 chars)")));
      return;
    }
    StatusOr<std::vector<MultipartPart>> parts = ParseMultipart(*job->body, *boundary);
    if (!parts.ok()) {
      job->done(ErrorResponse(
          ApiError::InvalidArgument("", "INVALID_MULTIPART", parts.status().message())));
      return;
    }
    const MultipartPart* request_part = nullptr;
    const MultipartPart* image = nullptr;
    for (const MultipartPart& part : *parts) {
      const MultipartPart** slot = part.name == "request" ? &request_part
                                   : part.name == "image" ? &image
                                                          : nullptr;
      if (slot == nullptr) {
        job->done(ErrorResponse(ApiError::InvalidArgument(
            part.name, "UNKNOWN_FIELD",
            "unknown multipart part \"" + part.name.substr(0, 64) +
                "\"; send parts \"request\" (JSON) and \"image\" (JPEG or PNG)")));
        return;
      }
      if (*slot != nullptr) {
        job->done(ErrorResponse(
            ApiError::InvalidArgument(part.name, "CONFLICTING_FIELDS",
                                      "multipart part \"" + part.name + "\" is given twice")));
        return;
      }
      *slot = &part;
    }
    if (request_part == nullptr) {
      job->done(ErrorResponse(ApiError::InvalidArgument(
          "request", "REQUIRED_FIELD_MISSING",
          "multipart part \"request\" (the LocalizeRequest JSON without image) is required")));
      return;
    }
    if (image == nullptr || image->body.empty()) {
      job->done(ErrorResponse(
          ApiError::InvalidArgument("image", "REQUIRED_FIELD_MISSING",
                                    "multipart part \"image\" (JPEG or PNG) is required")));
      return;
    }
    parse.image = wire::ImageField::kForbidden;
    auto parsed = wire::ParseLocalizeRequest(request_part->body, parse);
    if (!parsed.ok()) {
      job->done(ErrorResponse(parsed.error()));
      return;
    }
    job->data = std::move(parsed).value();
    image_part = image->body;
  } else {
    auto parsed = wire::ParseLocalizeRequest(*job->body, parse);
    if (!parsed.ok()) {
      job->done(ErrorResponse(parsed.error()));
      return;
    }
    job->data = std::move(parsed).value();
    image_part = job->data.image;  // base64-decoded, owned by the job from here on
  }
  job->image = image_part;

  // Refuse what would be refused anyway before it takes a worker: an image over the pixel
  // budget (from its header, nothing decoded) and a position outside the map.
  wire::DecodeOptions decode;
  decode.max_pixels = options_.max_image_pixels;
  decode.max_side = options_.max_image_side;
  if (auto header = wire::CheckImageBudget(job->image, decode); !header.ok()) {
    job->done(ErrorResponse(header.error()));
    return;
  }
  if (Status coverage = backend_->CheckCoverage(job->data.sensor.position); !coverage.ok()) {
    job->done(ErrorResponse(wire::ApiErrorFromStatus(coverage, "NO_MAP_COVERAGE", "sensor")));
    return;
  }
  job->deadline = job->received + std::chrono::milliseconds(
                                      job->data.deadline_ms.value_or(options_.default_deadline_ms));

  std::function<void()> task = [this, job, decode] {
    const Clock::time_point start = Clock::now();
    metrics_->RecordStage("queue", Seconds(start - job->received));
    if (job->cancelled->load()) {
      // The client is gone: no decode, no estimate. The response is never read.
      job->done(ErrorResponse(wire::ApiErrorFromStatus(
          CancelledError("the client closed the connection"), "CLIENT_CLOSED_REQUEST")));
      return;
    }
    if (start >= job->deadline) {
      job->done(ErrorResponse(wire::ApiErrorFromStatus(
          DeadlineExceededError("the deadline passed while the request waited for a worker"),
          "DEADLINE_EXCEEDED")));
      return;
    }
    wire::ImageHeader header;
    auto image = wire::DecodeImage(job->image, decode, &header);
    const Clock::time_point decoded = Clock::now();
    metrics_->RecordStage("decode", Seconds(decoded - start));
    if (!image.ok()) {
      job->done(ErrorResponse(image.error()));
      return;
    }
    auto camera = wire::ResolveIntrinsics(job->data.intrinsics, header.width, header.height);
    if (!camera.ok()) {
      job->done(ErrorResponse(camera.error()));
      return;
    }
    LocalizeQuery query;
    query.image = std::move(image).value();
    query.camera = *camera;
    query.sensor = job->data.sensor;
    query.mode = job->data.mode;
    query.deadline = job->deadline;
    query.cancelled = job->cancelled.get();
    StatusOr<LocalizeResult> result = backend_->Localize(query);
    const Clock::time_point finished = Clock::now();
    if (!result.ok()) {
      job->done(ErrorResponse(wire::ApiErrorFromStatus(
          result.status(), wire::EstimatorReasonFor(result.status()),
          result.status().code() == StatusCode::kFailedPrecondition ? "sensor" : "")));
      return;
    }
    for (const auto& [stage, ms] : result->timings_ms) {
      if (std::isfinite(ms) && ms >= 0) metrics_->RecordStage(stage, ms / 1000.0);
    }
    metrics_->RecordAnswer(LocalizeStatusName(result->status),
                           EllipseFromCovariance(result->position_covariance).semi_major_m);
    wire::ResponseExtras extras;
    extras.diagnostics = job->data.return_diagnostics;
    extras.request_id = job->request_id;
    extras.image_width = header.width;
    extras.image_height = header.height;
    extras.extra_timings_ms = {{"queue", Millis(start - job->received)},
                               {"decode", Millis(decoded - start)},
                               {"estimate", Millis(finished - decoded)},
                               {"total", Millis(finished - job->received)}};
    HttpResponse response;
    response.body = wire::WriteLocalizeResponse(*result, job->data.sensor, extras);
    job->done(std::move(response));
  };
  {
    std::lock_guard<std::mutex> lock(live_mutex_);
    if (live_.size() >= 64) {
      std::erase_if(live_, [](const auto& weak) { return weak.expired(); });
    }
    live_.push_back(job->cancelled);
  }
  // At the deadline a request still waiting for a worker is answered 504 there and then, and
  // leaves the queue (the pool runs exactly one of task and this).
  std::function<void()> on_expired = [this, job] {
    metrics_->RecordStage("queue", Seconds(Clock::now() - job->received));
    metrics_->RecordRejection("deadline_in_queue");
    job->done(ErrorResponse(wire::ApiErrorFromStatus(
        DeadlineExceededError("the deadline passed while the request waited for a worker"),
        "DEADLINE_EXCEEDED")));
  };
  if (!pool_->TrySubmit(task, job->deadline, std::move(on_expired))) {
    metrics_->RecordRejection(draining_ ? "draining" : "queue_full");
    job->done(ErrorResponse(ApiError::Make(
        503, "UNAVAILABLE", draining_ ? "DRAINING" : "QUEUE_FULL",
        draining_ ? "the server is shutting down; retry on another replica"
                  : "all workers are busy and the queue is full; retry after the Retry-After "
                    "seconds")));
  }
}

}  // namespace citypose::server
