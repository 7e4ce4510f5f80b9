#include "core/map/enu_projector.h"

#include <cmath>
#include <numbers>

namespace citypose {
namespace {

// WGS84 (the same constants GeographicLib's Constants::WGS84_a/f use).
constexpr double kA = 6378137.0;
constexpr double kF = 1.0 / 298.257223563;
constexpr double kE2 = kF * (2.0 - kF);
constexpr double kDegToRad = std::numbers::pi / 180.0;
// Taylor series below are accurate to < 1e-20 for |d| < kSeriesLimit.
constexpr double kSeriesLimit = 0.02;

inline void SinCosSmall(double d, double* s, double* c) {
  if (std::abs(d) < kSeriesLimit) {
    const double d2 = d * d;
    *s = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0)));
    *c = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0)));
  } else {
    *s = std::sin(d);
    *c = std::cos(d);
  }
}

}  // namespace

EnuProjector::EnuProjector(const LocalEnuFrame& frame)
    : EnuProjector(frame.origin(), frame.origin_height_m()) {}

EnuProjector::EnuProjector(const LatLon& origin, double origin_height_m)
    : lat0_rad_(origin.lat * kDegToRad),
      lon0_rad_(origin.lon * kDegToRad),
      sin_lat0_(std::sin(lat0_rad_)),
      cos_lat0_(std::cos(lat0_rad_)),
      h0_(origin_height_m) {
  const double n0 = kA / std::sqrt(1.0 - kE2 * sin_lat0_ * sin_lat0_);
  origin_radial_ = (n0 + h0_) * cos_lat0_;
  origin_axial_ = (n0 * (1.0 - kE2) + h0_) * sin_lat0_;
  // Meridional radius of curvature M and the parallel's radius, per degree.
  const double w2 = 1.0 - kE2 * sin_lat0_ * sin_lat0_;
  const double m0 = kA * (1.0 - kE2) / (w2 * std::sqrt(w2));
  metres_per_deg_lat_ = (m0 + h0_) * kDegToRad;
  metres_per_deg_lon_ = (n0 + h0_) * cos_lat0_ * kDegToRad;
}

Eigen::Vector3d EnuProjector::Project3(double lat, double lon, double height_m) const {
  double sd_lat = 0.0, cd_lat = 0.0, sd_lon = 0.0, cd_lon = 0.0;
  SinCosSmall(lat * kDegToRad - lat0_rad_, &sd_lat, &cd_lat);
  double d_lon = lon * kDegToRad - lon0_rad_;
  // Wrap across the antimeridian so the small-offset series applies.
  if (d_lon > std::numbers::pi) d_lon -= 2.0 * std::numbers::pi;
  if (d_lon < -std::numbers::pi) d_lon += 2.0 * std::numbers::pi;
  SinCosSmall(d_lon, &sd_lon, &cd_lon);
  const double sin_lat = sin_lat0_ * cd_lat + cos_lat0_ * sd_lat;
  const double cos_lat = cos_lat0_ * cd_lat - sin_lat0_ * sd_lat;
  const double n = kA / std::sqrt(1.0 - kE2 * sin_lat * sin_lat);
  // In the meridian plane of the origin: radial = distance from the polar axis projected on the
  // origin's meridian, axial = ECEF z.
  const double radial_full = (n + height_m) * cos_lat;
  const double east = radial_full * sd_lon;
  const double d_radial = radial_full * cd_lon - origin_radial_;
  const double d_axial = (n * (1.0 - kE2) + height_m) * sin_lat - origin_axial_;
  const double north = -sin_lat0_ * d_radial + cos_lat0_ * d_axial;
  const double up = cos_lat0_ * d_radial + sin_lat0_ * d_axial;
  return {east, north, up};
}

Eigen::Vector2d EnuProjector::Project(const LatLon& p) const {
  return Project3(p.lat, p.lon, 0.0).head<2>();
}

}  // namespace citypose
