#include "core/geo/local_frame.h"

#include <gtest/gtest.h>

namespace citypose {
namespace {

TEST(LocalEnuFrame, AxesPointEastNorthUp) {
  const LocalEnuFrame frame(40.7203, -73.9890);
  const Eigen::Vector3d north = frame.EnuFromWgs84(40.7213, -73.9890);
  EXPECT_GT(north.y(), 100);  // 0.001 deg of latitude is about 111 m
  EXPECT_NEAR(north.x(), 0.0, 1e-6);
  const Eigen::Vector3d east = frame.EnuFromWgs84(40.7203, -73.9880);
  EXPECT_GT(east.x(), 80);  // 0.001 deg of longitude at 40.7 N is about 84 m
  EXPECT_NEAR(east.y(), 0.0, 0.01);
  const Eigen::Vector3d up = frame.EnuFromWgs84(40.7203, -73.9890, 10.0);
  EXPECT_NEAR(up.z(), 10.0, 1e-9);
}

TEST(LocalEnuFrame, RoundTripUnderAMillimetreAt5Km) {
  const LocalEnuFrame frame(49.41, 8.70);
  for (double east : {-5000.0, 0.0, 5000.0}) {
    for (double north : {-5000.0, 0.0, 5000.0}) {
      const Eigen::Vector3d x(east, north, 1.6);
      const Wgs84Point p = frame.Wgs84FromEnu(x);
      const Eigen::Vector3d back = frame.EnuFromWgs84(p.lat, p.lon, p.height_m);
      EXPECT_LT((back - x).norm(), 1e-3);
    }
  }
}

TEST(LocalEnuFrame, DistancesAgreeWithTheGeodesic) {
  const LocalEnuFrame frame(43.73, 7.42);
  const Eigen::Vector3d x = frame.EnuFromWgs84(43.74, 7.43);
  const double geodesic = GeodesicDistanceM({43.73, 7.42}, {43.74, 7.43});
  EXPECT_NEAR(x.head<2>().norm(), geodesic, 0.5);  // tangent plane vs ellipsoid at 1.4 km
}

TEST(LocalEnuFrame, CopiesAreIndependent) {
  LocalEnuFrame a(10, 20);
  LocalEnuFrame b = a;
  a = LocalEnuFrame(30, 40);
  EXPECT_NEAR(b.EnuFromWgs84(10, 20).norm(), 0.0, 1e-9);
  EXPECT_NEAR(a.EnuFromWgs84(30, 40).norm(), 0.0, 1e-9);
}

TEST(IsValidLatLon, Bounds) {
  EXPECT_TRUE(IsValidLatLon(90, 180));
  EXPECT_FALSE(IsValidLatLon(90.1, 0));
  EXPECT_FALSE(IsValidLatLon(0, -180.5));
  EXPECT_FALSE(IsValidLatLon(std::nan(""), 0));
}

}  // namespace
}  // namespace citypose
