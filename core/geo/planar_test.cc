#include "core/geo/planar.h"

#include <gtest/gtest.h>

namespace citypose {
namespace {

TEST(PointSegmentDistanceTest, InteriorEndpointsAndDegenerate) {
  const Eigen::Vector2d a(0.0, 0.0), b(10.0, 0.0);
  EXPECT_DOUBLE_EQ(PointSegmentDistance({5.0, 3.0}, a, b), 3.0);    // foot inside
  EXPECT_DOUBLE_EQ(PointSegmentDistance({-3.0, 4.0}, a, b), 5.0);   // nearest to a
  EXPECT_DOUBLE_EQ(PointSegmentDistance({13.0, -4.0}, a, b), 5.0);  // nearest to b
  EXPECT_DOUBLE_EQ(PointSegmentDistance({3.0, 4.0}, a, a), 5.0);    // a point segment
}

}  // namespace
}  // namespace citypose
