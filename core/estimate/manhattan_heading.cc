#include "core/estimate/manhattan_heading.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "core/geo/rotation.h"

namespace citypose {
namespace {

constexpr double kQuarterDeg = 90.0;

// Heading of the horizontal direction in the line's plane, degrees modulo 90, or nullopt when
// the plane is (nearly) horizontal.
std::optional<double> HeadingModQuarterDeg(const HorizontalLine& line, double min_norm) {
  const Eigen::Vector3d h = line.plane_normal.cross(Eigen::Vector3d::UnitZ());
  if (!(h.norm() >= min_norm)) return std::nullopt;
  const double a = RadToDeg(std::atan2(h.y(), h.x()));
  double wrapped = std::fmod(a, kQuarterDeg);
  if (wrapped < 0.0) wrapped += kQuarterDeg;
  return wrapped;
}

// Signed difference a - b wrapped to [-45, 45).
double WrappedDifferenceDeg(double a, double b) {
  double d = std::fmod(a - b + 0.5 * kQuarterDeg, kQuarterDeg);
  if (d < 0.0) d += kQuarterDeg;
  return d - 0.5 * kQuarterDeg;
}

}  // namespace

bool ManhattanHeadingOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* message) {
    if (error != nullptr) *error = message;
    return false;
  };
  if (!(bin_deg > 0.0 && bin_deg <= 10.0)) return fail("manhattan bin_deg must be in (0, 10]");
  if (!(refine_window_deg >= bin_deg && refine_window_deg <= 20.0)) {
    return fail("manhattan refine_window_deg must be in [bin_deg, 20]");
  }
  if (!(min_horizontal_norm > 0.0 && min_horizontal_norm < 1.0)) {
    return fail("manhattan min_horizontal_norm must be in (0, 1)");
  }
  if (!(min_peak_over_even >= 0.0 && min_peak_over_even <= 1e3)) {
    return fail("manhattan min_peak_over_even must be in [0, 1000]");
  }
  if (min_lines < 2) return fail("manhattan min_lines must be >= 2");
  return true;
}

std::optional<ManhattanHeading> EstimateManhattanHeading(const std::vector<HorizontalLine>& lines,
                                                         const ManhattanHeadingOptions& options) {
  if (!options.IsValid(nullptr)) return std::nullopt;
  std::vector<double> headings;
  std::vector<double> weights;
  double total = 0.0;
  for (const HorizontalLine& line : lines) {
    const std::optional<double> a = HeadingModQuarterDeg(line, options.min_horizontal_norm);
    if (!a.has_value() || !(line.weight > 0.0)) continue;
    headings.push_back(*a);
    weights.push_back(line.weight);
    total += line.weight;
  }
  if (static_cast<int>(headings.size()) < options.min_lines) return std::nullopt;

  // Circular histogram (period 90 deg) smoothed by a triangle as wide as the refine window, so
  // the peak is that of the window's mass, not of one bin's luck.
  const int bins = std::max(1, static_cast<int>(std::lround(kQuarterDeg / options.bin_deg)));
  const double bin = kQuarterDeg / bins;
  const int half = std::max(1, static_cast<int>(std::lround(options.refine_window_deg / bin)));
  std::vector<double> histogram(bins, 0.0);
  for (size_t i = 0; i < headings.size(); ++i) {
    const int b = std::min(bins - 1, static_cast<int>(headings[i] / bin));
    for (int k = -half; k <= half; ++k) {
      histogram[((b + k) % bins + bins) % bins] += weights[i] * (half + 1 - std::abs(k));
    }
  }
  int peak = 0;
  for (int b = 1; b < bins; ++b) {
    if (histogram[b] > histogram[peak]) peak = b;
  }
  // Length-weighted mean offset of the lines within the window, twice (the second from the
  // refined centre).
  double psi = (peak + 0.5) * bin;
  ManhattanHeading result;
  for (int pass = 0; pass < 2; ++pass) {
    double sum_w = 0.0, sum_d = 0.0;
    int count = 0;
    for (size_t i = 0; i < headings.size(); ++i) {
      const double d = WrappedDifferenceDeg(headings[i], psi);
      if (std::abs(d) <= options.refine_window_deg) {
        sum_w += weights[i];
        sum_d += weights[i] * d;
        ++count;
      }
    }
    if (!(sum_w > 0.0)) return std::nullopt;
    psi += sum_d / sum_w;
    result.lines = count;
    result.peak_share = sum_w / total;
  }
  psi = std::fmod(psi, kQuarterDeg);
  if (psi < 0.0) psi += kQuarterDeg;
  const double even_share = 2.0 * options.refine_window_deg / kQuarterDeg;
  if (result.lines < options.min_lines ||
      result.peak_share < options.min_peak_over_even * even_share) {
    return std::nullopt;
  }
  result.psi_rad = DegToRad(psi);
  return result;
}

std::vector<Eigen::Vector2d> ManhattanFacadeNormals(double psi_rad) {
  const Eigen::Vector2d x(std::cos(psi_rad), std::sin(psi_rad));
  const Eigen::Vector2d y(-x.y(), x.x());
  return {x, y, -x, -y};
}

}  // namespace citypose
