#pragma once

// The default segmenter: the paper's patch classifier (§3.2.2: an SVM on Dollár's integral
// channel features) done with a random forest on a regular grid of patches.
//
// Channels: CIE Luv, gradient magnitude, six unsigned orientation bins of the magnitude and L^2,
// each summed with an integral image so any box costs four lookups. A grid cell (stride x stride
// pixels of the working image) is described by the channel means over boxes around it (the cell,
// two larger centred boxes, a wide horizontal strip, and boxes above and below it: sky lies above
// façades and ground below), local contrast, its row position and the image's mean colour. A
// cv::ml::RTrees forest votes per cell; the last stage's vote fractions (below) are calibrated to
// probabilities with a temperature fitted on training photos held out from its forest, then
// upsampled on demand.
//
// The forest has six outputs: other, façade wall, sky, vegetation, ground, window. Façade in the
// result is wall + window. LabelMeFacade has no roof class, so p(roof) is zero with this model.
//
// Then auto-context stages (Tu and Bai, "Auto-context and its application to high-level vision
// tasks and 3D brain image segmentation", PAMI 2010): another forest sees the same features plus
// the previous forest's vote fractions averaged over boxes around the cell (the cell, 5x5 and
// 15x15 cells, the column above and below, the row left and right, just above, just below, the
// whole photo) and the cell's colour relative to the photo's own sky, wall, vegetation and
// ground. A patch alone cannot tell a glass façade from the sky it mirrors, or a pale blue wall
// from a grey sky; the class layout and colours of the rest of the photo can.

#include <array>
#include <functional>
#include <memory>
#include <opencv2/core/mat.hpp>
#include <span>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/vision/segmentation_data.h"
#include "core/vision/segmenter.h"

namespace citypose {

namespace internal {
struct FlatForest;
// A context stage's samples for one grid (exposed for tests): `samples` (grid.area() rows of
// PatchFeatureCount()) followed by PatchContextFeatureCount() columns computed from the
// previous stage's `votes` (grid.area() x 6 counts out of `trees`).
cv::Mat StackContext(const cv::Mat& samples, const std::vector<int>& votes, cv::Size grid,
                     int trees);
// The cells a training grid grows forests on (exposed for tests): the labelled ones among the
// first `cells_per_photo` of the shuffled `order`, then up to `extra_window_cells` window
// cells from the rest of it, in order, then up to `extra_boundary_cells` others from the rest
// that lie on a boundary eq. 10 scores: a wall or window cell with a sky or ground cell among
// its four neighbours, or the other way round. `outputs` holds each cell's forest output
// (CV_8U, 255 = unlabelled).
std::vector<int> SampleTrainingCells(const cv::Mat& outputs, const std::vector<int>& order,
                                     int cells_per_photo, int extra_window_cells,
                                     int extra_boundary_cells = 0);
}  // namespace internal

struct PatchFeatureOptions {
  // The photo is resized so its longer side is this many pixels (rounded to whole cells); the
  // box sizes below are in these pixels, so features mean the same at any input resolution.
  int working_long_side = 512;
  // Cell size in working pixels: one classification per cell.
  int stride = 8;

  bool IsValid(std::string* error) const;
};

// Bumped whenever the feature layout changes; a model records the version it was trained with.
inline constexpr int kPatchFeatureVersion = 1;
int PatchFeatureCount();
// Columns a context stage adds: 10 boxes x 6 outputs of vote fractions, then L, u, v of the cell
// minus the vote-weighted mean of sky, wall, vegetation and ground (1e4 when a class has less
// than one confident cell).
int PatchContextFeatureCount();

struct PatchFeatures {
  cv::Size working_size;  // the resized photo: grid_size * stride
  cv::Size grid_size;     // cells across and down
  cv::Mat samples;        // grid_size.area() rows (row-major cells) x PatchFeatureCount(), CV_32F
  cv::Mat working_bgr;    // the resized photo (CV_8UC3), the guide for edge refinement
};

// Accepts 8-bit grey, BGR or BGRA. InvalidArgument for empty/unsupported images; Internal when
// OpenCV fails.
StatusOr<PatchFeatures> ExtractPatchFeatures(const cv::Mat& image,
                                             const PatchFeatureOptions& options);

struct PatchTrainingOptions {
  PatchFeatureOptions features;
  uint64_t seed = 1;
  int num_trees = 40;
  int max_depth = 14;
  int min_sample_count = 8;
  // Random cells per photo used to grow the forest (the rest only cost time: neighbouring cells
  // are nearly the same sample).
  int cells_per_photo = 1000;
  // Window cells per photo added to the random ones (0: none). Windows are 3 % of LabelMeFacade's
  // pixels, so random cells give the forest few to learn the served window mask from.
  int extra_window_cells_per_photo = 0;
  // Cells on a wall-or-window / sky-or-ground boundary per rendered scene, added to the random
  // ones (0: none). Eq. 10 is decided at those boundaries (the skyline, the walls' feet and
  // edges), and random cells are mostly inside large regions. Renders only: their labels are
  // exact to the pixel, LabelMeFacade's polygons are not (with them too, 50 per photo, the
  // real photos' sky IoU fell from 0.817 to 0.805). Only wall / ground boundaries (the walls'
  // feet, where most misses are), 100 per render, measured no better: most likely position at
  // the true rotation within 1 / 2 / 4 m 74.5 / 81.3 / 85.8 % on the 4 validation sets pooled,
  // against 73.8 / 81.5 / 86.8 % for the shipped model.
  int extra_boundary_cells_per_render = 0;
  // LabelMeFacade photos also train as the centred crop of this fraction of each side, and its
  // mirror image (0: off; else in [0.3, 0.95]). The 100 real photos are all the model sees of
  // real streets, and a crop shows the same street as a nearer camera or a longer lens would.
  // Renders are not cropped (citypose-synth makes as many as wanted). Measured at 0.7 and not
  // shipped (models/README.md): LabelMeFacade val façade 0.799 and sky 0.821 against 0.792 /
  // 0.817, but the renders' positions got worse, and the file is 10.9 MB.
  double crop_fraction = 0.0;
  // Fraction of the training photos held out to fit the probability calibration; the final
  // forest is then grown on all photos.
  double calibration_fraction = 0.2;
  // Auto-context stages after the first forest (0: the first forest only). Each stage's forest
  // sees the features plus the previous stage's votes around the cell and the class colours
  // (PatchContextFeatureCount); serving costs one forest pass per stage.
  int context_stages = 1;
  // A context stage must learn from the previous stage's votes as they look on photos that
  // stage never saw (on its own training photos they are overconfident), so each photo's
  // context comes from a forest grown without its fold (a photo and its mirror image share a
  // fold). Costs `context_folds` more forests of training time per stage. With two or more
  // stages the folds are not nested (a later stage's fold forest learns from context that
  // earlier fold forests built with the held-out fold's labels): the usual stacking shortcut.
  // Training keeps every photo's full grid of features, and of context per stage, in memory.
  int context_folds = 4;

  bool IsValid(std::string* error) const;
};

struct PatchTrainingReport {
  int photos = 0;
  int samples = 0;
  int context_stages = 0;  // 0: single-stage model
  int context_folds = 0;
  double temperature = 1.0;
  double vote_floor = 0.0;
  double smoothing_sigma_cells = 0.0;
  double calibration_nll_before = 0.0;  // mean -log p of the true class, raw vote fractions
  double calibration_nll_after = 0.0;   // ... after calibration
  double seconds = 0.0;
};

// Trains on exactly the listed photos (LabelMeFacade or rendered scenes, segmentation_data.h)
// and writes the model to `out_path`. `progress` (may be empty) gets a phase name and [0, 1].
StatusOr<PatchTrainingReport> TrainPatchClassifier(
    const std::vector<LabelledPhotoRef>& photos, const PatchTrainingOptions& options,
    const std::string& out_path, const std::function<void(const char*, double)>& progress);

struct PatchClassifierOptions {
  std::string model_path;  // required: e.g. <repo>/models/patch_segmenter.yml.gz
  // Gaussian smoothing of the probability grid (in cells; 0 = none): neighbouring cells vote
  // together, which removes isolated misclassified cells. Negative: the value fitted with the
  // calibration and stored in the model (the probabilities are calibrated for that one).
  double smoothing_sigma_cells = -1.0;
  // Cells are coarse (16 px of a 1024-px photo), so class boundaries would fall between cell
  // centres. With a factor N > 0 the maps are served at N times the grid resolution, upsampled
  // and then snapped to the photo's colour edges with a guided filter (He et al. 2010; OpenCV
  // ximgproc). 0 serves the grid itself.
  int edge_refinement_factor = 2;
  // Guided filter regulariser for colours in [0, 1]: edges weaker than about sqrt(eps) in
  // colour are smoothed over.
  double edge_refinement_eps = 0.01;
  // Sky and vegetation from the photo's own colours (RefineClassByColour) with these powers on
  // the colour likelihood ratio; 0 turns a step off. The forest's cells are 16 px of a 1024-px
  // photo, so sky between foliage, poles and rooftops came out façade (rendered Lower East Side:
  // p(façade) 0.13-0.5 on sky pixels), and eq. 10 then hardly penalised a model edge there.
  // Measured with citypose-eval-translation (true rotation, most likely position within 1 m):
  // 100 Lower East Side validation scenes 33 -> 46 % with the sky step, 100 Heidelberg 35 ->
  // 46 % (power 0.5: 41 / 39 %); the vegetation step then took Localize()'s answers within 1 m
  // from 30 to 33 % and 29 to 36 %. LabelMeFacade (first 150 val photos): sky IoU 0.766 ->
  // 0.784, vegetation 0.355 -> 0.411. A ground step lowered ground IoU; a second sky step
  // lowered sky IoU. Since the auto-context stage (which sees each cell's colour against the
  // photo's own sky) a full sky step counts the colour twice on real photos: the sky power
  // was re-chosen on the first 200 LabelMeFacade val photos (sky IoU 0.797 / 0.805 / 0.808 /
  // 0.811 / 0.812 / 0.809 at 1 / 0.7 / 0.5 / 0.3 / 0.15 / 0; façade within 0.004), 0.3 in the
  // middle of the flat part; all 400: sky 0.814 -> 0.824, façade 0.791 -> 0.793. The
  // translation stage keeps 1 (CreatePatchClassifierForTranslation): on the renders 0.5 lost
  // (true rotation, most likely within 1 / 2 / 4 m, the 4 validation sets pooled: 76.0 / 82.0 /
  // 85.8 % against 76.5 / 82.8 / 86.8 %).
  double sky_colour_power = 0.3;
  double vegetation_colour_power = 1.0;
  bool IsValid(std::string* error) const;
};

// One step of a per-photo colour model for one class (the sky, vegetation): colour histograms
// (8 levels per channel) of the class, weighted by its probability, and of everything else,
// weighted by the rest, give each pixel a likelihood ratio; the class's probability moves by
// the ratio to the power `power` (the forest saw colour already, so a full Bayes step would
// count it twice) and the other maps share the rest in their old proportions, so the maps still
// sum to one. Nothing changes when the class's mass is under 1 % or over 99 % of the pixels
// (too little to model one side), or when the inputs do not match: `bgr_u8` CV_8UC3, every map
// CV_32FC1 of its size, maps[class_index] the class.
void RefineClassByColour(const cv::Mat& bgr_u8, size_t class_index, double power,
                         std::span<cv::Mat> maps);

class PatchClassifierSegmenter final : public Segmenter {
 public:
  // NotFound when the model file is missing; DataLoss when it is damaged, of another format or
  // version, or does not match this build's feature layout. Called at start-up.
  static StatusOr<std::unique_ptr<PatchClassifierSegmenter>> Create(
      const PatchClassifierOptions& options);

  StatusOr<SegmentationResult> Segment(const cv::Mat& bgr) const override;
  std::string name() const override { return "patch"; }

  const PatchFeatureOptions& feature_options() const { return features_; }
  int context_stages() const { return static_cast<int>(context_forests_.size()); }
  double temperature() const { return temperature_; }
  double smoothing_sigma_cells() const { return smoothing_sigma_cells_; }

 private:
  PatchClassifierSegmenter() = default;

  PatchClassifierOptions options_;
  PatchFeatureOptions features_;
  double temperature_ = 1.0;
  // The calibration of the last stage's votes.
  double vote_floor_ = 0.0;
  double smoothing_sigma_cells_ = 0.0;
  // Immutable after Create, so concurrent Segment calls only read them. context_forests_ is
  // empty for a single-stage model.
  std::shared_ptr<const internal::FlatForest> forest_;
  std::vector<std::shared_ptr<const internal::FlatForest>> context_forests_;
};

// The model shipped with the repository: <source dir>/models/patch_segmenter.yml.gz.
inline constexpr const char* kDefaultPatchModelRelativePath = "models/patch_segmenter.yml.gz";

}  // namespace citypose
