#include "server/metrics.h"

#include <cmath>
#include <cstdio>

#ifndef CITYPOSE_VERSION
#define CITYPOSE_VERSION "unknown"
#endif
#ifndef CITYPOSE_GIT_REVISION
#define CITYPOSE_GIT_REVISION "unknown"
#endif

namespace citypose::server {
namespace {

// Request latency: from 1 ms (health checks) to 30 s (a slow estimate near its deadline).
const std::vector<double> kRequestBuckets = {0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1,
                                             0.25,  0.5,    1.0,   2.5,  5.0,   10.0, 30.0};
// Estimator stages: 0.1 ms (validation) to 10 s.
const std::vector<double> kStageBuckets = {0.0001, 0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025,
                                           0.05,   0.1,    0.25,  0.5,    1.0,   2.5,  10.0};

// Reported 1-sigma horizontal accuracy: from a confident answer's decimetres to a poor fix.
const std::vector<double> kAccuracyBuckets = {0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0};

std::string FormatValue(double v) {
  if (std::isnan(v)) return "NaN";
  if (std::isinf(v)) return v > 0 ? "+Inf" : "-Inf";
  char buffer[40];
  std::snprintf(buffer, sizeof(buffer), "%.15g", v);  // 0.005 stays "0.005"
  return buffer;
}

void Header(std::string* out, std::string_view name, std::string_view type, std::string_view help) {
  out->append("# HELP ").append(name).append(" ").append(help).append("\n");
  out->append("# TYPE ").append(name).append(" ").append(type).append("\n");
}

void Sample(std::string* out, std::string_view name, std::string_view labels, double value) {
  out->append(name);
  if (!labels.empty()) out->append("{").append(labels).append("}");
  out->append(" ").append(FormatValue(value)).append("\n");
}

}  // namespace

std::string EscapeLabel(std::string_view value) {
  std::string out;
  for (char c : value) {
    if (c == '\\' || c == '"') {
      out.push_back('\\');
      out.push_back(c);
    } else if (c == '\n') {
      out.append("\\n");
    } else {
      out.push_back(c);
    }
  }
  return out;
}

Histogram::Histogram(std::vector<double> upper_bounds)
    : upper_bounds_(std::move(upper_bounds)), counts_(upper_bounds_.size() + 1, 0) {}

void Histogram::Observe(double value) {
  size_t i = 0;
  while (i < upper_bounds_.size() && value > upper_bounds_[i]) ++i;
  ++counts_[i];
  sum_ += value;
  ++count_;
}

void Histogram::Render(std::string_view name, std::string_view labels, std::string* out) const {
  const std::string prefix = labels.empty() ? "" : std::string(labels) + ",";
  uint64_t cumulative = 0;
  for (size_t i = 0; i <= upper_bounds_.size(); ++i) {
    cumulative += counts_[i];
    const std::string le = i < upper_bounds_.size() ? FormatValue(upper_bounds_[i]) : "+Inf";
    Sample(out, std::string(name) + "_bucket", prefix + "le=\"" + le + "\"",
           static_cast<double>(cumulative));
  }
  Sample(out, std::string(name) + "_sum", labels, sum_);
  Sample(out, std::string(name) + "_count", labels, static_cast<double>(count_));
}

Metrics::Metrics() = default;

void Metrics::RecordRequest(std::string_view route, std::string_view method, int code,
                            double seconds) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++requests_[{std::string(route), std::string(method), code}];
  auto it = durations_.find(route);
  if (it == durations_.end())
    it = durations_.emplace(std::string(route), Histogram(kRequestBuckets)).first;
  it->second.Observe(seconds);
}

void Metrics::RecordStage(std::string_view stage, double seconds) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = stages_.find(std::string(stage));
  if (it == stages_.end()) it = stages_.emplace(std::string(stage), Histogram(kStageBuckets)).first;
  it->second.Observe(seconds);
}

void Metrics::RecordAnswer(std::string_view status, double horizontal_accuracy_m) {
  if (!std::isfinite(horizontal_accuracy_m)) return;
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = answers_.find(status);
  if (it == answers_.end())
    it = answers_.emplace(std::string(status), Histogram(kAccuracyBuckets)).first;
  it->second.Observe(horizontal_accuracy_m);
}

void Metrics::RecordRejection(std::string_view reason) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++rejections_[std::string(reason)];
}

void Metrics::RecordConnection() {
  std::lock_guard<std::mutex> lock(mutex_);
  ++connections_;
}

void Metrics::RecordRejectedConnection() {
  std::lock_guard<std::mutex> lock(mutex_);
  ++rejected_connections_;
}

std::string Metrics::Render(const MetricsSnapshot& s) const {
  std::string out;
  out.reserve(8192);
  Header(&out, "citypose_build_info", "gauge", "Build of the running server (value is always 1).");
  Sample(&out, "citypose_build_info",
         "version=\"" + EscapeLabel(CITYPOSE_VERSION) + "\",revision=\"" +
             EscapeLabel(CITYPOSE_GIT_REVISION) + "\",compiler=\"" + EscapeLabel(__VERSION__) +
             "\"",
         1);
  Header(&out, "citypose_ready", "gauge",
         "1 when the map is loaded and the server is not draining.");
  Sample(&out, "citypose_ready", "", s.ready ? 1 : 0);
  Header(&out, "citypose_draining", "gauge",
         "1 after SIGTERM/SIGINT, while in-flight work drains.");
  Sample(&out, "citypose_draining", "", s.draining ? 1 : 0);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    Header(&out, "citypose_http_requests_total", "counter",
           "HTTP requests answered, by route template, method and status code.");
    for (const auto& [key, count] : requests_) {
      const auto& [route, method, code] = key;
      Sample(&out, "citypose_http_requests_total",
             "route=\"" + EscapeLabel(route) + "\",method=\"" + EscapeLabel(method) + "\",code=\"" +
                 std::to_string(code) + "\"",
             static_cast<double>(count));
    }
    Header(&out, "citypose_http_request_duration_seconds", "histogram",
           "From the request headers read to the response written, by route template.");
    for (const auto& [route, histogram] : durations_) {
      histogram.Render("citypose_http_request_duration_seconds",
                       "route=\"" + EscapeLabel(route) + "\"", &out);
    }
    Header(&out, "citypose_estimator_stage_duration_seconds", "histogram",
           "Wall time per localize stage (queue wait, decode and each estimator stage).");
    for (const auto& [stage, histogram] : stages_) {
      histogram.Render("citypose_estimator_stage_duration_seconds",
                       "stage=\"" + EscapeLabel(stage) + "\"", &out);
    }
    Header(&out, "citypose_localize_horizontal_accuracy_meters", "histogram",
           "The 1-sigma horizontal accuracy each localize answer reported "
           "(quality.horizontalAccuracyM), by quality.status; _count is the status mix.");
    for (const auto& [status, histogram] : answers_) {
      histogram.Render("citypose_localize_horizontal_accuracy_meters",
                       "status=\"" + EscapeLabel(status) + "\"", &out);
    }
    Header(&out, "citypose_rejected_requests_total", "counter",
           "Localize requests answered without running: 503 (queue_full, draining) or 504 "
           "when the deadline passed while queued (deadline_in_queue), by reason.");
    for (const char* reason : {"queue_full", "draining", "deadline_in_queue"}) {
      auto it = rejections_.find(reason);
      Sample(&out, "citypose_rejected_requests_total", std::string("reason=\"") + reason + "\"",
             it == rejections_.end() ? 0.0 : static_cast<double>(it->second));
    }
    Header(&out, "citypose_http_connections_total", "counter", "TCP connections accepted.");
    Sample(&out, "citypose_http_connections_total", "", static_cast<double>(connections_));
    Header(&out, "citypose_http_connections_rejected_total", "counter",
           "TCP connections refused with 503 over --max-connections.");
    Sample(&out, "citypose_http_connections_rejected_total", "",
           static_cast<double>(rejected_connections_));
  }
  Header(&out, "citypose_http_open_connections", "gauge", "TCP connections open now.");
  Sample(&out, "citypose_http_open_connections", "", s.open_connections);
  Header(&out, "citypose_http_inflight_requests", "gauge",
         "Requests whose headers were read and whose response is not yet written.");
  Sample(&out, "citypose_http_inflight_requests", "", s.inflight_requests);
  Header(&out, "citypose_queue_depth", "gauge", "Localize jobs waiting for a worker.");
  Sample(&out, "citypose_queue_depth", "", s.queue_depth);
  Header(&out, "citypose_queue_capacity", "gauge",
         "Jobs that may wait before 503 (--queue-capacity).");
  Sample(&out, "citypose_queue_capacity", "", s.queue_capacity);
  Header(&out, "citypose_workers", "gauge", "Estimator worker threads (--workers).");
  Sample(&out, "citypose_workers", "", s.workers);
  Header(&out, "citypose_workers_busy", "gauge", "Workers running a job now.");
  Sample(&out, "citypose_workers_busy", "", s.workers_busy);
  Header(&out, "citypose_tile_cache_hits_total", "counter",
         "Tile cache lookups served from memory.");
  Sample(&out, "citypose_tile_cache_hits_total", "", s.cache_hits);
  Header(&out, "citypose_tile_cache_misses_total", "counter",
         "Tile cache lookups that loaded a tile.");
  Sample(&out, "citypose_tile_cache_misses_total", "", s.cache_misses);
  Header(&out, "citypose_tile_cache_evictions_total", "counter",
         "Tiles evicted for the byte budget.");
  Sample(&out, "citypose_tile_cache_evictions_total", "", s.cache_evictions);
  Header(&out, "citypose_tile_cache_bytes", "gauge", "Bytes held by cached tiles.");
  Sample(&out, "citypose_tile_cache_bytes", "", s.cache_bytes);
  Header(&out, "citypose_tile_cache_capacity_bytes", "gauge", "The tile cache's byte budget.");
  Sample(&out, "citypose_tile_cache_capacity_bytes", "", s.cache_capacity_bytes);
  Header(&out, "citypose_tile_cache_tiles", "gauge", "Tiles in the cache now.");
  Sample(&out, "citypose_tile_cache_tiles", "", s.cache_tiles);
  Header(&out, "citypose_map_buildings", "gauge", "Buildings in the loaded map.");
  Sample(&out, "citypose_map_buildings", "", s.map_buildings);
  return out;
}

}  // namespace citypose::server
