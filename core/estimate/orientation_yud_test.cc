// Real photos: the York Urban Database (51 photos, ground-truth Manhattan directions), LSD
// segments, sensor = truth + N(0, 3 deg) pitch/roll + U(-30, 30) deg heading (seeded). Fails if
// the orientation stage regresses past the paper's figures (Arth et al. 2015: 50% of
// orientations under 1 degree, 84.4% under 2). Skips when ../shared/data/yud is absent.
// The full tables: citypose-eval-orientation (bench/orientation_eval.cc).

#include <gtest/gtest.h>

#include "bench/yud_orientation.h"

namespace citypose {
namespace {

class YudOrientationTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    StatusOr<std::vector<yud::Photo>> loaded = yud::Load(yud::DefaultDir());
    if (loaded.ok()) {
      photos_ = new std::vector<yud::Photo>(std::move(loaded).value());
    } else {
      load_error_ = new std::string(loaded.status().ToString());
    }
  }
  void SetUp() override {
    if (photos_ == nullptr) GTEST_SKIP() << "York Urban DB unavailable: " << *load_error_;
  }
  static std::vector<yud::Photo>* photos_;
  static std::string* load_error_;
};
std::vector<yud::Photo>* YudOrientationTest::photos_ = nullptr;
std::string* YudOrientationTest::load_error_ = nullptr;

std::vector<double> Errors(const std::vector<yud::Sample>& samples, bool vertical) {
  std::vector<double> e;
  for (const yud::Sample& s : samples) {
    e.push_back(vertical ? s.vertical_error_deg : s.rotation_error_deg);
  }
  return e;
}

TEST_F(YudOrientationTest, VerticalFromLsdBeatsThePaper) {
  yud::RunOptions options;
  options.map = yud::FacadeMap::kNone;
  options.lines.detector = LineDetector::kLsd;  // the vertical stage alone, on LSD's lines
  options.lines.min_working_side_px = 0;
  options.orientation.manhattan_without_facades = false;  // the minimal solver, nothing after
  const std::vector<double> e = Errors(yud::Run(*photos_, options), true);
  ASSERT_EQ(e.size(), photos_->size());
  const double median = yud::Median(e);
  RecordProperty("median_vertical_error_deg", std::to_string(median));
  std::printf("YUD vertical: median %.3f deg, <1: %.1f%%, <2: %.1f%%\n", median,
              100 * yud::ShareBelow(e, 1.0), 100 * yud::ShareBelow(e, 2.0));
  // Measured 0.54 deg and 96 % (one draw per photo); floors below that, well past the paper.
  EXPECT_LT(median, 0.65);
  EXPECT_GE(yud::ShareBelow(e, 2.0), 0.92);
}

// The default lines (FastLineDetector at 1024 px) in the production path: the vertical after
// the joint fit with the façade lines (what the service returns when a map is there), without a
// map (the vertical refined on the horizontal lines' own Manhattan frame: the goal of
// a median under 0.5 deg and over 95 % under 2 is met here), and the vertical stage alone,
// where FLD's lines are noisier than LSD's.
TEST_F(YudOrientationTest, VerticalFromTheDefaultLines) {
  yud::RunOptions options;
  options.map = yud::FacadeMap::kManhattan;
  const std::vector<double> joint = Errors(yud::Run(*photos_, options), true);
  options.map = yud::FacadeMap::kNone;
  const std::vector<double> no_map = Errors(yud::Run(*photos_, options), true);
  options.orientation.manhattan_without_facades = false;
  const std::vector<double> alone = Errors(yud::Run(*photos_, options), true);
  ASSERT_EQ(joint.size(), photos_->size());
  std::printf(
      "YUD vertical, default lines: with façades median %.3f deg, <2: %.1f%%; no map "
      "median %.3f deg, <2: %.1f%%; stage alone median %.3f deg, <2: %.1f%%\n",
      yud::Median(joint), 100 * yud::ShareBelow(joint, 2.0), yud::Median(no_map),
      100 * yud::ShareBelow(no_map, 2.0), yud::Median(alone), 100 * yud::ShareBelow(alone, 2.0));
  // Measured (one draw per photo, 640x480): with façades 0.39 deg and 96 %; no map the same;
  // alone 0.76 deg and 90 % (LSD alone: 0.54 deg and 96 %, the test above).
  EXPECT_LT(yud::Median(joint), 0.5);
  EXPECT_GE(yud::ShareBelow(joint, 2.0), 0.94);
  EXPECT_LT(yud::Median(no_map), 0.5);
  EXPECT_GE(yud::ShareBelow(no_map, 2.0), 0.94);
  EXPECT_LT(yud::Median(alone), 0.9);
  EXPECT_GE(yud::ShareBelow(alone, 2.0), 0.85);
}

TEST_F(YudOrientationTest, FullRotationWithFacadesBeatsThePaper) {
  for (yud::FacadeMap map : {yud::FacadeMap::kManhattan, yud::FacadeMap::kBox}) {
    yud::RunOptions options;
    options.map = map;
    const std::vector<double> e = Errors(yud::Run(*photos_, options), false);
    const double median = yud::Median(e);
    std::printf("YUD rotation (%s): median %.3f deg, <1: %.1f%%, <2: %.1f%%\n",
                map == yud::FacadeMap::kBox ? "box map, ray casts" : "Manhattan façades", median,
                100 * yud::ShareBelow(e, 1.0), 100 * yud::ShareBelow(e, 2.0));
    if (map == yud::FacadeMap::kManhattan) {
      // Measured 0.67 deg and 94 % (one draw per photo, 640x480, default lines; LSD: 0.65 and
      // 88 %); the paper: 50 % under 1, 84.4 % under 2.
      EXPECT_LT(median, 0.8);
      EXPECT_GE(yud::ShareBelow(e, 2.0), 0.85);
    } else {
      // The box is a crude map for these scenes (a receding wall's lines are cast onto the far
      // wall), so it only guards the ray-cast path against breaking, not the paper's figure.
      // Measured 1.34 deg and 72 %.
      EXPECT_LT(median, 1.6);
      EXPECT_GE(yud::ShareBelow(e, 2.0), 0.65);
    }
  }
}

}  // namespace
}  // namespace citypose
