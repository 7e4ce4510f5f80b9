#include "core/vision/patch_classifier_segmenter.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <thread>

#include "core/vision/segmentation_data.h"
#include "core/vision/segmenter_testing.h"

namespace citypose {
namespace {

std::string CommittedModel() {
  return std::string(CITYPOSE_SOURCE_DIR) + "/" + kDefaultPatchModelRelativePath;
}

std::unique_ptr<PatchClassifierSegmenter> LoadCommitted() {
  PatchClassifierOptions options;
  options.model_path = CommittedModel();
  auto segmenter = PatchClassifierSegmenter::Create(options);
  EXPECT_TRUE(segmenter.ok()) << segmenter.status().ToString();
  return segmenter.ok() ? std::move(segmenter).value() : nullptr;
}

TEST(PatchClassifierSegmenterTest, CommittedModelLoadsAndPredicts) {
  auto segmenter = LoadCommitted();
  ASSERT_NE(segmenter, nullptr);
  EXPECT_EQ(segmenter->name(), "patch");
  for (cv::Size size : {cv::Size(1024, 768), cv::Size(300, 700)}) {
    const cv::Mat photo = StreetLikePhoto(size);
    StatusOr<SegmentationResult> result = segmenter->Segment(photo);
    ASSERT_TRUE(result.ok()) << result.status().ToString();
    // The working grid keeps the aspect ratio within a cell.
    const double aspect = static_cast<double>(size.width) / size.height;
    const double working_aspect =
        static_cast<double>(result->working_size.width) / result->working_size.height;
    EXPECT_NEAR(working_aspect, aspect, aspect * 0.1);
    SCOPED_TRACE(std::to_string(size.width) + "x" + std::to_string(size.height));
    ASSERT_NO_FATAL_FAILURE(ExpectWellFormedStreetSegmentation(*result, size));
  }
}

TEST(PatchClassifierSegmenterTest, ConcurrentCallsMatchSerial) {
  auto segmenter = LoadCommitted();
  ASSERT_NE(segmenter, nullptr);
  const cv::Mat photo = StreetLikePhoto({640, 480});
  StatusOr<SegmentationResult> serial = segmenter->Segment(photo);
  ASSERT_TRUE(serial.ok());
  std::vector<StatusOr<SegmentationResult>> results(4, InternalError("not run"));
  std::vector<std::thread> threads;
  for (auto& r : results) threads.emplace_back([&] { r = segmenter->Segment(photo); });
  for (auto& t : threads) t.join();
  for (const auto& r : results) {
    ASSERT_TRUE(r.ok());
    EXPECT_EQ(cv::norm(r->labels, serial->labels, cv::NORM_INF), 0.0);
  }
}

TEST(PatchClassifierSegmenterTest, RejectsBadImages) {
  auto segmenter = LoadCommitted();
  ASSERT_NE(segmenter, nullptr);
  EXPECT_EQ(segmenter->Segment(cv::Mat()).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(segmenter->Segment(cv::Mat(10, 10, CV_32FC3)).status().code(),
            StatusCode::kInvalidArgument);
  // Tiny and grey inputs still work: the working grid has at least one cell.
  EXPECT_TRUE(segmenter->Segment(cv::Mat(3, 5, CV_8UC1, cv::Scalar(128))).ok());
}

TEST(PatchClassifierSegmenterTest, MissingModelIsAClearError) {
  PatchClassifierOptions options;
  options.model_path = SegmenterTestTempPath("no-such-model.yml.gz");
  auto segmenter = PatchClassifierSegmenter::Create(options);
  ASSERT_FALSE(segmenter.ok());
  EXPECT_EQ(segmenter.status().code(), StatusCode::kNotFound);
  EXPECT_NE(segmenter.status().message().find(options.model_path), std::string::npos);
  EXPECT_NE(segmenter.status().message().find("citypose-train-seg"), std::string::npos);

  options.model_path.clear();
  EXPECT_EQ(PatchClassifierSegmenter::Create(options).status().code(),
            StatusCode::kInvalidArgument);
}

// Writes `content` to `path`, loads it as a model with `options` and removes the file.
StatusOr<std::unique_ptr<PatchClassifierSegmenter>> LoadModelText(const std::string& path,
                                                                  const std::string& content,
                                                                  PatchClassifierOptions options) {
  {
    std::ofstream out(path, std::ios::binary);
    out << content;
  }
  options.model_path = path;
  auto segmenter = PatchClassifierSegmenter::Create(options);
  std::filesystem::remove(path);
  return segmenter;
}

TEST(PatchClassifierSegmenterTest, CorruptedModelsAreClearErrors) {
  std::ifstream in(CommittedModel(), std::ios::binary);
  ASSERT_TRUE(in) << "committed model missing: " << CommittedModel();
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(bytes.size(), 1000u);

  struct Case {
    std::string name;
    std::string content;
  };
  std::string flipped = bytes;
  for (size_t i = bytes.size() / 3; i < bytes.size() / 3 + 64; ++i) flipped[i] ^= 0x5a;
  const std::vector<Case> cases = {
      {"truncated.yml.gz", bytes.substr(0, bytes.size() / 2)},
      {"flipped.yml.gz", flipped},
      {"garbage.yml", "this is not a model\n\x01\x02\x03"},
      {"empty.yml", ""},
      {"other_format.yml", "%YAML:1.0\n---\nformat: \"something-else\"\nversion: 1\n"},
      {"future_version.yml", "%YAML:1.0\n---\nformat: \"citypose-patch-segmenter\"\nversion: 99\n"},
      {"no_forest.yml",
       "%YAML:1.0\n---\nformat: \"citypose-patch-segmenter\"\nversion: 1\nfeature_version: " +
           std::to_string(kPatchFeatureVersion) +
           "\nfeature_count: " + std::to_string(PatchFeatureCount()) +
           "\nworking_long_side: 512\nstride: 8\nlabels: [0, 1, 2, 4, 5, 6]\n"
           "temperature: 1.0\nvote_floor: 0.01\n"},
  };
  for (const Case& c : cases) {
    const std::string path = SegmenterTestTempPath(c.name);
    auto segmenter = LoadModelText(path, c.content, {});
    EXPECT_FALSE(segmenter.ok()) << c.name;
    if (!segmenter.ok()) {
      EXPECT_EQ(segmenter.status().code(), StatusCode::kDataLoss)
          << c.name << ": " << segmenter.status().ToString();
      EXPECT_NE(segmenter.status().message().find(path), std::string::npos) << c.name;
    }
  }
}

// A two-leaf forest in OpenCV's YAML: the root splits on feature `var` at 0.5; the left leaf
// votes for output `left_output`, the right one for `right_output` (1 façade wall, 2 sky).
std::string TinyForestYaml(const std::string& prefix, int var, int left_output = 1,
                           int right_output = 2) {
  auto matrix = [&prefix](const std::string& name, const char* type, const std::string& data,
                          int rows) {
    return prefix + name + ": !!opencv-matrix\n   rows: " + std::to_string(rows) +
           "\n   cols: 1\n   dt: " + type + "\n   data: [ " + data + " ]\n";
  };
  return matrix("roots", "i", "0", 1) + matrix("var", "i", std::to_string(var) + ", -1, -1", 3) +
         matrix("threshold", "f", "0.5, 0., 0.", 3) +
         matrix("left", "i",
                "1, " + std::to_string(left_output) + ", " + std::to_string(right_output), 3) +
         matrix("right", "i", "2, -1, -1", 3);
}

std::string TinyModelYaml(int version, const std::string& context) {
  return "%YAML:1.0\n---\nformat: \"citypose-patch-segmenter\"\nversion: " +
         std::to_string(version) + "\nfeature_version: " + std::to_string(kPatchFeatureVersion) +
         "\nfeature_count: " + std::to_string(PatchFeatureCount()) +
         "\nworking_long_side: 128\nstride: 8\nlabels: [0, 1, 2, 4, 5, 6]\n"
         "temperature: 1.0\nvote_floor: 0.01\nsmoothing_sigma_cells: 0.0\n" +
         TinyForestYaml("", 0) + context;
}

// Version 1 files (one forest) still load; a version 2 file's context stages are read and each
// one is used, and a context stage of another layout, with out-of-range nodes, missing or extra
// is refused.
TEST(PatchClassifierSegmenterTest, ContextStageLoadsAndIsChecked) {
  // Stacked column PatchFeatureCount() + k is the previous stage's own-cell vote fraction of
  // output k. The first forest calls this bright photo sky (its L mean, feature 0, is over 0.5).
  // Context stage 1 splits on the fraction of "other" (0 <= 0.5: façade wall); stage 2 on the
  // fraction of façade wall (1 > 0.5: sky). So the answer tells how many stages ran.
  const int stacked_first = PatchFeatureCount();
  const std::string count = std::to_string(PatchContextFeatureCount());
  auto context_header = [&count](int stages) {
    return "context_stages: " + std::to_string(stages) +
           "\ncontext_feature_version: 1\ncontext_feature_count: " + count + "\ncontext_folds: 2\n";
  };
  struct Case {
    std::string name;
    std::string content;
    bool loads;
    int stages;
    SegClass answer;
  };
  const std::string stage1 = TinyForestYaml("context1_", stacked_first);
  const std::string stage2 = TinyForestYaml("context2_", stacked_first + 1, 1, 2);
  const std::vector<Case> cases = {
      {"v1.yml", TinyModelYaml(1, ""), true, 0, SegClass::kSky},
      {"v2_single.yml", TinyModelYaml(2, "context_stages: 0\n"), true, 0, SegClass::kSky},
      {"v2_context.yml", TinyModelYaml(2, context_header(1) + stage1), true, 1, SegClass::kFacade},
      {"v2_two_stages.yml", TinyModelYaml(2, context_header(2) + stage1 + stage2), true, 2,
       SegClass::kSky},
      {"v2_layout.yml",
       TinyModelYaml(2,
                     "context_stages: 1\ncontext_feature_version: 1\ncontext_feature_count: "
                     "59\n" +
                         stage1),
       false, 0, SegClass::kOther},
      {"v2_out_of_range.yml",
       TinyModelYaml(2,
                     context_header(1) +
                         TinyForestYaml("context1_", stacked_first + PatchContextFeatureCount())),
       false, 0, SegClass::kOther},
      {"v2_missing_stage.yml", TinyModelYaml(2, context_header(2) + stage1), false, 0,
       SegClass::kOther},
      {"v2_no_context_forest.yml", TinyModelYaml(2, context_header(1)), false, 0, SegClass::kOther},
      {"v2_no_stage_count.yml", TinyModelYaml(2, stage1), false, 0, SegClass::kOther},
      {"v2_extra_stage.yml", TinyModelYaml(2, context_header(1) + stage1 + stage2), false, 0,
       SegClass::kOther},
  };
  const cv::Mat photo(96, 128, CV_8UC3, cv::Scalar(200, 120, 40));
  PatchClassifierOptions options;
  options.sky_colour_power = 0.0;
  options.vegetation_colour_power = 0.0;
  for (const Case& c : cases) {
    const std::string path = SegmenterTestTempPath(c.name);
    auto segmenter = LoadModelText(path, c.content, options);
    if (!c.loads) {
      ASSERT_FALSE(segmenter.ok()) << c.name;
      EXPECT_EQ(segmenter.status().code(), StatusCode::kDataLoss) << c.name;
      EXPECT_NE(segmenter.status().message().find(path), std::string::npos) << c.name;
      continue;
    }
    ASSERT_TRUE(segmenter.ok()) << c.name << ": " << segmenter.status().ToString();
    EXPECT_EQ((*segmenter)->context_stages(), c.stages) << c.name;
    auto seg = (*segmenter)->Segment(photo);
    ASSERT_TRUE(seg.ok()) << c.name;
    const cv::Mat p = seg->ProbabilityAt(c.answer, photo.size());
    EXPECT_GT(cv::mean(p)[0], 0.9) << c.name;
  }
}

// The context columns on a known grid: sky votes over the top half, façade wall below, a photo
// of two flat colours split at the same row.
TEST(PatchClassifierSegmenterTest, StackContextColumns) {
  cv::Mat photo(384, 512, CV_8UC3, cv::Scalar(60, 90, 140));
  photo.rowRange(0, 192).setTo(cv::Scalar(230, 200, 170));
  StatusOr<PatchFeatures> features = ExtractPatchFeatures(photo, PatchFeatureOptions{});
  ASSERT_TRUE(features.ok());
  const cv::Size grid = features->grid_size;
  ASSERT_EQ(grid, cv::Size(64, 48));
  constexpr int kTrees = 10, kOutputs = 6, kSky = 2, kWall = 1;
  std::vector<int> votes(static_cast<size_t>(grid.area()) * kOutputs, 0);
  for (int cell = 0; cell < grid.area(); ++cell) {
    votes[static_cast<size_t>(cell) * kOutputs + (cell / grid.width < 24 ? kSky : kWall)] = kTrees;
  }
  const cv::Mat stacked = internal::StackContext(features->samples, votes, grid, kTrees);
  const int base = PatchFeatureCount();
  ASSERT_EQ(stacked.cols, base + PatchContextFeatureCount());
  ASSERT_EQ(stacked.rows, grid.area());
  EXPECT_EQ(cv::norm(stacked.colRange(0, base), features->samples, cv::NORM_INF), 0.0);
  auto box = [&](int gx, int gy, int b, int k) {
    return stacked.at<float>(gy * grid.width + gx, base + b * kOutputs + k);
  };
  // A top-row cell: its own votes are sky, nothing lies above it, 23 of the 47 rows below are sky,
  // and half the photo is sky.
  EXPECT_FLOAT_EQ(box(10, 0, 0, kSky), 1.0f);
  for (int k = 0; k < kOutputs; ++k) EXPECT_FLOAT_EQ(box(10, 0, 3, k), -1.0f);
  EXPECT_NEAR(box(10, 0, 4, kSky), 23.0 / 47.0, 1e-6);
  EXPECT_NEAR(box(10, 0, 9, kSky), 0.5, 1e-6);
  EXPECT_NEAR(box(10, 0, 9, kWall), 0.5, 1e-6);
  // Colours: a sky cell matches the photo's sky (0 offset) and differs from its wall; no
  // vegetation or ground was voted, so those models are absent (1e4).
  const int colours = base + 10 * kOutputs;
  for (int c = 0; c < 3; ++c)
    EXPECT_NEAR(stacked.at<float>(5 * grid.width + 10, colours + c), 0.0, 1e-3);
  EXPECT_GT(std::abs(stacked.at<float>(5 * grid.width + 10, colours + 3)), 20.0f);
  EXPECT_FLOAT_EQ(stacked.at<float>(5 * grid.width + 10, colours + 6), 1e4f);
  EXPECT_FLOAT_EQ(stacked.at<float>(5 * grid.width + 10, colours + 9), 1e4f);
}

// The training's cell choice: the labelled cells of the random prefix, unchanged by the option
// at 0 (the shipped model retrains byte-identical), then only window cells, distinct, from
// past the prefix, in the shuffled order.
TEST(PatchClassifierSegmenterTest, SampleTrainingCellsAddsWindowsPastTheRandomPrefix) {
  constexpr uint8_t kUnlabelled = 255, kWall = 1, kWindow = 5;  // forest outputs
  cv::Mat outputs(4, 5, CV_8U, cv::Scalar(kWall));
  for (int cell : {3, 7, 11, 12, 18}) outputs.at<uint8_t>(cell / 5, cell % 5) = kWindow;
  outputs.at<uint8_t>(0, 2) = kUnlabelled;  // cell 2
  const std::vector<int> order = {2, 12, 0, 5,  18, 3,  9,  11, 7,  1,
                                  4, 6,  8, 10, 13, 14, 15, 16, 17, 19};
  EXPECT_EQ(internal::SampleTrainingCells(outputs, order, 5, 0), (std::vector<int>{12, 0, 5, 18}));
  // Past the prefix {2, 12, 0, 5, 18}: windows 3, 11 and 7, in that order; 12 and 18 are not
  // taken twice.
  EXPECT_EQ(internal::SampleTrainingCells(outputs, order, 5, 2),
            (std::vector<int>{12, 0, 5, 18, 3, 11}));
  EXPECT_EQ(internal::SampleTrainingCells(outputs, order, 5, 10),
            (std::vector<int>{12, 0, 5, 18, 3, 11, 7}));
  EXPECT_EQ(internal::SampleTrainingCells(outputs, order, 100, 10).size(), 19u);
}

// Boundary cells: past the random prefix and the window cells, only cells with a neighbour on
// the other side of eq. 10 (wall or window against sky or ground), none taken twice.
TEST(PatchClassifierSegmenterTest, SampleTrainingCellsAddsFacadeBoundariesPastTheWindows) {
  constexpr uint8_t kWall = 1, kSky = 2, kVegetation = 3, kWindow = 5;  // forest outputs
  // 4 x 5 cells: sky in row 0, wall below, one window (cell 12) and one tree (cell 19).
  cv::Mat outputs(4, 5, CV_8U, cv::Scalar(kWall));
  for (int x = 0; x < 5; ++x) outputs.at<uint8_t>(0, x) = kSky;
  outputs.at<uint8_t>(2, 2) = kWindow;      // cell 12: inside the wall, no boundary
  outputs.at<uint8_t>(3, 4) = kVegetation;  // cell 19: neither side
  const std::vector<int> order = {12, 0,  17, 3,  19, 6,  1,  11, 2, 14,
                                  9,  16, 4,  13, 7,  18, 15, 10, 8, 5};
  // Prefix {12, 0}; no windows past it; the boundary cells past it are 3, 6, 1, 2, 9, 4, 7, 8, 5
  // (row 0 against row 1), in order; 17, 19, 11, 14, 16, 13, 18, 15 and 10 are not.
  EXPECT_EQ(internal::SampleTrainingCells(outputs, order, 2, 0, 3),
            (std::vector<int>{12, 0, 3, 6, 1}));
  EXPECT_EQ(internal::SampleTrainingCells(outputs, order, 2, 0, 100),
            (std::vector<int>{12, 0, 3, 6, 1, 2, 9, 4, 7, 8, 5}));
  EXPECT_EQ(internal::SampleTrainingCells(outputs, order, 2, 0, 0), (std::vector<int>{12, 0}));
  // A window on the skyline is taken once, by the window pass.
  outputs.at<uint8_t>(1, 1) = kWindow;  // cell 6
  EXPECT_EQ(internal::SampleTrainingCells(outputs, order, 2, 1, 3),
            (std::vector<int>{12, 0, 6, 3, 1, 2}));
}

TEST(PatchClassifierSegmenterTest, TrainingOptionsRejectNegativeBoundaryCells) {
  PatchTrainingOptions options;
  options.extra_boundary_cells_per_render = -1;
  std::string error;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_NE(error.find("extra_boundary_cells_per_render"), std::string::npos);
}

// Measured with the committed model on val photos 1-5 (citypose-eval-seg --limit 5), minus a
// margin for other OpenCV builds and JPEG decoders.
constexpr double kFacadeFloor = 0.70;  // measured 0.776 (0.793 with the sky step at power 1)
// Measured 0.730 with the sky step at the default power of 0.3 (0.783 at power 1; 0.695 without
// the sky step, which this floor would catch).
constexpr double kSkyFloor = 0.70;

// Façade IoU on the first val photos. The floor is the figure measured with the committed model
// on these photos (see the README's table) minus a margin for other OpenCV builds.
TEST(PatchClassifierSegmenterTest, FacadeIoUOnRealLabelledPhotos) {
  if (!std::filesystem::exists(LabelMeFacadeTestDir() + "/val.txt")) {
    GTEST_SKIP() << "LabelMeFacade not found at " << LabelMeFacadeTestDir()
                 << " (../shared is absent)";
  }
  auto segmenter = LoadCommitted();
  ASSERT_NE(segmenter, nullptr);
  ExpectIoUOnFirstValPhotos(*segmenter, 5, kFacadeFloor, kSkyFloor);
}

TEST(RefineClassByColourTest, ThinSkyBetweenFacadesTakesTheSkysColour) {
  // 60x40: blue sky over the top 12 rows and in a 2-px gap between two brick walls; the
  // "forest" saw the gap as mostly façade (p(sky) 0.3) and the walls as façade.
  cv::Mat bgr(40, 60, CV_8UC3, cv::Scalar(60, 70, 160));  // brick (BGR)
  bgr.rowRange(0, 12).setTo(cv::Scalar(220, 170, 120));   // sky
  bgr(cv::Rect(29, 12, 2, 28)).setTo(cv::Scalar(220, 170, 120));
  std::vector<cv::Mat> maps(3);  // other, façade, sky
  maps[2] = cv::Mat(40, 60, CV_32F, cv::Scalar(0.03f));
  maps[2].rowRange(0, 12).setTo(0.9f);
  maps[2](cv::Rect(29, 12, 2, 28)).setTo(0.3f);
  maps[0] = cv::Mat(40, 60, CV_32F, cv::Scalar(0.02f));
  maps[1] = 1.0f - maps[2] - maps[0];
  RefineClassByColour(bgr, 2, 1.0, maps);
  EXPECT_GT(maps[2].at<float>(25, 29), 0.7f);   // the gap is sky now (0.84)
  EXPECT_GT(maps[2].at<float>(5, 10), 0.9f);    // the sky stays sky
  EXPECT_LT(maps[2].at<float>(25, 10), 0.01f);  // the wall is no sky
  // Still a distribution, and the other classes kept their proportions.
  const cv::Mat sum = maps[0] + maps[1] + maps[2];
  double lo = 0.0, hi = 0.0;
  cv::minMaxLoc(sum, &lo, &hi);
  EXPECT_NEAR(lo, 1.0, 1e-5);
  EXPECT_NEAR(hi, 1.0, 1e-5);
  EXPECT_NEAR(maps[0].at<float>(25, 29) / maps[1].at<float>(25, 29), 0.02 / 0.68, 1e-4);
}

TEST(RefineClassByColourTest, NoSkyOrMismatchedInputsChangeNothing) {
  cv::Mat bgr(20, 20, CV_8UC3, cv::Scalar(60, 70, 160));
  bgr.rowRange(0, 5).setTo(cv::Scalar(220, 170, 120));
  std::vector<cv::Mat> maps = {cv::Mat(20, 20, CV_32F, cv::Scalar(0.995f)),
                               cv::Mat(20, 20, CV_32F, cv::Scalar(0.005f))};
  const cv::Mat before = maps[1].clone();
  RefineClassByColour(bgr, 1, 1.0, maps);  // sky mass 0.5 % of the pixels: too little to model
  EXPECT_EQ(cv::norm(maps[1], before, cv::NORM_INF), 0.0);
  maps[1].setTo(0.5f);
  maps[0].setTo(0.5f);
  const cv::Mat half = maps[1].clone();
  RefineClassByColour(bgr(cv::Rect(0, 0, 10, 10)), 1, 1.0, maps);  // wrong size
  RefineClassByColour(bgr, 5, 1.0, maps);                          // no such map
  cv::Mat grey;
  cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
  RefineClassByColour(grey, 1, 1.0, maps);  // not BGR
  EXPECT_EQ(cv::norm(maps[1], half, cv::NORM_INF), 0.0);
}

}  // namespace
}  // namespace citypose
