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

namespace citypose {
namespace {

std::string CommittedModel() {
  return std::string(CITYPOSE_SOURCE_DIR) + "/" + kDefaultPatchModelRelativePath;
}

std::string LabelMeFacadeDir() {
  return std::string(CITYPOSE_SHARED_DATA_DIR) + "/segmentation/labelmefacade";
}

std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("citypose_seg_test_" + std::to_string(::getpid()) + "_" + name))
      .string();
}

std::unique_ptr<PatchClassifierSegmenter> LoadCommitted() {
  PatchClassifierOptions options;
  options.model_path = CommittedModel();
  auto segmenter = PatchClassifierSegmenter::Create(options);
  EXPECT_TRUE(segmenter.ok()) << segmenter.status().ToString();
  return segmenter.ok() ? std::move(segmenter).value() : nullptr;
}

// A street-like picture: blue sky over a textured wall over grey ground.
cv::Mat StreetLike(cv::Size size) {
  cv::Mat image(size, CV_8UC3);
  const int sky_end = size.height / 4, wall_end = size.height * 3 / 4;
  image.rowRange(0, sky_end).setTo(cv::Scalar(225, 180, 140));
  image.rowRange(sky_end, wall_end).setTo(cv::Scalar(70, 90, 150));
  for (int y = sky_end + 10; y < wall_end - 30; y += 60) {
    for (int x = 20; x < size.width - 40; x += 70) {
      cv::rectangle(image, cv::Rect(x, y, 35, 40), cv::Scalar(40, 40, 40), cv::FILLED);
    }
  }
  image.rowRange(wall_end, size.height).setTo(cv::Scalar(110, 110, 110));
  return image;
}

TEST(PatchClassifierSegmenterTest, CommittedModelLoadsAndPredicts) {
  auto segmenter = LoadCommitted();
  ASSERT_NE(segmenter, nullptr);
  EXPECT_EQ(segmenter->name(), "patch");
  for (cv::Size size : {cv::Size(1024, 768), cv::Size(300, 700)}) {
    const cv::Mat photo = StreetLike(size);
    StatusOr<SegmentationResult> result = segmenter->Segment(photo);
    ASSERT_TRUE(result.ok()) << result.status().ToString();
    EXPECT_EQ(result->input_size, size);
    // The working grid keeps the aspect ratio within a cell.
    const double aspect = static_cast<double>(size.width) / size.height;
    const double working_aspect =
        static_cast<double>(result->working_size.width) / result->working_size.height;
    EXPECT_NEAR(working_aspect, aspect, aspect * 0.1);
    cv::Mat sum = cv::Mat::zeros(result->working_size, CV_32F);
    for (const cv::Mat& p : result->probabilities) {
      ASSERT_EQ(p.size(), result->working_size);
      ASSERT_EQ(p.type(), CV_32F);
      sum += p;
    }
    double lo = 0.0, hi = 0.0;
    cv::minMaxLoc(sum, &lo, &hi);
    EXPECT_NEAR(lo, 1.0, 1e-4);
    EXPECT_NEAR(hi, 1.0, 1e-4);
    cv::Mat excess = result->window_probability - result->probability(SegClass::kFacade);
    cv::minMaxLoc(excess, &lo, &hi);
    EXPECT_LE(hi, 1e-5) << "p(window) must be part of p(facade)";
    const cv::Mat labels = result->LabelsAt(size);
    ASSERT_EQ(labels.size(), size);
    cv::minMaxLoc(labels, &lo, &hi);
    EXPECT_LE(hi, 6.0);
    // Top rows look like sky, bottom rows do not.
    const cv::Mat sky = result->ProbabilityAt(SegClass::kSky, size);
    EXPECT_GT(cv::mean(sky.rowRange(0, size.height / 8))[0],
              cv::mean(sky.rowRange(size.height * 7 / 8, size.height))[0]);
  }
}

TEST(PatchClassifierSegmenterTest, ConcurrentCallsMatchSerial) {
  auto segmenter = LoadCommitted();
  ASSERT_NE(segmenter, nullptr);
  const cv::Mat photo = StreetLike({640, 480});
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
  options.model_path = TempPath("no-such-model.yml.gz");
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
    const std::string path = TempPath(c.name);
    auto segmenter = LoadModelText(path, c.content, {});
    EXPECT_FALSE(segmenter.ok()) << c.name;
    if (!segmenter.ok()) {
      EXPECT_EQ(segmenter.status().code(), StatusCode::kDataLoss)
          << c.name << ": " << segmenter.status().ToString();
      EXPECT_NE(segmenter.status().message().find(path), std::string::npos) << c.name;
    }
  }
}

// A two-leaf forest in OpenCV's YAML: the root splits on feature `var` at 0.5, the left leaf
// votes for output 1 (façade wall), the right one for output 2 (sky).
std::string TinyForestYaml(const std::string& prefix, int var) {
  auto matrix = [&prefix](const std::string& name, const char* type, const std::string& data,
                          int rows) {
    return prefix + name + ": !!opencv-matrix\n   rows: " + std::to_string(rows) +
           "\n   cols: 1\n   dt: " + type + "\n   data: [ " + data + " ]\n";
  };
  return matrix("roots", "i", "0", 1) + matrix("var", "i", std::to_string(var) + ", -1, -1", 3) +
         matrix("threshold", "f", "0.5, 0., 0.", 3) + matrix("left", "i", "1, 1, 2", 3) +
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

// Version 1 files (one forest) still load; a version 2 file's context stage is read and used,
// and a context stage of another layout or with out-of-range nodes is refused.
TEST(PatchClassifierSegmenterTest, ContextStageLoadsAndIsChecked) {
  // Context feature 0 of the stacked row follows the features: the cell's own vote fraction of
  // output 0 ("other"), which the tiny first forest never votes for, so every cell is façade.
  const int stacked_first = PatchFeatureCount();
  auto context_header = [](int stages) {
    return "context_stages: " + std::to_string(stages) +
           "\ncontext_feature_version: 1\ncontext_feature_count: 72\ncontext_folds: 2\n";
  };
  struct Case {
    std::string name;
    std::string content;
    bool loads;
    int stages;
  };
  const std::string stage1 = TinyForestYaml("context1_", stacked_first);
  const std::vector<Case> cases = {
      {"v1.yml", TinyModelYaml(1, ""), true, 0},
      {"v2_single.yml", TinyModelYaml(2, "context_stages: 0\n"), true, 0},
      {"v2_context.yml", TinyModelYaml(2, context_header(1) + stage1), true, 1},
      {"v2_two_stages.yml",
       TinyModelYaml(2, context_header(2) + stage1 + TinyForestYaml("context2_", stacked_first)),
       true, 2},
      {"v2_layout.yml",
       TinyModelYaml(2,
                     "context_stages: 1\ncontext_feature_version: 1\ncontext_feature_count: "
                     "59\n" +
                         stage1),
       false, 0},
      {"v2_out_of_range.yml",
       TinyModelYaml(2, context_header(1) + TinyForestYaml("context1_", stacked_first + 72)), false,
       0},
      {"v2_missing_stage.yml", TinyModelYaml(2, context_header(2) + stage1), false, 0},
      {"v2_no_context_forest.yml", TinyModelYaml(2, context_header(1)), false, 0},
  };
  const cv::Mat photo(96, 128, CV_8UC3, cv::Scalar(200, 120, 40));
  PatchClassifierOptions options;
  options.sky_colour_power = 0.0;
  options.vegetation_colour_power = 0.0;
  for (const Case& c : cases) {
    const std::string path = TempPath(c.name);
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
    // The first forest alone calls this photo sky or façade by its L mean (feature 0); the
    // context forest always says façade.
    if (c.stages > 0) {
      const cv::Mat facade = seg->ProbabilityAt(SegClass::kFacade, photo.size());
      EXPECT_GT(cv::mean(facade)[0], 0.9) << c.name;
    }
  }
}

// Measured with the committed model on val photos 1-5 (citypose-eval-seg --limit 5), minus a
// margin for other OpenCV builds and JPEG decoders.
constexpr double kFacadeFloor = 0.70;  // measured 0.774
// Measured 0.775 (0.670 without the colour steps, which this floor would catch).
constexpr double kSkyFloor = 0.70;

// Façade IoU on the first val photos. The floor is the figure measured with the committed model
// on these photos (see the README's table) minus a margin for other OpenCV builds.
TEST(PatchClassifierSegmenterTest, FacadeIoUOnRealLabelledPhotos) {
  const std::string dir = LabelMeFacadeDir();
  if (!std::filesystem::exists(dir + "/val.txt")) {
    GTEST_SKIP() << "LabelMeFacade not found at " << dir << " (../shared is absent)";
  }
  auto segmenter = LoadCommitted();
  ASSERT_NE(segmenter, nullptr);
  auto stems = ReadSegmentationSplit(dir, "val.txt");
  ASSERT_TRUE(stems.ok()) << stems.status().ToString();
  SegmentationConfusion confusion;
  for (int i = 0; i < 5; ++i) {
    auto photo = ReadLabelMeFacadePhoto(dir, (*stems)[i]);
    ASSERT_TRUE(photo.ok()) << photo.status().ToString();
    auto result = segmenter->Segment(photo->bgr);
    ASSERT_TRUE(result.ok()) << result.status().ToString();
    confusion.Add(photo->labels, result->LabelsAt(photo->bgr.size()));
  }
  const double facade = confusion.MergedIoU(static_cast<int>(SegClass::kFacade));
  const double sky = confusion.MergedIoU(static_cast<int>(SegClass::kSky));
  RecordProperty("facade_iou", std::to_string(facade));
  RecordProperty("sky_iou", std::to_string(sky));
  EXPECT_GT(facade, kFacadeFloor) << "sky IoU " << sky;
  EXPECT_GT(sky, kSkyFloor) << "facade IoU " << facade;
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
