#pragma once

// WGS84 <-> local ENU (x east, y north, z up, metres) about an origin, through GeographicLib's
// LocalCartesian (exact ECEF rotation, not a flat-earth approximation).

#include <Eigen/Core>
#include <memory>

namespace GeographicLib {
class LocalCartesian;
}

namespace citypose {

struct LatLon {
  double lat = 0.0;  // WGS84 degrees, north positive
  double lon = 0.0;  // WGS84 degrees, east positive
};

struct Wgs84Point {
  double lat = 0.0;
  double lon = 0.0;
  double height_m = 0.0;  // ellipsoidal height; the map treats ground as height 0 at the origin
};

// A tangent ENU frame. Copyable and cheap to use from many threads (const methods only).
class LocalEnuFrame {
 public:
  // Origin at (lat, lon, height_m). Latitude is clamped by GeographicLib to [-90, 90].
  explicit LocalEnuFrame(double lat, double lon, double height_m = 0.0);
  explicit LocalEnuFrame(const LatLon& origin) : LocalEnuFrame(origin.lat, origin.lon) {}
  LocalEnuFrame(const LocalEnuFrame& other);
  LocalEnuFrame& operator=(const LocalEnuFrame& other);
  ~LocalEnuFrame();

  Eigen::Vector3d EnuFromWgs84(double lat, double lon, double height_m = 0.0) const;
  Eigen::Vector3d EnuFromWgs84(const LatLon& p) const { return EnuFromWgs84(p.lat, p.lon); }
  Wgs84Point Wgs84FromEnu(const Eigen::Vector3d& x_in_enu) const;

  LatLon origin() const { return {origin_lat_, origin_lon_}; }
  double origin_height_m() const { return origin_height_m_; }

 private:
  double origin_lat_;
  double origin_lon_;
  double origin_height_m_;
  std::unique_ptr<GeographicLib::LocalCartesian> local_cartesian_;
};

// True when lat in [-90, 90], lon in [-180, 180] and both finite.
bool IsValidLatLon(double lat, double lon);

// Great-circle distance on the WGS84 ellipsoid (geodesic), metres.
double GeodesicDistanceM(const LatLon& a, const LatLon& b);

}  // namespace citypose
