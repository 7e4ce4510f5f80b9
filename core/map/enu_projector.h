#pragma once

// Fast WGS84 -> local ENU for map footprints (ground points, ellipsoidal height 0).
//
// Why not LocalEnuFrame::EnuFromWgs84 directly: GeographicLib's LocalCartesian::Forward does
// the full geodetic trigonometry per point; measured by citypose-bench-map on this machine it
// costs 50-85 ns a vertex against 22-28 ns here, i.e. 40-70 us of each 150 m neighbourhood query
// (~1,500 vertices, 1 ms budget). This projector is the same exact computation
// (geodetic -> ECEF -> rotation into the tangent frame, no flat-earth shortcut), but with the
// origin's sines and cosines precomputed and the point's sin/cos evaluated as
// sin(lat0 + d) = sin(lat0) cos(d) + cos(lat0) sin(d) with short Taylor series in the small
// offset d. The east component is formed as (N cos(lat)) sin(dlon), which avoids the ECEF
// cancellation entirely. Agreement with GeographicLib is ~1e-9 m within 5 km
// (enu_projector_test pins < 1e-6 m at 20 km); beyond ~0.02 rad (~100 km) of the origin it
// falls back to std::sin/std::cos, still exact.

#include <Eigen/Core>

#include "core/geo/local_frame.h"

namespace citypose {

class EnuProjector {
 public:
  // Same origin (and origin ellipsoidal height) as `frame`.
  explicit EnuProjector(const LocalEnuFrame& frame);
  EnuProjector(const LatLon& origin, double origin_height_m = 0.0);

  // ENU (x east, y north) of a ground point (ellipsoidal height 0, as
  // LocalEnuFrame::EnuFromWgs84(LatLon) uses). The dropped up-component is the earth's
  // curvature drop (~2 cm at 500 m); footprints live on the z = 0 ground plane.
  Eigen::Vector2d Project(const LatLon& p) const;
  // Full 3D ENU of (lat, lon, height_m); equals LocalEnuFrame::EnuFromWgs84 to ~1e-9 m.
  Eigen::Vector3d Project3(double lat, double lon, double height_m) const;

  // Metres per degree of latitude / longitude at the origin (for conservative bounding-box
  // tests in degrees before projecting).
  double metres_per_deg_lat() const { return metres_per_deg_lat_; }
  double metres_per_deg_lon() const { return metres_per_deg_lon_; }

 private:
  double lat0_rad_;
  double lon0_rad_;
  double sin_lat0_;
  double cos_lat0_;
  double h0_;
  // Origin's (N + h0) cos(lat0) and (N (1 - e^2) + h0) sin(lat0).
  double origin_radial_;
  double origin_axial_;
  double metres_per_deg_lat_;
  double metres_per_deg_lon_;
};

}  // namespace citypose
