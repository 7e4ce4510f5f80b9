#include "tools/eval/eval_metrics.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <numeric>

#include "core/geo/rotation.h"

namespace citypose::eval {
namespace {

std::string Fmt(const char* format, double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), format, v);
  return buf;
}

double Mean(const std::vector<double>& v) {
  return v.empty() ? 0.0 : std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
}

double ShareBelow(const std::vector<double>& v, double threshold) {
  if (v.empty()) return 0.0;
  const auto n = std::count_if(v.begin(), v.end(), [&](double x) { return x < threshold; });
  return static_cast<double>(n) / static_cast<double>(v.size());
}

}  // namespace

double RotationErrorDeg(const Eigen::Matrix3d& world_from_cam_est,
                        const Eigen::Matrix3d& world_from_cam_true) {
  return RotationAngleBetweenDeg(world_from_cam_est, world_from_cam_true);
}

double VerticalErrorDeg(const Eigen::Matrix3d& world_from_cam_est,
                        const Eigen::Matrix3d& world_from_cam_true) {
  const Eigen::Vector3d a = world_from_cam_est.transpose() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d b = world_from_cam_true.transpose() * Eigen::Vector3d::UnitZ();
  return RadToDeg(std::atan2(a.cross(b).norm(), a.dot(b)));
}

double HeadingErrorDeg(const Eigen::Matrix3d& world_from_cam_est,
                       const Eigen::Matrix3d& world_from_cam_true) {
  // ENU: the optical axis (camera z) in the ground plane, heading clockwise from north.
  const Eigen::Vector3d a = world_from_cam_est.col(2);
  const Eigen::Vector3d b = world_from_cam_true.col(2);
  const double ha = std::atan2(a.x(), a.y());
  const double hb = std::atan2(b.x(), b.y());
  return RadToDeg(std::remainder(ha - hb, 2.0 * std::numbers::pi));
}

double PositionErrorM(const LatLon& est, const LatLon& truth) {
  return GeodesicDistanceM(est, truth);
}

Eigen::Vector2d PositionErrorEnu(const LatLon& est, const LatLon& truth) {
  return LocalEnuFrame(truth).EnuFromWgs84(est).head<2>();
}

std::array<double, 3> GaussianEllipseShares() {
  return {1.0 - std::exp(-0.5), 1.0 - std::exp(-2.0), 1.0 - std::exp(-4.5)};
}

EllipseCoverage ComputeEllipseCoverage(const std::vector<double>& mahalanobis_sq) {
  EllipseCoverage c;
  c.count = mahalanobis_sq.size();
  if (c.count == 0) return c;
  for (int k = 1; k <= 3; ++k) {
    const double r2 = k * k;
    c.share[k - 1] = static_cast<double>(std::count_if(mahalanobis_sq.begin(), mahalanobis_sq.end(),
                                                       [r2](double d) { return d <= r2; })) /
                     c.count;
  }
  c.median_mahalanobis_sq = Median(mahalanobis_sq);
  return c;
}

bool TableThresholds::IsValid(std::string* error) const {
  auto check = [&](const std::array<double, 3>& t, const char* what) {
    for (size_t i = 0; i < t.size(); ++i) {
      if (!(std::isfinite(t[i]) && t[i] > 0.0) || (i > 0 && !(t[i] > t[i - 1]))) {
        if (error) *error = std::string(what) + " thresholds must be positive and increasing";
        return false;
      }
    }
    return true;
  };
  return check(rotation_deg, "rotation") && check(position_m, "position");
}

double Median(std::vector<double> values) { return Percentile(std::move(values), 50.0); }

double Percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const double rank = std::clamp(p, 0.0, 100.0) / 100.0 * static_cast<double>(values.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(rank));
  const size_t hi = std::min(lo + 1, values.size() - 1);
  const double f = rank - static_cast<double>(lo);
  return values[lo] + f * (values[hi] - values[lo]);
}

AccuracyRow ComputeAccuracyRow(const ErrorList& errors, const TableThresholds& thresholds) {
  AccuracyRow row;
  row.count = errors.rotation_deg.size();
  for (size_t i = 0; i < 3; ++i) {
    row.rotation_share[i] = ShareBelow(errors.rotation_deg, thresholds.rotation_deg[i]);
    row.position_share[i] = ShareBelow(errors.position_m, thresholds.position_m[i]);
  }
  row.rotation_median_deg = Median(errors.rotation_deg);
  row.position_median_m = Median(errors.position_m);
  row.rotation_mean_deg = Mean(errors.rotation_deg);
  row.position_mean_m = Mean(errors.position_m);
  return row;
}

WorseThanSensor ComputeWorseThanSensor(const ErrorList& sensor, const ErrorList& estimate,
                                       double rotation_tolerance_deg, double position_tolerance_m) {
  WorseThanSensor w;
  const size_t n = std::min({sensor.rotation_deg.size(), sensor.position_m.size(),
                             estimate.rotation_deg.size(), estimate.position_m.size()});
  w.count = n;
  if (n == 0) return w;
  size_t rot = 0, pos = 0, either = 0;
  for (size_t i = 0; i < n; ++i) {
    const bool r = estimate.rotation_deg[i] > sensor.rotation_deg[i] + rotation_tolerance_deg;
    const bool p = estimate.position_m[i] > sensor.position_m[i] + position_tolerance_m;
    rot += r;
    pos += p;
    either += (r || p);
  }
  const double dn = static_cast<double>(n);
  w.rotation_share = static_cast<double>(rot) / dn;
  w.position_share = static_cast<double>(pos) / dn;
  w.either_share = static_cast<double>(either) / dn;
  return w;
}

void TimingCollector::Add(const std::vector<std::pair<std::string, double>>& timings_ms) {
  for (const auto& [stage, ms] : timings_ms) {
    auto it = std::find(stages_.begin(), stages_.end(), stage);
    if (it == stages_.end()) {
      stages_.push_back(stage);
      values_.emplace_back();
      it = stages_.end() - 1;
    }
    values_[static_cast<size_t>(it - stages_.begin())].push_back(ms);
  }
}

std::vector<TimingCollector::StageSummary> TimingCollector::Summaries() const {
  std::vector<StageSummary> out;
  for (size_t i = 0; i < stages_.size(); ++i) {
    StageSummary s;
    s.stage = stages_[i];
    s.count = values_[i].size();
    s.median_ms = Median(values_[i]);
    s.p95_ms = Percentile(values_[i], 95.0);
    s.mean_ms = Mean(values_[i]);
    out.push_back(std::move(s));
  }
  return out;
}

AccuracyRow PaperRow() {
  AccuracyRow row;
  row.count = 32;
  row.rotation_share = {0.50, 0.844, 0.906};
  row.position_share = {0.594, 0.688, 0.875};
  return row;
}

std::string FormatAccuracyTable(const std::vector<NamedRow>& rows,
                                const TableThresholds& thresholds) {
  constexpr int kLabelWidth = 22;
  constexpr int kColumnWidth = 12;
  std::string out;
  auto line = [&](const std::string& label, const std::vector<std::string>& cells) {
    char buf[64];
    std::snprintf(buf, sizeof(buf), "%-*s", kLabelWidth, label.c_str());
    out += buf;
    for (const std::string& c : cells) {
      std::snprintf(buf, sizeof(buf), "%*s", kColumnWidth, c.c_str());
      out += buf;
    }
    out += "\n";
  };
  std::vector<std::string> header;
  for (const NamedRow& r : rows) header.push_back(r.name);
  line("", header);
  std::vector<std::string> counts;
  for (const NamedRow& r : rows) counts.push_back(std::to_string(r.row.count));
  line("scenes", counts);
  auto shares = [&](const char* what, const char* unit, double t, auto get) {
    std::vector<std::string> cells;
    for (const NamedRow& r : rows) cells.push_back(Fmt("%.1f %%", 100.0 * get(r.row)));
    line(std::string(what) + " < " + Fmt("%g", t) + " " + unit, cells);
  };
  for (size_t i = 0; i < 3; ++i) {
    shares("rotation", "deg", thresholds.rotation_deg[i],
           [i](const AccuracyRow& r) { return r.rotation_share[i]; });
  }
  for (size_t i = 0; i < 3; ++i) {
    shares("position", "m", thresholds.position_m[i],
           [i](const AccuracyRow& r) { return r.position_share[i]; });
  }
  auto stat = [&](const char* label, const char* format, auto get) {
    std::vector<std::string> cells;
    for (const NamedRow& r : rows) cells.push_back(r.has_medians ? Fmt(format, get(r.row)) : "-");
    line(label, cells);
  };
  stat("rotation median", "%.2f deg", [](const AccuracyRow& r) { return r.rotation_median_deg; });
  stat("position median", "%.2f m", [](const AccuracyRow& r) { return r.position_median_m; });
  stat("rotation mean", "%.2f deg", [](const AccuracyRow& r) { return r.rotation_mean_deg; });
  stat("position mean", "%.2f m", [](const AccuracyRow& r) { return r.position_mean_m; });
  return out;
}

std::string FormatTimingTable(const std::vector<TimingCollector::StageSummary>& stages) {
  std::string out;
  char buf[160];
  std::snprintf(buf, sizeof(buf), "%-22s%8s%12s%12s%12s\n", "stage", "n", "median ms", "p95 ms",
                "mean ms");
  out += buf;
  for (const auto& s : stages) {
    std::snprintf(buf, sizeof(buf), "%-22s%8zu%12.1f%12.1f%12.1f\n", s.stage.c_str(), s.count,
                  s.median_ms, s.p95_ms, s.mean_ms);
    out += buf;
  }
  return out;
}

}  // namespace citypose::eval
