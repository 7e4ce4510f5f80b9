#include "core/geo/local_frame.h"

#include <GeographicLib/Geodesic.hpp>
#include <GeographicLib/LocalCartesian.hpp>
#include <cmath>

namespace citypose {

LocalEnuFrame::LocalEnuFrame(double lat, double lon, double height_m)
    : origin_lat_(lat),
      origin_lon_(lon),
      origin_height_m_(height_m),
      local_cartesian_(std::make_unique<GeographicLib::LocalCartesian>(lat, lon, height_m)) {}

LocalEnuFrame::LocalEnuFrame(const LocalEnuFrame& other)
    : LocalEnuFrame(other.origin_lat_, other.origin_lon_, other.origin_height_m_) {}

LocalEnuFrame& LocalEnuFrame::operator=(const LocalEnuFrame& other) {
  if (this != &other) {
    origin_lat_ = other.origin_lat_;
    origin_lon_ = other.origin_lon_;
    origin_height_m_ = other.origin_height_m_;
    local_cartesian_ = std::make_unique<GeographicLib::LocalCartesian>(*other.local_cartesian_);
  }
  return *this;
}

LocalEnuFrame::~LocalEnuFrame() = default;

Eigen::Vector3d LocalEnuFrame::EnuFromWgs84(double lat, double lon, double height_m) const {
  Eigen::Vector3d x;
  local_cartesian_->Forward(lat, lon, height_m, x.x(), x.y(), x.z());
  return x;
}

Wgs84Point LocalEnuFrame::Wgs84FromEnu(const Eigen::Vector3d& x_in_enu) const {
  Wgs84Point p;
  local_cartesian_->Reverse(x_in_enu.x(), x_in_enu.y(), x_in_enu.z(), p.lat, p.lon, p.height_m);
  return p;
}

bool IsValidLatLon(double lat, double lon) {
  return std::isfinite(lat) && std::isfinite(lon) && lat >= -90.0 && lat <= 90.0 &&
         lon >= -180.0 && lon <= 180.0;
}

double GeodesicDistanceM(const LatLon& a, const LatLon& b) {
  double s12 = 0.0;
  GeographicLib::Geodesic::WGS84().Inverse(a.lat, a.lon, b.lat, b.lon, s12);
  return s12;
}

}  // namespace citypose
