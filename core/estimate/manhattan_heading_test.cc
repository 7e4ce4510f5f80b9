#include "core/estimate/manhattan_heading.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "core/geo/rotation.h"

namespace citypose {
namespace {

// The horizontal line through `point` (world frame, camera at the origin) with heading
// `heading_deg`, as the yaw stage would hand it over: the back-projected plane's normal.
HorizontalLine LineAt(const Eigen::Vector3d& point, double heading_deg, double weight = 1.0) {
  const double a = DegToRad(heading_deg);
  const Eigen::Vector3d direction(std::cos(a), std::sin(a), 0.0);
  HorizontalLine line;
  line.plane_normal = point.cross(direction).normalized();
  line.weight = weight;
  return line;
}

// Façade lines above and below the horizon on two perpendicular directions at psi, plus
// clutter at random headings.
std::vector<HorizontalLine> ManhattanScene(double psi_deg, int clutter, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> coordinate(-20.0, 20.0);
  std::uniform_real_distribution<double> height(2.0, 15.0);  // off the horizon
  std::uniform_real_distribution<double> heading(0.0, 360.0);
  std::vector<HorizontalLine> lines;
  for (int i = 0; i < 40; ++i) {
    const Eigen::Vector3d p(coordinate(rng), 10.0 + coordinate(rng), height(rng));
    lines.push_back(LineAt(p, psi_deg + 90.0 * (i % 4), 20.0 + i));
  }
  for (int i = 0; i < clutter; ++i) {
    const Eigen::Vector3d p(coordinate(rng), 10.0 + coordinate(rng), height(rng));
    lines.push_back(LineAt(p, heading(rng), 30.0));
  }
  return lines;
}

TEST(ManhattanHeadingTest, FindsTheFrameAmongClutter) {
  for (double psi : {0.4, 23.0, 67.5, 89.6}) {
    const std::optional<ManhattanHeading> h =
        EstimateManhattanHeading(ManhattanScene(psi, 25, 7), ManhattanHeadingOptions());
    ASSERT_TRUE(h.has_value()) << psi;
    double d = RadToDeg(h->psi_rad) - psi;
    d -= 90.0 * std::round(d / 90.0);  // psi is defined modulo 90 degrees
    // Clutter inside the window pulls the mean a little; the joint refinement fixes the rest.
    EXPECT_LT(std::abs(d), 0.5) << psi;
    EXPECT_GE(h->lines, 40) << psi;
    EXPECT_GE(RadToDeg(h->psi_rad), 0.0);
    EXPECT_LT(RadToDeg(h->psi_rad), 90.0);
  }
}

// A frame on the 0 / 90 degree seam: its lines fall on both sides (89.6 and 0.4 degrees), and
// they must still pile up as one peak.
TEST(ManhattanHeadingTest, FindsAFrameAcrossTheSeamOfTheCircle) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> coordinate(-20.0, 20.0);
  std::uniform_real_distribution<double> height(2.0, 15.0);
  std::uniform_real_distribution<double> noise(-0.5, 0.5);
  std::vector<HorizontalLine> lines;
  for (int i = 0; i < 40; ++i) {
    const Eigen::Vector3d p(coordinate(rng), 10.0 + coordinate(rng), height(rng));
    lines.push_back(LineAt(p, 90.0 * (i % 4) + noise(rng)));
  }
  const std::optional<ManhattanHeading> h = EstimateManhattanHeading(lines, {});
  ASSERT_TRUE(h.has_value());
  double d = RadToDeg(h->psi_rad);
  d -= 90.0 * std::round(d / 90.0);
  EXPECT_LT(std::abs(d), 0.3);
  EXPECT_EQ(h->lines, 40);
  EXPECT_GT(h->peak_share, 0.99);
}

TEST(ManhattanHeadingTest, NoFrameInEvenlySpreadHeadings) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> coordinate(-20.0, 20.0);
  std::vector<HorizontalLine> lines;
  for (int i = 0; i < 180; ++i) {  // headings every 0.5 deg: no peak above even
    lines.push_back(LineAt({coordinate(rng), 15.0, 8.0}, 0.5 * i));
  }
  EXPECT_FALSE(EstimateManhattanHeading(lines, ManhattanHeadingOptions()).has_value());
}

TEST(ManhattanHeadingTest, TooFewOrHorizonLinesGiveNothing) {
  const std::vector<HorizontalLine> all = ManhattanScene(30.0, 0, 3);
  const std::vector<HorizontalLine> few(all.begin(), all.begin() + 3);
  EXPECT_FALSE(EstimateManhattanHeading(few, ManhattanHeadingOptions()).has_value());
  // Lines at the camera's height lie in a horizontal plane: no heading in them.
  std::vector<HorizontalLine> horizon;
  for (int i = 0; i < 20; ++i) horizon.push_back(LineAt({i - 10.0, 12.0, 0.0}, 30.0));
  EXPECT_FALSE(EstimateManhattanHeading(horizon, ManhattanHeadingOptions()).has_value());
}

TEST(ManhattanHeadingTest, FacadeNormalsArePerpendicularPairs) {
  const std::vector<Eigen::Vector2d> n = ManhattanFacadeNormals(DegToRad(20.0));
  ASSERT_EQ(n.size(), 4u);
  for (int k = 0; k < 4; ++k) {
    EXPECT_NEAR(n[k].norm(), 1.0, 1e-12);
    EXPECT_NEAR(n[k].dot(n[(k + 1) % 4]), 0.0, 1e-12);
    EXPECT_NEAR(n[k].dot(n[(k + 2) % 4]), -1.0, 1e-12);
  }
  EXPECT_NEAR(RadToDeg(std::atan2(n[0].y(), n[0].x())), 20.0, 1e-9);
}

TEST(ManhattanHeadingTest, RejectsInvalidOptions) {
  std::string error;
  ManhattanHeadingOptions options;
  EXPECT_TRUE(options.IsValid(&error)) << error;
  options.bin_deg = 0.0;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_NE(error.find("bin_deg"), std::string::npos);
  options = ManhattanHeadingOptions();
  options.refine_window_deg = 0.5;  // narrower than a bin
  EXPECT_FALSE(options.IsValid(&error));
  options = ManhattanHeadingOptions();
  options.min_lines = 1;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_FALSE(EstimateManhattanHeading(ManhattanScene(10.0, 0, 1), options).has_value());
}

}  // namespace
}  // namespace citypose
