#include "core/map/enu_projector.h"

#include <gtest/gtest.h>

#include <random>

namespace citypose {
namespace {

// The fast path must be the same ENU as GeographicLib's LocalCartesian, not an approximation.
TEST(EnuProjector, AgreesWithLocalCartesianToAMicrometre) {
  std::mt19937 rng(1);
  for (const LatLon origin : {LatLon{40.7203, -73.9890}, LatLon{49.41, 8.70}, LatLon{0.0, 0.0},
                              LatLon{-33.9, 151.2}, LatLon{69.6, 18.9}, LatLon{43.73, 179.999}}) {
    for (const double origin_height : {0.0, 35.0}) {
      const LocalEnuFrame frame(origin.lat, origin.lon, origin_height);
      const EnuProjector projector(frame);
      // Offsets up to ~20 km (series path) and ~300 km (std::sin/cos path).
      for (const double span_deg : {0.0045, 0.18, 2.7}) {
        std::uniform_real_distribution<double> offset(-span_deg, span_deg);
        for (int i = 0; i < 200; ++i) {
          const double lat = origin.lat + offset(rng);
          double lon = origin.lon + offset(rng);
          if (lon > 180.0) lon -= 360.0;
          const Eigen::Vector3d want = frame.EnuFromWgs84(lat, lon, 0.0);
          const Eigen::Vector3d got = projector.Project3(lat, lon, 0.0);
          EXPECT_LT((got - want).norm(), 1e-6)
              << origin.lat << " " << origin.lon << " span " << span_deg << " got "
              << got.transpose() << " want " << want.transpose();
          EXPECT_LT((projector.Project({lat, lon}) - want.head<2>()).norm(), 1e-6);
          const Eigen::Vector3d up = projector.Project3(lat, lon, 12.5);
          EXPECT_LT((up - frame.EnuFromWgs84(lat, lon, 12.5)).norm(), 1e-6);
        }
      }
    }
  }
}

TEST(EnuProjector, MetresPerDegreeMatchTheFrame) {
  const LocalEnuFrame frame(40.7203, -73.9890);
  const EnuProjector projector(frame);
  EXPECT_NEAR(projector.metres_per_deg_lat() * 1e-4, frame.EnuFromWgs84(40.7204, -73.9890).y(),
              1e-4);
  EXPECT_NEAR(projector.metres_per_deg_lon() * 1e-4, frame.EnuFromWgs84(40.7203, -73.9889).x(),
              1e-4);
}

}  // namespace
}  // namespace citypose
