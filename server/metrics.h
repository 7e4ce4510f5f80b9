#pragma once

// Prometheus metrics in the text exposition format (version 0.0.4), base units (seconds,
// bytes), route templates as labels so cardinality stays bounded whatever clients send.

#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <string_view>
#include <tuple>
#include <vector>

namespace citypose::server {

class Histogram {
 public:
  explicit Histogram(std::vector<double> upper_bounds);
  void Observe(double value);
  // `name` without suffix; `labels` like `route="/v1/localize"` (may be empty).
  void Render(std::string_view name, std::string_view labels, std::string* out) const;

 private:
  std::vector<double> upper_bounds_;
  std::vector<uint64_t> counts_;  // per bucket, not cumulative
  double sum_ = 0.0;
  uint64_t count_ = 0;
};

// Everything sampled at scrape time rather than counted (queue depth, cache state).
struct MetricsSnapshot {
  double queue_depth = 0;
  double queue_capacity = 0;
  double workers = 0;
  double workers_busy = 0;
  double inflight_requests = 0;
  double open_connections = 0;
  bool ready = false;
  bool draining = false;
  // Tile cache.
  double cache_hits = 0;
  double cache_misses = 0;
  double cache_evictions = 0;
  double cache_bytes = 0;
  double cache_capacity_bytes = 0;
  double cache_tiles = 0;
  double map_buildings = 0;
};

class Metrics {
 public:
  Metrics();

  // One finished HTTP request. `route` is a template ("/v1/localize", "other"), never the raw
  // target.
  void RecordRequest(std::string_view route, std::string_view method, int code, double seconds);
  // One estimator stage (the names in LocalizeResult::timings_ms, plus "queue" and "decode").
  void RecordStage(std::string_view stage, double seconds);
  // One 200 answer of /v1/localize: its quality.status ("LOCALIZED", ...) and the 1-sigma
  // horizontal accuracy it reported. Why: the status mix and the accuracies over time are what
  // says whether the estimator helps the clients it serves (a map or camera population where
  // LOCALIZED falls, or its accuracy grows, shows here before anyone reads a log).
  void RecordAnswer(std::string_view status, double horizontal_accuracy_m);
  void RecordRejection(std::string_view reason);  // "queue_full", "draining", "deadline_in_queue"
  void RecordConnection();
  void RecordRejectedConnection();  // over ServerOptions::max_connections

  std::string Render(const MetricsSnapshot& snapshot) const;

 private:
  mutable std::mutex mutex_;
  std::map<std::tuple<std::string, std::string, int>, uint64_t> requests_;
  std::map<std::string, Histogram, std::less<>> durations_;  // by route
  std::map<std::string, Histogram, std::less<>> stages_;     // by stage
  std::map<std::string, Histogram, std::less<>> answers_;    // by quality.status
  std::map<std::string, uint64_t> rejections_;
  uint64_t connections_ = 0;
  uint64_t rejected_connections_ = 0;
};

// Escapes a label value for the text format.
std::string EscapeLabel(std::string_view value);

}  // namespace citypose::server
