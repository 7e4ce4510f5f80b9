#include "core/vision/segmentation_data.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/base/temp_dir.h"
#include "core/vision/patch_classifier_segmenter.h"

namespace citypose {
namespace {

using citypose::testing::TempDir;

// A scene as citypose-synth writes it: sky (blue, noisy) above a façade (grey-brown with dark
// window-like squares), the boundary at `horizon` rows.
void WriteScene(const TempDir& dir, const std::string& stem, int horizon, uint64_t seed) {
  cv::Mat bgr(96, 128, CV_8UC3), labels(96, 128, CV_8U);
  cv::RNG rng(seed);
  for (int y = 0; y < bgr.rows; ++y) {
    for (int x = 0; x < bgr.cols; ++x) {
      const int n = rng.uniform(-12, 12);
      const bool sky = y < horizon;
      const bool window = !sky && (x / 8) % 3 == 1 && (y / 8) % 3 == 1;
      bgr.at<cv::Vec3b>(y, x) = sky      ? cv::Vec3b(cv::saturate_cast<uint8_t>(220 + n), 170, 120)
                                : window ? cv::Vec3b(40, 40, cv::saturate_cast<uint8_t>(45 + n))
                                         : cv::Vec3b(90, cv::saturate_cast<uint8_t>(110 + n), 140);
      labels.at<uint8_t>(y, x) = sky ? 2 : (window ? 6 : 1);
    }
  }
  std::ofstream(dir.Path(stem + ".json")) << "{}";
  ASSERT_TRUE(cv::imwrite(dir.Path(stem + ".png"), bgr));
  ASSERT_TRUE(cv::imwrite(dir.Path(stem + "_label.png"), labels));
}

TEST(SegmentationDataTest, ReadsScenesInDesignLayout) {
  TempDir dir("seg_scenes");
  WriteScene(dir, "scene_0001", 40, 1);
  WriteScene(dir, "scene_0000", 30, 2);
  // A scene without a label image is not a training photo.
  std::ofstream(dir.Path("scene_0002.json")) << "{}";
  StatusOr<std::vector<std::string>> stems = ListLabelledScenes(dir.Path(""));
  ASSERT_TRUE(stems.ok()) << stems.status().ToString();
  EXPECT_EQ(*stems, (std::vector<std::string>{"scene_0000", "scene_0001"}));

  StatusOr<LabelledPhoto> photo =
      ReadLabelledPhoto({LabelledPhotoRef::Layout::kScene, dir.Path(""), "scene_0000"});
  ASSERT_TRUE(photo.ok()) << photo.status().ToString();
  EXPECT_EQ(photo->bgr.size(), cv::Size(128, 96));
  EXPECT_EQ(photo->labels.at<uint8_t>(10, 10), 2);
  EXPECT_EQ(photo->labels.at<uint8_t>(90, 0), 1);
}

TEST(SegmentationDataTest, BadScenesAreClearErrors) {
  TempDir dir("seg_bad_scenes");
  EXPECT_EQ(ListLabelledScenes(dir.Path("absent")).status().code(), StatusCode::kNotFound);
  EXPECT_EQ(ListLabelledScenes(dir.Path("")).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(ReadScenePhoto(dir.Path(""), "none").status().code(), StatusCode::kNotFound);

  WriteScene(dir, "ids", 40, 3);
  cv::Mat labels(96, 128, CV_8U, cv::Scalar(7));  // 7 is not an id of DESIGN.md §4
  ASSERT_TRUE(cv::imwrite(dir.Path("ids_label.png"), labels));
  EXPECT_EQ(ReadScenePhoto(dir.Path(""), "ids").status().code(), StatusCode::kDataLoss);

  WriteScene(dir, "size", 40, 4);
  ASSERT_TRUE(cv::imwrite(dir.Path("size_label.png"), cv::Mat(10, 10, CV_8U, cv::Scalar(1))));
  EXPECT_EQ(ReadScenePhoto(dir.Path(""), "size").status().code(), StatusCode::kDataLoss);

  WriteScene(dir, "junk", 40, 5);
  dir.Write("junk_label.png", "not a png");
  EXPECT_EQ(ReadScenePhoto(dir.Path(""), "junk").status().code(), StatusCode::kDataLoss);
}

// `count` scenes whose horizons step down from `first_horizon`, as training photos.
std::vector<LabelledPhotoRef> WriteScenes(const TempDir& dir, int count, int first_horizon,
                                          int horizon_step, uint64_t first_seed) {
  std::vector<LabelledPhotoRef> photos;
  for (int i = 0; i < count; ++i) {
    const std::string stem = "scene_" + std::to_string(i);
    WriteScene(dir, stem, first_horizon + horizon_step * i, first_seed + i);
    photos.push_back({LabelledPhotoRef::Layout::kScene, dir.Path(""), stem});
  }
  return photos;
}

// A forest small enough for a test: a few shallow trees on 128-pixel photos.
PatchTrainingOptions SmallForestOptions(int trees, int depth, int cells_per_photo) {
  PatchTrainingOptions options;
  options.num_trees = trees;
  options.max_depth = depth;
  options.cells_per_photo = cells_per_photo;
  options.features.working_long_side = 128;
  return options;
}

// The training path end to end on rendered-scene inputs, with and without the context stage: a
// small forest learns sky above façade and the written model serves it.
class PatchTrainingTest : public ::testing::TestWithParam<int> {};

TEST_P(PatchTrainingTest, TrainsOnScenes) {
  const int stages = GetParam();
  TempDir dir("seg_train_scenes_" + std::to_string(stages));
  const std::vector<LabelledPhotoRef> photos = WriteScenes(dir, 6, 24, 8, 10);
  PatchTrainingOptions options = SmallForestOptions(4, 6, 120);
  options.context_stages = stages;
  options.context_folds = 3;
  const std::string model = dir.Path("model.yml.gz");
  StatusOr<PatchTrainingReport> report = TrainPatchClassifier(photos, options, model, nullptr);
  ASSERT_TRUE(report.ok()) << report.status().ToString();
  EXPECT_EQ(report->photos, 6);
  EXPECT_EQ(report->context_stages, stages);

  PatchClassifierOptions serve;
  serve.model_path = model;
  auto segmenter = PatchClassifierSegmenter::Create(serve);
  ASSERT_TRUE(segmenter.ok()) << segmenter.status().ToString();
  EXPECT_EQ((*segmenter)->context_stages(), stages);
  StatusOr<LabelledPhoto> probe = ReadScenePhoto(dir.Path(""), "scene_2");  // horizon at row 40
  ASSERT_TRUE(probe.ok());
  auto seg = (*segmenter)->Segment(probe->bgr);
  ASSERT_TRUE(seg.ok()) << seg.status().ToString();
  const cv::Mat sky = seg->ProbabilityAt(SegClass::kSky, probe->bgr.size());
  const cv::Mat facade = seg->ProbabilityAt(SegClass::kFacade, probe->bgr.size());
  EXPECT_GT(sky.at<float>(10, 64), 0.5f);
  EXPECT_GT(facade.at<float>(80, 64), 0.5f);
}

INSTANTIATE_TEST_SUITE_P(ContextStages, PatchTrainingTest, ::testing::Values(0, 1, 2),
                         [](const ::testing::TestParamInfo<int>& param_info) {
                           return param_info.param == 0
                                      ? std::string("SingleStage")
                                      : std::to_string(param_info.param) + "ContextStages";
                         });

// Extra window cells are added to the random ones, as many as asked, per photo and per mirror
// image: the scenes' windows are 8-pixel squares on a 24-pixel lattice, so each grid has more of
// them than the random 20 cells take.
TEST(PatchTrainingSamplingTest, AddsTheRequestedWindowCells) {
  TempDir dir("seg_train_windows");
  const std::vector<LabelledPhotoRef> photos = WriteScenes(dir, 3, 16, 4, 20);
  PatchTrainingOptions options = SmallForestOptions(2, 4, 20);
  options.context_stages = 0;
  StatusOr<PatchTrainingReport> plain =
      TrainPatchClassifier(photos, options, dir.Path("plain.yml.gz"), nullptr);
  ASSERT_TRUE(plain.ok()) << plain.status().ToString();
  options.extra_window_cells_per_photo = 5;
  StatusOr<PatchTrainingReport> windows =
      TrainPatchClassifier(photos, options, dir.Path("windows.yml.gz"), nullptr);
  ASSERT_TRUE(windows.ok()) << windows.status().ToString();
  EXPECT_EQ(windows->samples, plain->samples + 3 * 2 * 5);  // 3 photos, each mirrored
  options.extra_window_cells_per_photo = -1;
  std::string error;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_NE(error.find("extra_window_cells_per_photo"), std::string::npos);
}

// A LabelMeFacade photo in the dataset's layout (images/STEM.jpg, labels/STEM.png in its
// palette): sky above a building, the boundary at `horizon` rows.
LabelledPhotoRef WriteLabelMeFacadePhoto(const TempDir& dir, const std::string& stem, int horizon) {
  std::filesystem::create_directories(dir.Path("images"));
  std::filesystem::create_directories(dir.Path("labels"));
  cv::Mat bgr(96, 128, CV_8UC3, cv::Scalar(90, 110, 140)), colour(96, 128, CV_8UC3);
  bgr.rowRange(0, horizon).setTo(cv::Scalar(220, 170, 120));
  colour.setTo(cv::Scalar(0, 0, 128));                         // building, RGB (128, 0, 0)
  colour.rowRange(0, horizon).setTo(cv::Scalar(128, 128, 0));  // sky, RGB (0, 128, 128)
  EXPECT_TRUE(cv::imwrite(dir.Path("images/" + stem + ".jpg"), bgr));
  EXPECT_TRUE(cv::imwrite(dir.Path("labels/" + stem + ".png"), colour));
  return {LabelledPhotoRef::Layout::kLabelMeFacade, dir.Path(""), stem};
}

// crop_fraction adds a centred crop, and its mirror image, of each LabelMeFacade photo and of
// no render: with fewer random cells than any grid has, every grid gives exactly that many.
TEST(PatchTrainingSamplingTest, CropsOnlyTheLabelMeFacadePhotos) {
  TempDir dir("seg_train_crops");
  std::vector<LabelledPhotoRef> photos = WriteScenes(dir, 2, 30, 10, 40);
  photos.push_back(WriteLabelMeFacadePhoto(dir, "lmf_a", 36));
  photos.push_back(WriteLabelMeFacadePhoto(dir, "lmf_b", 44));
  PatchTrainingOptions options = SmallForestOptions(2, 4, 20);
  options.context_stages = 0;
  StatusOr<PatchTrainingReport> plain =
      TrainPatchClassifier(photos, options, dir.Path("plain.yml.gz"), nullptr);
  ASSERT_TRUE(plain.ok()) << plain.status().ToString();
  EXPECT_EQ(plain->samples, 4 * 2 * 20);  // 4 photos, each mirrored
  options.crop_fraction = 0.5;
  StatusOr<PatchTrainingReport> cropped =
      TrainPatchClassifier(photos, options, dir.Path("cropped.yml.gz"), nullptr);
  ASSERT_TRUE(cropped.ok()) << cropped.status().ToString();
  EXPECT_EQ(cropped->samples, plain->samples + 2 * 2 * 20);  // 2 LabelMeFacade crops, mirrored
  EXPECT_EQ(cropped->photos, 4);
  std::string error;
  for (double bad : {0.2, 0.99, -0.5}) {
    options.crop_fraction = bad;
    EXPECT_FALSE(options.IsValid(&error)) << bad;
    EXPECT_NE(error.find("crop_fraction"), std::string::npos);
  }
}

TEST(PatchTrainingOptionsTest, ContextStagesAndFoldsAreChecked) {
  PatchTrainingOptions options;
  std::string error;
  EXPECT_TRUE(options.IsValid(&error)) << error;
  options.context_folds = 1;  // one fold would grow its context forest on nothing
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_NE(error.find("context_folds"), std::string::npos);
  options.context_stages = 0;  // folds do not matter without a context stage
  EXPECT_TRUE(options.IsValid(&error)) << error;
  options.context_stages = -1;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_NE(error.find("context_stages"), std::string::npos);
}

}  // namespace
}  // namespace citypose
