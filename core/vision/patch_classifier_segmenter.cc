#include "core/vision/patch_classifier_segmenter.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <numeric>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/ml.hpp>
#include <opencv2/ximgproc/edge_filter.hpp>
#include <random>
#include <span>

#include "core/vision/segmentation_data.h"

namespace citypose {
namespace internal {

// One tree node of the flattened forest. Internal: var >= 0, go left when x[var] <= threshold.
// Leaf: var < 0 and `left` is the index of the output (kForestLabels) it votes for.
struct FlatForest {
  std::vector<int32_t> var;
  std::vector<float> threshold;
  std::vector<int32_t> left;
  std::vector<int32_t> right;
  std::vector<int32_t> roots;
};

}  // namespace internal

namespace {

using internal::FlatForest;

constexpr const char* kModelFormat = "citypose-patch-segmenter";
// 2 added the optional context stages; version 1 files (single stage) still load.
constexpr int kModelVersion = 2;

// Channels summed by integral images.
enum Channel { kL = 0, kU, kV, kMag, kOrient0, kLSquared = kOrient0 + 6, kNumChannels };
constexpr int kNumMeanChannels = kLSquared;  // L, u, v, magnitude, 6 orientation bins
constexpr int kNumOrientations = 6;

// Boxes around a cell centre, in working pixels at working_long_side 512 and stride 8 (they
// scale with both). {x0, y0, x1, y1} relative to the centre; kToEdge reaches the photo's border.
struct Box {
  float x0, y0, x1, y1;
};
constexpr float kToEdge = 1e6f;
constexpr std::array<Box, 8> kBoxes = {{
    {-4, -4, 4, 4},         // the cell itself
    {-12, -12, 12, 12},     // close context: window frames, leaves
    {-32, -32, 32, 32},     // wide context: which surface the cell is part of
    {-64, -8, 64, 8},       // horizontal strip: façade rows, horizon, kerb lines run sideways
    {-16, -80, 16, -16},    // above: façade below sky, ground below façade
    {-16, 16, 16, 80},      // below
    {-4, -kToEdge, 4, -4},  // the column up to the top: above a sky pixel there is only sky
    {-4, 4, 4, kToEdge},    // the column down to the bottom: below ground there is only ground
}};
// Means of every mean-channel per box, L std dev in the first two boxes, the orientation
// histogram of box 1 normalised by its magnitude sum (texture independent of contrast), the row
// position, the photo's mean L/u/v, and box 1's L relative to the photo's mean (trees cannot
// subtract two features).
constexpr int kFeatureCount =
    static_cast<int>(kBoxes.size()) * kNumMeanChannels + 2 + kNumOrientations + 1 + 3 + 1;

// Forest outputs: our label ids (façade wall, window as separate outputs).
constexpr std::array<int, 6> kForestLabels = {0, 1, 2, 4, 5, 6};

cv::Size WorkingSize(cv::Size input, const PatchFeatureOptions& options) {
  const double scale =
      static_cast<double>(options.working_long_side) / std::max(input.width, input.height);
  const int s = options.stride;
  const int w = std::max(1, static_cast<int>(std::lround(input.width * scale / s))) * s;
  const int h = std::max(1, static_cast<int>(std::lround(input.height * scale / s))) * s;
  return {w, h};
}

cv::Mat ToBgr(const cv::Mat& image) {
  if (image.channels() == 3) return image;
  cv::Mat bgr;
  cv::cvtColor(image, bgr, image.channels() == 1 ? cv::COLOR_GRAY2BGR : cv::COLOR_BGRA2BGR);
  return bgr;
}

Status CheckImage(const cv::Mat& image) {
  if (image.empty()) return InvalidArgumentError("image is empty");
  if (image.depth() != CV_8U ||
      (image.channels() != 1 && image.channels() != 3 && image.channels() != 4)) {
    return InvalidArgumentError("image must be 8-bit grey, BGR or BGRA");
  }
  return Status::Ok();
}

// Unsigned gradient orientation in six 30-degree bins (an edge is the same edge whichever side
// is brighter), by comparisons with tan 30 and tan 60 instead of an atan per pixel.
int OrientationBin(float fx, float fy) {
  if (fy < 0.0f || (fy == 0.0f && fx < 0.0f)) {
    fx = -fx;
    fy = -fy;
  }
  constexpr float kTan30 = 0.57735027f, kTan60 = 1.7320508f;
  const float ax = std::abs(fx);
  const int quadrant_bin = fy < kTan30 * ax ? 0 : (fy < kTan60 * ax ? 1 : 2);
  return fx >= 0.0f ? quadrant_bin : kNumOrientations - 1 - quadrant_bin;
}

PatchFeatures ComputeFeatures(const cv::Mat& bgr, const PatchFeatureOptions& options) {
  PatchFeatures out;
  out.working_size = WorkingSize(bgr.size(), options);
  out.grid_size = {out.working_size.width / options.stride,
                   out.working_size.height / options.stride};
  cv::Mat working;
  // INTER_AREA averages whole pixels when shrinking (anti-aliased); LINEAR when enlarging.
  const bool shrinking = out.working_size.area() < bgr.size().area();
  cv::resize(bgr, working, out.working_size, 0, 0, shrinking ? cv::INTER_AREA : cv::INTER_LINEAR);
  out.working_bgr = working;
  // 8-bit Luv (OpenCV's table-driven path, several times faster than float); the forest only
  // compares values, so the channel scaling does not matter.
  cv::Mat luv;
  cv::cvtColor(working, luv, cv::COLOR_BGR2Luv);
  cv::Mat lightness;
  cv::extractChannel(luv, lightness, 0);
  cv::Mat gx, gy;
  cv::Sobel(lightness, gx, CV_16S, 1, 0, 3);
  cv::Sobel(lightness, gy, CV_16S, 0, 1, 3);

  // One pass accumulates every channel into blocks of half a cell: every box edge lies on a
  // block, so box sums come from integral images (stride/2)^2 times smaller than the photo.
  const int w = out.working_size.width, h = out.working_size.height;
  const int block = options.stride / 2;
  const int bw = w / block, bh = h / block;
  cv::Mat block_sums = cv::Mat::zeros(bh, bw, CV_64FC(kNumChannels));
  for (int y = 0; y < h; ++y) {
    const cv::Vec3b* pixel = luv.ptr<cv::Vec3b>(y);
    const int16_t* dx = gx.ptr<int16_t>(y);
    const int16_t* dy = gy.ptr<int16_t>(y);
    double* row = block_sums.ptr<double>(y / block);
    for (int x = 0; x < w; ++x) {
      double* acc = row + (x / block) * kNumChannels;
      const double l = pixel[x][0];
      acc[kL] += l;
      acc[kU] += pixel[x][1];
      acc[kV] += pixel[x][2];
      acc[kLSquared] += l * l;
      const float fx = dx[x], fy = dy[x];
      const float mag = std::sqrt(fx * fx + fy * fy);
      acc[kMag] += mag;
      if (mag > 0.0f) acc[kOrient0 + OrientationBin(fx, fy)] += mag;
    }
  }
  cv::Mat block_means = block_sums / static_cast<double>(block * block);
  std::array<cv::Mat, kNumChannels> planes;
  cv::split(block_means, planes.data());
  std::array<cv::Mat, kNumChannels> integral;
  for (int c = 0; c < kNumChannels; ++c) cv::integral(planes[c], integral[c], CV_64F);

  std::array<double, 3> global_mean{};
  for (int c = 0; c < 3; ++c) global_mean[c] = integral[c].at<double>(bh, bw) / (bw * bh);

  // Box offsets in blocks: working pixels scale with the working size; the cell box with the
  // stride.
  const float to_blocks = static_cast<float>(options.working_long_side) / 512.0f / block;
  const float cell_to_blocks = static_cast<float>(options.stride) / 8.0f / block;
  out.samples.create(out.grid_size.area(), kFeatureCount, CV_32F);
  for (int gy_i = 0; gy_i < out.grid_size.height; ++gy_i) {
    for (int gx_i = 0; gx_i < out.grid_size.width; ++gx_i) {
      // The cell's centre in block units: cells are two blocks wide.
      const float cx = 2.0f * gx_i + 1.0f;
      const float cy = 2.0f * gy_i + 1.0f;
      float* f = out.samples.ptr<float>(gy_i * out.grid_size.width + gx_i);
      int k = 0;
      std::array<double, kNumChannels> box1{};
      std::array<double, 2> l_std{};
      for (size_t b = 0; b < kBoxes.size(); ++b) {
        const float s = b == 0 ? cell_to_blocks : to_blocks;
        auto edge = [s](float centre, float offset) {
          if (offset >= kToEdge) return std::numeric_limits<int>::max() / 2;
          if (offset <= -kToEdge) return std::numeric_limits<int>::min() / 2;
          return static_cast<int>(std::lround(centre + offset * s));
        };
        int x0 = edge(cx, kBoxes[b].x0), x1 = edge(cx, kBoxes[b].x1);
        int y0 = edge(cy, kBoxes[b].y0), y1 = edge(cy, kBoxes[b].y1);
        // Clamp to the photo; a box entirely outside shrinks to the nearest border row/column,
        // so "above" at the top row describes the top edge (the row feature says where it is).
        x0 = std::clamp(x0, 0, bw - 1);
        y0 = std::clamp(y0, 0, bh - 1);
        x1 = std::clamp(x1, x0 + 1, bw);
        y1 = std::clamp(y1, y0 + 1, bh);
        const double inv_area = 1.0 / ((x1 - x0) * (y1 - y0));
        std::array<double, kNumChannels> mean;
        for (int c = 0; c < kNumChannels; ++c) {
          const cv::Mat& ii = integral[c];
          mean[c] = (ii.at<double>(y1, x1) - ii.at<double>(y0, x1) - ii.at<double>(y1, x0) +
                     ii.at<double>(y0, x0)) *
                    inv_area;
        }
        for (int c = 0; c < kNumMeanChannels; ++c) f[k++] = static_cast<float>(mean[c]);
        if (b < 2) l_std[b] = std::sqrt(std::max(0.0, mean[kLSquared] - mean[kL] * mean[kL]));
        if (b == 1) box1 = mean;
      }
      f[k++] = static_cast<float>(l_std[0]);
      f[k++] = static_cast<float>(l_std[1]);
      double orient_sum = 1e-3;
      for (int o = 0; o < kNumOrientations; ++o) orient_sum += box1[kOrient0 + o];
      for (int o = 0; o < kNumOrientations; ++o) {
        f[k++] = static_cast<float>(box1[kOrient0 + o] / orient_sum);
      }
      f[k++] = cy / static_cast<float>(bh);
      for (int c = 0; c < 3; ++c) f[k++] = static_cast<float>(global_mean[c]);
      f[k++] = static_cast<float>(box1[kL] - global_mean[0]);
    }
  }
  return out;
}

// Vote counts per output for one feature row.
void ForestVotes(const FlatForest& forest, const float* sample,
                 std::array<int, kForestLabels.size()>* votes) {
  votes->fill(0);
  for (int32_t root : forest.roots) {
    int32_t n = root;
    while (forest.var[n] >= 0) {
      n = sample[forest.var[n]] <= forest.threshold[n] ? forest.left[n] : forest.right[n];
    }
    ++(*votes)[forest.left[n]];
  }
}

// Calibrated probabilities of the forest outputs: (fraction + floor)^(1/T), normalised.
void Calibrate(const std::array<int, kForestLabels.size()>& votes, int num_trees,
               double temperature, double floor, std::array<float, kForestLabels.size()>* p) {
  double sum = 0.0;
  std::array<double, kForestLabels.size()> q;
  for (size_t i = 0; i < votes.size(); ++i) {
    q[i] = std::pow(static_cast<double>(votes[i]) / num_trees + floor, 1.0 / temperature);
    sum += q[i];
  }
  for (size_t i = 0; i < votes.size(); ++i) (*p)[i] = static_cast<float>(q[i] / sum);
}

int OutputOfLabel(int label) {
  for (size_t i = 0; i < kForestLabels.size(); ++i) {
    if (kForestLabels[i] == label) return static_cast<int>(i);
  }
  return -1;
}

constexpr int kOutputs = static_cast<int>(kForestLabels.size());

// Votes per cell and output (cells x kOutputs, row-major) for one feature row per cell.
std::vector<int> GridVotes(const FlatForest& forest, const cv::Mat& samples) {
  const int cells = samples.rows;
  // Tree by tree over all cells: a tree's top levels stay in cache for the whole grid, which
  // is several times faster than walking every tree per cell once the forest exceeds the cache.
  // Measured slower (Segment() per 1024x768 photo, medians, back to back with this loop's 28.0-28.6
  // ms): one 16-byte record per node instead of four arrays, 30.3-30.7 ms (the depth-first arrays
  // hold more of a path per cache line); 8 cells stepped together, 30.7-30.8 ms; tiles of 256 to
  // 4096 cells with every tree per tile, 29.6-35.5 ms (this loop 29.2-30.1 ms in those runs).
  std::vector<int> votes(static_cast<size_t>(cells) * kOutputs, 0);
  const int32_t* var = forest.var.data();
  const float* threshold = forest.threshold.data();
  const int32_t* left = forest.left.data();
  const int32_t* right = forest.right.data();
  for (int32_t root : forest.roots) {
    for (int cell = 0; cell < cells; ++cell) {
      const float* sample = samples.ptr<float>(cell);
      int32_t n = root;
      while (var[n] >= 0) n = sample[var[n]] <= threshold[n] ? left[n] : right[n];
      ++votes[static_cast<size_t>(cell) * kOutputs + left[n]];
    }
  }
  return votes;
}

// The auto-context stage's boxes, in cells of a grid whose longer side is 64 (they scale with
// the grid), relative to the cell's centre; kToEdge reaches the grid's border. Boxes are clipped
// to the grid, but unlike the pixel boxes one left empty is not moved inside: it reads as -1,
// "nothing there" (the column above a top-row cell).
constexpr std::array<Box, 10> kContextBoxes = {{
    {-0.5f, -0.5f, 0.5f, 0.5f},              // the cell's own first-stage votes
    {-2.5f, -2.5f, 2.5f, 2.5f},              // its neighbourhood
    {-7.5f, -7.5f, 7.5f, 7.5f},              // the surface it is part of
    {-1.5f, -kToEdge, 1.5f, -0.5f},          // the column above, to the top
    {-1.5f, 0.5f, 1.5f, kToEdge},            // the column below, to the bottom
    {-kToEdge, -1.5f, -0.5f, 1.5f},          // the row to the left
    {0.5f, -1.5f, kToEdge, 1.5f},            // the row to the right
    {-2.5f, -12.5f, 2.5f, -2.5f},            // just above
    {-2.5f, 2.5f, 2.5f, 12.5f},              // just below
    {-kToEdge, -kToEdge, kToEdge, kToEdge},  // the whole photo
}};
constexpr int kContextFeatureVersion = 1;
constexpr int kMaxContextStages = 4;
// Per-photo colour models: the cell's colour relative to this photo's confident sky, wall,
// vegetation and ground (outputs 2, 1, 3, 4). The same pale blue is sky in one photo and a
// painted wall under a deeper sky in another; only the photo's own classes tell them apart.
constexpr std::array<int, 4> kColourModelOutputs = {2, 1, 3, 4};
constexpr int kContextFeatureCount = static_cast<int>(kContextBoxes.size()) * kOutputs +
                                     3 * static_cast<int>(kColourModelOutputs.size());
constexpr int kStackedFeatureCount = kFeatureCount + kContextFeatureCount;

// A context stage's samples: each cell's features, then the previous stage's vote fractions
// averaged over kContextBoxes, then the cell's colour minus each kColourModelOutputs class's.
cv::Mat StackContext(const cv::Mat& samples, const std::vector<int>& votes, cv::Size grid,
                     int trees) {
  const int cells = grid.area();
  CV_DbgAssert(samples.rows == cells && samples.cols == kFeatureCount &&
               votes.size() == static_cast<size_t>(cells) * kOutputs && trees > 0);
  cv::Mat stacked(cells, kStackedFeatureCount, CV_32F);
  samples.copyTo(stacked.colRange(0, kFeatureCount));
  std::array<cv::Mat, kOutputs> integral;
  for (int k = 0; k < kOutputs; ++k) {
    cv::Mat fraction(grid, CV_64F);
    for (int cell = 0; cell < cells; ++cell) {
      fraction.at<double>(cell / grid.width, cell % grid.width) =
          static_cast<double>(votes[static_cast<size_t>(cell) * kOutputs + k]) / trees;
    }
    cv::integral(fraction, integral[k], CV_64F);
  }
  // Vote-weighted mean L, u, v of each modelled class (weights f^2: confident cells count);
  // the cell's own box comes first in the features.
  std::array<std::array<double, 3>, kColourModelOutputs.size()> class_colour{};
  std::array<double, kColourModelOutputs.size()> class_weight{};
  for (int cell = 0; cell < cells; ++cell) {
    const float* f = samples.ptr<float>(cell);
    for (size_t m = 0; m < kColourModelOutputs.size(); ++m) {
      const double fraction =
          static_cast<double>(
              votes[static_cast<size_t>(cell) * kOutputs + kColourModelOutputs[m]]) /
          trees;
      const double w = fraction * fraction;
      class_weight[m] += w;
      for (int c = 0; c < 3; ++c) class_colour[m][c] += w * f[kL + c];
    }
  }
  const float scale = static_cast<float>(std::max(grid.width, grid.height)) / 64.0f;
  auto edge = [scale](float centre, float offset, int limit) {
    if (offset >= kToEdge) return limit;
    if (offset <= -kToEdge) return 0;
    return std::clamp(static_cast<int>(std::lround(centre + offset * scale)), 0, limit);
  };
  for (int gy = 0; gy < grid.height; ++gy) {
    for (int gx = 0; gx < grid.width; ++gx) {
      float* f = stacked.ptr<float>(gy * grid.width + gx) + kFeatureCount;
      const float cx = gx + 0.5f, cy = gy + 0.5f;
      for (const Box& b : kContextBoxes) {
        const int x0 = edge(cx, b.x0, grid.width), x1 = edge(cx, b.x1, grid.width);
        const int y0 = edge(cy, b.y0, grid.height), y1 = edge(cy, b.y1, grid.height);
        if (x1 <= x0 || y1 <= y0) {
          for (int k = 0; k < kOutputs; ++k) *f++ = -1.0f;
          continue;
        }
        const double inv_area = 1.0 / ((x1 - x0) * (y1 - y0));
        for (int k = 0; k < kOutputs; ++k) {
          const cv::Mat& ii = integral[k];
          *f++ = static_cast<float>((ii.at<double>(y1, x1) - ii.at<double>(y0, x1) -
                                     ii.at<double>(y1, x0) + ii.at<double>(y0, x0)) *
                                    inv_area);
        }
      }
      const float* own = samples.ptr<float>(gy * grid.width + gx);
      for (size_t m = 0; m < kColourModelOutputs.size(); ++m) {
        // Fewer than one confident cell's worth: no model ("far from everything").
        const bool modelled = class_weight[m] >= 1.0;
        for (int c = 0; c < 3; ++c) {
          *f++ = modelled ? static_cast<float>(own[kL + c] - class_colour[m][c] / class_weight[m])
                          : 1e4f;
        }
      }
    }
  }
  return stacked;
}

std::array<cv::Mat, kForestLabels.size()> ProbabilitiesFromVotes(const std::vector<int>& votes,
                                                                 cv::Size grid, int trees,
                                                                 double temperature, double floor,
                                                                 double sigma) {
  const int cells = grid.area();
  std::array<cv::Mat, kForestLabels.size()> maps;
  for (cv::Mat& m : maps) m.create(grid, CV_32F);
  std::array<int, kForestLabels.size()> cell_votes;
  std::array<float, kForestLabels.size()> p;
  const int width = grid.width;
  for (int cell = 0; cell < cells; ++cell) {
    std::copy_n(&votes[static_cast<size_t>(cell) * kOutputs], kOutputs, cell_votes.begin());
    Calibrate(cell_votes, trees, temperature, floor, &p);
    for (int k = 0; k < kOutputs; ++k) maps[k].at<float>(cell / width, cell % width) = p[k];
  }
  if (sigma > 0.0) {
    // Neighbouring cells vote together (removes isolated errors). Linear, so the maps still
    // sum to 1.
    for (cv::Mat& m : maps) {
      cv::GaussianBlur(m, m, cv::Size(0, 0), sigma, 0.0, cv::BORDER_REPLICATE);
    }
  }
  return maps;
}

// A forest's votes on the whole grid and its tree count: what the calibration divides by.
struct Votes {
  std::vector<int> counts;
  int trees = 0;
};

Votes ForestGridVotes(const FlatForest& forest, const cv::Mat& samples) {
  return {GridVotes(forest, samples), static_cast<int>(forest.roots.size())};
}

// The samples of the stage after the one that cast `votes` (StackContext): the one step from a
// stage to the next, shared by Segment and the training's out-of-fold folds.
cv::Mat NextStageSamples(const PatchFeatures& features, const Votes& votes) {
  return StackContext(features.samples, votes.counts, features.grid_size, votes.trees);
}

// What Segment calibrates and serves: the first forest's votes, then each context forest's on
// the stage before.
Votes ModelVotes(const FlatForest& forest,
                 std::span<const std::shared_ptr<const FlatForest>> context_forests,
                 const PatchFeatures& features) {
  Votes votes = ForestGridVotes(forest, features.samples);
  for (const std::shared_ptr<const FlatForest>& context_forest : context_forests) {
    votes = ForestGridVotes(*context_forest, NextStageSamples(features, votes));
  }
  return votes;
}

// The ml module's trees flattened into arrays: compact on disk, and a tight loop at run time
// (RTrees::getVotes costs a call per tree and sample).
StatusOr<FlatForest> Flatten(const cv::ml::RTrees& rtrees) {
  FlatForest flat;
  const std::vector<cv::ml::DTrees::Node>& nodes = rtrees.getNodes();
  const std::vector<cv::ml::DTrees::Split>& splits = rtrees.getSplits();
  std::vector<int32_t> new_index(nodes.size(), -1);
  for (int root : rtrees.getRoots()) {
    // Depth-first copy of each tree so siblings sit close together in memory.
    std::vector<int> stack = {root};
    flat.roots.push_back(static_cast<int32_t>(flat.var.size()));
    std::vector<std::pair<int, int>> order;  // old node, new index
    while (!stack.empty()) {
      const int old = stack.back();
      stack.pop_back();
      new_index[old] = static_cast<int32_t>(flat.var.size());
      order.emplace_back(old, new_index[old]);
      flat.var.push_back(-1);
      flat.threshold.push_back(0.0f);
      flat.left.push_back(-1);
      flat.right.push_back(-1);
      const cv::ml::DTrees::Node& node = nodes[old];
      if (node.left >= 0) {
        stack.push_back(node.right);
        stack.push_back(node.left);
      }
    }
    for (const auto& [old, idx] : order) {
      const cv::ml::DTrees::Node& node = nodes[old];
      if (node.left < 0) {
        const int output = OutputOfLabel(static_cast<int>(std::lround(node.value)));
        if (output < 0) return InternalError("forest leaf votes for an unknown class");
        flat.left[idx] = output;
        continue;
      }
      const cv::ml::DTrees::Split& split = splits[node.split];
      // Every feature is declared VAR_ORDERED in the training data, so splits are thresholds.
      flat.var[idx] = split.varIdx;
      flat.threshold[idx] = split.c;
      // OpenCV goes left when value <= c, right otherwise; `inversed` swaps the branches.
      flat.left[idx] = new_index[split.inversed ? node.right : node.left];
      flat.right[idx] = new_index[split.inversed ? node.left : node.right];
    }
  }
  return flat;
}

template <typename T>
cv::Mat AsMat(const std::vector<T>& v) {
  return cv::Mat(v, /*copyData=*/true);
}

// The arrays of the i-th context forest (0-based) are stored as context<i+1>_roots, ...
std::string ContextPrefix(size_t i) { return "context" + std::to_string(i + 1) + "_"; }

struct Calibration {
  double temperature = 1.0;
  double vote_floor = 0.0;
  double smoothing_sigma_cells = 0.0;
};

void WriteForest(cv::FileStorage& fs, const std::string& prefix, const FlatForest& forest) {
  fs << prefix + "roots" << AsMat(forest.roots);
  fs << prefix + "var" << AsMat(forest.var);
  fs << prefix + "threshold" << AsMat(forest.threshold);
  fs << prefix + "left" << AsMat(forest.left);
  fs << prefix + "right" << AsMat(forest.right);
}

Status WriteModel(const std::string& path, const FlatForest& forest,
                  std::span<const FlatForest> context_forests, const PatchFeatureOptions& features,
                  const Calibration& calibration, const PatchTrainingReport& report,
                  uint64_t seed) {
  // Written next to the target and renamed so a crash never leaves half a model in place.
  const std::string tmp = path + ".tmp.yml.gz";
  try {
    cv::FileStorage fs(tmp, cv::FileStorage::WRITE | cv::FileStorage::BASE64);
    if (!fs.isOpened()) return NotFoundError("cannot write model " + tmp);
    fs << "format" << kModelFormat;
    fs << "version" << kModelVersion;
    fs << "feature_version" << kPatchFeatureVersion;
    fs << "feature_count" << kFeatureCount;
    fs << "working_long_side" << features.working_long_side;
    fs << "stride" << features.stride;
    fs << "labels" << std::vector<int>(kForestLabels.begin(), kForestLabels.end());
    fs << "temperature" << calibration.temperature;
    fs << "vote_floor" << calibration.vote_floor;
    fs << "smoothing_sigma_cells" << calibration.smoothing_sigma_cells;
    fs << "trained_from"
       << "LabelMeFacade train.txt (non-commercial/research use only)";
    fs << "train_photos" << report.photos;
    fs << "train_samples" << report.samples;
    fs << "seed" << std::to_string(seed);
    WriteForest(fs, "", forest);
    fs << "context_stages" << static_cast<int>(context_forests.size());
    if (!context_forests.empty()) {
      fs << "context_feature_version" << kContextFeatureVersion;
      fs << "context_feature_count" << kContextFeatureCount;
      fs << "context_folds" << report.context_folds;
      for (size_t i = 0; i < context_forests.size(); ++i) {
        WriteForest(fs, ContextPrefix(i), context_forests[i]);
      }
    }
    fs.release();
  } catch (const cv::Exception& e) {
    return InternalError(std::string("cannot write model: ") + e.what());
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) return InternalError("cannot move model into place at " + path + ": " + ec.message());
  return Status::Ok();
}

template <typename T>
bool ReadVector(const cv::FileNode& node, std::vector<T>* out) {
  cv::Mat m;
  node >> m;
  if (m.empty() || m.cols != 1 || m.type() != cv::DataType<T>::type) return false;
  out->assign(m.ptr<T>(), m.ptr<T>() + m.rows);
  return true;
}

// Reads one forest's arrays and checks that every index stays inside them, so a damaged file
// cannot make Segment read out of bounds; trees are stored depth-first, so children come after
// their parent (no cycles). Returns an empty string or what is wrong.
std::string ReadForest(const cv::FileStorage& fs, const std::string& prefix, int feature_count,
                       FlatForest* forest) {
  if (!ReadVector(fs[prefix + "roots"], &forest->roots) ||
      !ReadVector(fs[prefix + "var"], &forest->var) ||
      !ReadVector(fs[prefix + "threshold"], &forest->threshold) ||
      !ReadVector(fs[prefix + "left"], &forest->left) ||
      !ReadVector(fs[prefix + "right"], &forest->right)) {
    return prefix + "forest arrays missing or of the wrong type";
  }
  const size_t n = forest->var.size();
  if (n == 0 || forest->roots.empty() || forest->threshold.size() != n ||
      forest->left.size() != n || forest->right.size() != n) {
    return prefix + "forest arrays have inconsistent sizes";
  }
  for (int32_t root : forest->roots) {
    if (root < 0 || static_cast<size_t>(root) >= n) return prefix + "tree root out of range";
  }
  for (size_t i = 0; i < n; ++i) {
    if (forest->var[i] < 0) {
      if (forest->left[i] < 0 || forest->left[i] >= static_cast<int32_t>(kForestLabels.size())) {
        return prefix + "leaf votes for an unknown class";
      }
    } else if (forest->var[i] >= feature_count || forest->left[i] <= static_cast<int32_t>(i) ||
               forest->right[i] <= static_cast<int32_t>(i) ||
               static_cast<size_t>(forest->left[i]) >= n ||
               static_cast<size_t>(forest->right[i]) >= n || !std::isfinite(forest->threshold[i])) {
      return prefix + "tree node " + std::to_string(i) + " is malformed";
    }
  }
  return "";
}

// One photo (or its mirror image) of the training set: every cell's features and label, and
// the random cells the forests grow on.
struct TrainingGrid {
  int photo = 0;
  bool augmented = false;  // a mirror image or a crop: the calibration scores the originals only
  PatchFeatures features;
  // context[s - 1]: the context columns stage s sees after the features, built out of fold
  // from stage s - 1's votes (StackContext's last PatchContextFeatureCount() columns; only
  // those are kept: the features would be copied once per stage). Released once the next
  // stage's are built.
  std::vector<cv::Mat> context;
  cv::Mat outputs;           // CV_8U forest output per cell, 255 = unlabelled
  std::vector<int> sampled;  // labelled cells, at most cells_per_photo

  // What stage `stage`'s forest sees for every cell: the features, then its context.
  cv::Mat StageSamples(int stage) const {
    if (stage == 0) return features.samples;
    cv::Mat stacked;
    cv::hconcat(features.samples, context[stage - 1], stacked);
    return stacked;
  }
  // The same for one cell, written into `row` (1 x the stage's column count).
  void CopyStageRow(int stage, int cell, cv::Mat row) const {
    features.samples.row(cell).copyTo(row.colRange(0, kFeatureCount));
    if (stage > 0) context[stage - 1].row(cell).copyTo(row.colRange(kFeatureCount, row.cols));
  }
};

}  // namespace

int PatchFeatureCount() { return kFeatureCount; }
int PatchContextFeatureCount() { return kContextFeatureCount; }

cv::Mat internal::StackContext(const cv::Mat& samples, const std::vector<int>& votes, cv::Size grid,
                               int trees) {
  return citypose::StackContext(samples, votes, grid, trees);
}

std::vector<int> internal::SampleTrainingCells(const cv::Mat& outputs,
                                               const std::vector<int>& order, int cells_per_photo,
                                               int extra_window_cells, int extra_boundary_cells) {
  static const int window_output = OutputOfLabel(static_cast<int>(SegClass::kWindow));
  static const int wall_output = OutputOfLabel(static_cast<int>(SegClass::kFacade));
  static const int sky_output = OutputOfLabel(static_cast<int>(SegClass::kSky));
  static const int ground_output = OutputOfLabel(static_cast<int>(SegClass::kGround));
  const auto output_at = [&](int cell) {
    return outputs.at<uint8_t>(cell / outputs.cols, cell % outputs.cols);
  };
  // 1 on the model's side of eq. 10 (wall, window), 0 on the other (sky, ground), -1 for the
  // classes the map knows nothing of and unlabelled cells.
  const auto side = [&](int output) {
    if (output == wall_output || output == window_output) return 1;
    if (output == sky_output || output == ground_output) return 0;
    return -1;
  };
  const auto on_boundary = [&](int cell) {
    const int x = cell % outputs.cols;
    const int y = cell / outputs.cols;
    const int here = side(output_at(cell));
    if (here < 0) return false;
    constexpr int kDx[4] = {1, -1, 0, 0};
    constexpr int kDy[4] = {0, 0, 1, -1};
    for (int d = 0; d < 4; ++d) {
      const int nx = x + kDx[d];
      const int ny = y + kDy[d];
      if (nx < 0 || ny < 0 || nx >= outputs.cols || ny >= outputs.rows) continue;
      const int there = side(outputs.at<uint8_t>(ny, nx));
      if (there >= 0 && there != here) return true;
    }
    return false;
  };
  std::vector<int> sampled;
  const size_t random_cells = std::min<size_t>(order.size(), std::max(0, cells_per_photo));
  for (size_t k = 0; k < random_cells; ++k) {
    if (output_at(order[k]) != 255) sampled.push_back(order[k]);
  }
  // The rest of the shuffled order, in order: the extra cells are random too.
  std::vector<bool> taken(order.size() - random_cells, false);
  for (size_t k = random_cells; k < order.size() && extra_window_cells > 0; ++k) {
    if (output_at(order[k]) == window_output) {
      sampled.push_back(order[k]);
      taken[k - random_cells] = true;
      --extra_window_cells;
    }
  }
  for (size_t k = random_cells; k < order.size() && extra_boundary_cells > 0; ++k) {
    if (!taken[k - random_cells] && on_boundary(order[k])) {
      sampled.push_back(order[k]);
      --extra_boundary_cells;
    }
  }
  return sampled;
}

bool PatchFeatureOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* message) {
    if (error != nullptr) *error = message;
    return false;
  };
  if (working_long_side < 64 || working_long_side > 4096) {
    return fail("segmenter working_long_side must be in [64, 4096]");
  }
  // Box sums use blocks of half a cell.
  if (stride < 2 || stride > 64 || stride % 2 != 0) {
    return fail("segmenter stride must be even and in [2, 64]");
  }
  return true;
}

bool PatchTrainingOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* message) {
    if (error != nullptr) *error = message;
    return false;
  };
  if (!features.IsValid(error)) return false;
  if (num_trees < 1 || num_trees > 1000) return fail("num_trees must be in [1, 1000]");
  if (max_depth < 1 || max_depth > 30) return fail("max_depth must be in [1, 30]");
  if (min_sample_count < 1) return fail("min_sample_count must be >= 1");
  if (cells_per_photo < 1) return fail("cells_per_photo must be >= 1");
  if (extra_window_cells_per_photo < 0) return fail("extra_window_cells_per_photo must be >= 0");
  if (extra_boundary_cells_per_render < 0) {
    return fail("extra_boundary_cells_per_render must be >= 0");
  }
  if (!(crop_fraction == 0.0 || (crop_fraction >= 0.3 && crop_fraction <= 0.95))) {
    return fail("crop_fraction must be 0 (off) or in [0.3, 0.95]");
  }
  if (!(calibration_fraction > 0.0 && calibration_fraction < 0.9)) {
    return fail("calibration_fraction must be in (0, 0.9)");
  }
  if (context_stages < 0 || context_stages > kMaxContextStages) {
    return fail("context_stages must be in [0, 4]");
  }
  if (context_stages > 0 && (context_folds < 2 || context_folds > 20)) {
    return fail("context_folds must be in [2, 20]");
  }
  return true;
}

bool PatchClassifierOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* message) {
    if (error != nullptr) *error = message;
    return false;
  };
  if (model_path.empty()) return fail("segmenter model_path is empty");
  if (edge_refinement_factor < 0 || edge_refinement_factor > 16) {
    return fail("segmenter edge_refinement_factor must be in [0, 16]");
  }
  if (!(edge_refinement_eps > 0.0 && edge_refinement_eps < 1.0)) {
    return fail("segmenter edge_refinement_eps must be in (0, 1)");
  }
  if (!(sky_colour_power >= 0.0 && sky_colour_power <= 4.0) ||
      !(vegetation_colour_power >= 0.0 && vegetation_colour_power <= 4.0)) {
    return fail("segmenter sky_colour_power and vegetation_colour_power must be in [0, 4]");
  }
  if (!(smoothing_sigma_cells <= 10.0)) {
    return fail("segmenter smoothing_sigma_cells must be <= 10 (negative: the model's)");
  }
  return true;
}

StatusOr<PatchFeatures> ExtractPatchFeatures(const cv::Mat& image,
                                             const PatchFeatureOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) return InvalidArgumentError(error);
  if (Status s = CheckImage(image); !s.ok()) return s;
  try {
    return ComputeFeatures(ToBgr(image), options);
  } catch (const cv::Exception& e) {
    return InternalError(std::string("patch features failed: ") + e.what());
  }
}

StatusOr<PatchTrainingReport> TrainPatchClassifier(
    const std::vector<LabelledPhotoRef>& stems, const PatchTrainingOptions& options,
    const std::string& out_path, const std::function<void(const char*, double)>& progress) {
  std::string error;
  if (!options.IsValid(&error)) return InvalidArgumentError(error);
  if (stems.size() < 2) return InvalidArgumentError("training needs at least two photos");
  if (options.context_stages > 0 && stems.size() < static_cast<size_t>(options.context_folds)) {
    return InvalidArgumentError("the context stage needs at least one photo per fold");
  }
  const auto start = std::chrono::steady_clock::now();
  auto report_progress = [&progress](const char* phase, double fraction) {
    if (progress) progress(phase, fraction);
  };
  std::mt19937_64 rng(options.seed);
  // OpenCV's forest draws its bootstrap samples and split variables from theRNG().
  cv::theRNG().state = options.seed;

  // Calibration photos: a forest grown without them votes on all their cells, and the
  // temperature, floor and smoothing that minimise the held-out log loss of the served maps
  // are kept for the final forest (grown on every photo). The same shuffled order deals the
  // context folds.
  std::vector<int> photo_order(stems.size());
  std::iota(photo_order.begin(), photo_order.end(), 0);
  std::shuffle(photo_order.begin(), photo_order.end(), rng);
  const size_t held = std::max<size_t>(
      1, static_cast<size_t>(std::lround(options.calibration_fraction * stems.size())));
  std::vector<bool> is_held(stems.size(), false);
  std::vector<int> fold(stems.size(), 0);
  for (size_t i = 0; i < stems.size(); ++i) {
    if (i < held) is_held[photo_order[i]] = true;
    if (options.context_stages > 0) {
      fold[photo_order[i]] = static_cast<int>(i) % options.context_folds;
    }
  }

  std::vector<TrainingGrid> grids;
  grids.reserve(stems.size() * (options.crop_fraction > 0.0 ? 4 : 2));
  for (size_t i = 0; i < stems.size(); ++i) {
    StatusOr<LabelledPhoto> photo = ReadLabelledPhoto(stems[i]);
    if (!photo.ok()) return photo.status();
    // Variants 0 and 1: the photo and its mirror image, which is as real as the original
    // (streets have no handedness): twice the data at the cost of one more feature pass.
    // Variants 2 and 3: the same for the centred crop (crop_fraction).
    // Crops are for the real photos, boundary cells for the renders (the options say why).
    const bool real_photo = stems[i].layout == LabelledPhotoRef::Layout::kLabelMeFacade;
    const bool crop = options.crop_fraction > 0.0 && real_photo;
    for (int variant = 0; variant < (crop ? 4 : 2); ++variant) {
      cv::Mat bgr = photo->bgr, labels = photo->labels;
      if (variant >= 2) {
        const int w = std::max(1, static_cast<int>(bgr.cols * options.crop_fraction));
        const int h = std::max(1, static_cast<int>(bgr.rows * options.crop_fraction));
        const cv::Rect box((bgr.cols - w) / 2, (bgr.rows - h) / 2, w, h);
        bgr = bgr(box).clone();
        labels = labels(box).clone();
      }
      if (variant % 2 == 1) {
        // Into new buffers: bgr and labels may share the photo's, which the crop reads next.
        cv::Mat flipped_bgr, flipped_labels;
        cv::flip(bgr, flipped_bgr, 1);
        cv::flip(labels, flipped_labels, 1);
        bgr = flipped_bgr;
        labels = flipped_labels;
      }
      StatusOr<PatchFeatures> features = ExtractPatchFeatures(bgr, options.features);
      if (!features.ok()) return features.status();
      TrainingGrid g;
      g.photo = static_cast<int>(i);
      g.augmented = variant != 0;
      g.outputs.create(features->grid_size, CV_8U);
      // The label at each cell centre: the pixel whose area contains it in the input photo.
      const double sx = static_cast<double>(labels.cols) / features->working_size.width;
      const double sy = static_cast<double>(labels.rows) / features->working_size.height;
      for (int gy = 0; gy < features->grid_size.height; ++gy) {
        for (int gx = 0; gx < features->grid_size.width; ++gx) {
          const int px = std::min(labels.cols - 1,
                                  static_cast<int>(options.features.stride * (gx + 0.5) * sx));
          const int py = std::min(labels.rows - 1,
                                  static_cast<int>(options.features.stride * (gy + 0.5) * sy));
          const int output = OutputOfLabel(labels.at<uint8_t>(py, px));
          g.outputs.at<uint8_t>(gy, gx) = static_cast<uint8_t>(output < 0 ? 255 : output);
        }
      }
      std::vector<int> order(features->grid_size.area());
      std::iota(order.begin(), order.end(), 0);
      std::shuffle(order.begin(), order.end(), rng);
      g.sampled = internal::SampleTrainingCells(
          g.outputs, order, options.cells_per_photo, options.extra_window_cells_per_photo,
          real_photo ? 0 : options.extra_boundary_cells_per_render);
      g.features = std::move(*features);
      grids.push_back(std::move(g));
    }
    report_progress("features", static_cast<double>(i + 1) / stems.size());
  }

  // Grows a forest of one stage on the sampled cells of the grids `use` accepts.
  auto grow = [&](const std::function<bool(const TrainingGrid&)>& use, int stage,
                  const char* phase) -> StatusOr<FlatForest> {
    const int cols = stage > 0 ? kStackedFeatureCount : kFeatureCount;
    int rows = 0;
    for (const TrainingGrid& g : grids) {
      if (use(g)) rows += static_cast<int>(g.sampled.size());
    }
    if (rows == 0) return InternalError("no labelled cells to grow a forest on");
    cv::Mat samples(rows, cols, CV_32F);
    cv::Mat responses(rows, 1, CV_32S);
    int r = 0;
    for (const TrainingGrid& g : grids) {
      if (!use(g)) continue;
      for (int cell : g.sampled) {
        g.CopyStageRow(stage, cell, samples.row(r));
        responses.at<int>(r) = kForestLabels[g.outputs.at<uint8_t>(
            cell / g.features.grid_size.width, cell % g.features.grid_size.width)];
        ++r;
      }
    }
    cv::Mat var_type(cols + 1, 1, CV_8U, cv::Scalar(cv::ml::VAR_ORDERED));
    var_type.at<uint8_t>(cols) = cv::ml::VAR_CATEGORICAL;
    cv::Ptr<cv::ml::TrainData> data =
        cv::ml::TrainData::create(samples, cv::ml::ROW_SAMPLE, responses, cv::noArray(),
                                  cv::noArray(), cv::noArray(), var_type);
    cv::Ptr<cv::ml::RTrees> rtrees = cv::ml::RTrees::create();
    rtrees->setMaxDepth(options.max_depth);
    rtrees->setMinSampleCount(options.min_sample_count);
    rtrees->setCVFolds(0);
    rtrees->setUseSurrogates(false);
    rtrees->setCalculateVarImportance(false);
    rtrees->setActiveVarCount(0);  // sqrt(feature count), the usual forest choice
    rtrees->setTermCriteria(cv::TermCriteria(cv::TermCriteria::MAX_ITER, options.num_trees, 0.0));
    report_progress(phase, 0.0);
    if (!rtrees->train(data)) return InternalError("forest training failed");
    report_progress(phase, 1.0);
    StatusOr<FlatForest> flat = Flatten(*rtrees);
    if (!flat.ok()) return flat;
    // The flattened traversal must vote exactly as OpenCV's own trees do.
    const int checks = std::min(samples.rows, 500);
    cv::Mat reference;
    rtrees->getVotes(samples.rowRange(0, checks), reference, 0);
    for (int c = 0; c < checks; ++c) {
      std::array<int, kForestLabels.size()> votes;
      ForestVotes(*flat, samples.ptr<float>(c), &votes);
      for (int j = 0; j < reference.cols; ++j) {
        const int output = OutputOfLabel(reference.at<int>(0, j));
        if (output < 0 || votes[output] != reference.at<int>(c + 1, j)) {
          return InternalError("flattened forest disagrees with cv::ml::RTrees::getVotes");
        }
      }
    }
    return flat;
  };

  // The calibration of the last stage: a forest grown without the held-out photos, scored on
  // all their cells (the originals, not their mirror images).
  auto calibrate = [&](int stage, PatchTrainingReport* report) -> StatusOr<Calibration> {
    StatusOr<FlatForest> forest = grow([&](const TrainingGrid& g) { return !is_held[g.photo]; },
                                       stage, "forest (calibration)");
    if (!forest.ok()) return forest.status();
    const int trees = static_cast<int>(forest->roots.size());
    // Votes do not depend on the calibration: count them once per held-out photo.
    std::vector<const TrainingGrid*> held_grids;
    std::vector<std::vector<int>> held_votes;
    for (const TrainingGrid& g : grids) {
      if (g.augmented || !is_held[g.photo]) continue;
      held_grids.push_back(&g);
      held_votes.push_back(GridVotes(*forest, g.StageSamples(stage)));
    }
    auto nll = [&](double t, double floor, double sigma) {
      double total = 0.0;
      int64_t n = 0;
      for (size_t i = 0; i < held_grids.size(); ++i) {
        const TrainingGrid& g = *held_grids[i];
        const auto maps =
            ProbabilitiesFromVotes(held_votes[i], g.features.grid_size, trees, t, floor, sigma);
        for (int y = 0; y < g.outputs.rows; ++y) {
          for (int x = 0; x < g.outputs.cols; ++x) {
            const int k = g.outputs.at<uint8_t>(y, x);
            if (k == 255) continue;
            total -= std::log(std::max(1e-6f, maps[k].at<float>(y, x)));
            ++n;
          }
        }
      }
      return total / static_cast<double>(std::max<int64_t>(1, n));
    };
    report->calibration_nll_before = nll(1.0, 1e-3, 0.0);
    Calibration best_calibration;
    double best = std::numeric_limits<double>::infinity();
    int step = 0;
    const std::array<double, 4> sigmas = {0.0, 0.7, 1.0, 1.5};
    const std::array<double, 4> floors = {0.001, 0.01, 0.03, 0.1};
    for (double sigma : sigmas) {
      for (double floor : floors) {
        for (double t = 0.3; t <= 2.5 + 1e-9; t += 0.1) {
          const double v = nll(t, floor, sigma);
          if (v < best) {
            best = v;
            best_calibration = {t, floor, sigma};
          }
        }
        report_progress("calibration", static_cast<double>(++step) /
                                           static_cast<double>(sigmas.size() * floors.size()));
      }
    }
    report->calibration_nll_after = best;
    report->temperature = best_calibration.temperature;
    report->vote_floor = best_calibration.vote_floor;
    report->smoothing_sigma_cells = best_calibration.smoothing_sigma_cells;
    return best_calibration;
  };

  PatchTrainingReport report;
  report.photos = static_cast<int>(stems.size());
  for (const TrainingGrid& g : grids) report.samples += static_cast<int>(g.sampled.size());
  report.context_stages = options.context_stages;
  report.context_folds = options.context_stages > 0 ? options.context_folds : 0;
  const auto all = [](const TrainingGrid&) { return true; };
  try {
    // Every stage but the last feeds the next: its out-of-fold votes (each photo's from a
    // forest grown without its fold) become the next stage's context, and its served forest
    // grows on every photo.
    std::vector<FlatForest> forests;
    for (int stage = 0; stage < options.context_stages; ++stage) {
      for (int k = 0; k < options.context_folds; ++k) {
        StatusOr<FlatForest> fold_forest =
            grow([&](const TrainingGrid& g) { return fold[g.photo] != k; }, stage,
                 "forest (context fold)");
        if (!fold_forest.ok()) return fold_forest.status();
        for (TrainingGrid& g : grids) {
          if (fold[g.photo] != k) continue;
          const cv::Mat next =
              NextStageSamples(g.features, ForestGridVotes(*fold_forest, g.StageSamples(stage)));
          g.context.push_back(next.colRange(kFeatureCount, next.cols).clone());
        }
        report_progress("context folds", static_cast<double>(k + 1) / options.context_folds);
      }
      StatusOr<FlatForest> forest = grow(all, stage, "forest (stage)");
      if (!forest.ok()) return forest.status();
      forests.push_back(std::move(*forest));
      if (stage > 0) {
        for (TrainingGrid& g : grids) g.context[stage - 1].release();
      }
    }
    const int last = options.context_stages;
    StatusOr<Calibration> calibration = calibrate(last, &report);
    if (!calibration.ok()) return calibration.status();
    StatusOr<FlatForest> forest = grow(all, last, "forest (final)");
    if (!forest.ok()) return forest.status();
    forests.push_back(std::move(*forest));
    report.seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (Status s = WriteModel(out_path, forests[0], std::span(forests).subspan(1), options.features,
                              *calibration, report, options.seed);
        !s.ok()) {
      return s;
    }
  } catch (const cv::Exception& e) {
    return InternalError(std::string("forest training failed: ") + e.what());
  }
  return report;
}

StatusOr<std::unique_ptr<PatchClassifierSegmenter>> PatchClassifierSegmenter::Create(
    const PatchClassifierOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) return InvalidArgumentError(error);
  const std::string& path = options.model_path;
  if (!std::filesystem::exists(path)) {
    return NotFoundError("segmenter model " + path +
                         " does not exist (train one with citypose-train-seg)");
  }
  auto fail = [&path](const std::string& why) {
    return DataLossError("segmenter model " + path + " is unusable: " + why);
  };
  std::unique_ptr<PatchClassifierSegmenter> segmenter(new PatchClassifierSegmenter());
  segmenter->options_ = options;
  auto forest = std::make_shared<FlatForest>();
  try {
    cv::FileStorage fs(path, cv::FileStorage::READ);
    if (!fs.isOpened()) return fail("not a readable OpenCV FileStorage file");
    std::string format;
    fs["format"] >> format;
    if (format != kModelFormat) return fail("format is '" + format + "', not " + kModelFormat);
    int version = 0, feature_version = 0, feature_count = 0;
    fs["version"] >> version;
    fs["feature_version"] >> feature_version;
    fs["feature_count"] >> feature_count;
    if (version < 1 || version > kModelVersion) {
      return fail("model version " + std::to_string(version) + ", this build reads 1 to " +
                  std::to_string(kModelVersion));
    }
    if (feature_version != kPatchFeatureVersion || feature_count != kFeatureCount) {
      return fail("trained on feature layout v" + std::to_string(feature_version) + " (" +
                  std::to_string(feature_count) + " features), this build computes v" +
                  std::to_string(kPatchFeatureVersion) + " (" + std::to_string(kFeatureCount) +
                  "); retrain");
    }
    fs["working_long_side"] >> segmenter->features_.working_long_side;
    fs["stride"] >> segmenter->features_.stride;
    if (!segmenter->features_.IsValid(&error)) return fail(error);
    std::vector<int> labels;
    fs["labels"] >> labels;
    if (labels != std::vector<int>(kForestLabels.begin(), kForestLabels.end())) {
      return fail("unexpected class list");
    }
    fs["temperature"] >> segmenter->temperature_;
    fs["vote_floor"] >> segmenter->vote_floor_;
    segmenter->smoothing_sigma_cells_ = options.smoothing_sigma_cells;
    if (segmenter->smoothing_sigma_cells_ < 0.0) {
      fs["smoothing_sigma_cells"] >> segmenter->smoothing_sigma_cells_;
    }
    if (!(segmenter->temperature_ > 0.0 && segmenter->temperature_ < 100.0) ||
        !(segmenter->vote_floor_ >= 0.0 && segmenter->vote_floor_ < 1.0) ||
        !(segmenter->smoothing_sigma_cells_ >= 0.0 && segmenter->smoothing_sigma_cells_ <= 10.0)) {
      return fail("calibration parameters out of range");
    }
    if (std::string why = ReadForest(fs, "", kFeatureCount, forest.get()); !why.empty()) {
      return fail(why);
    }
    int context_stages = 0;
    if (version >= 2) {
      // Required: without it a file holding context forests would serve the first forest's
      // votes with the calibration of the last stage.
      if (!fs["context_stages"].isInt()) return fail("context_stages missing");
      fs["context_stages"] >> context_stages;
    }
    if (context_stages < 0 || context_stages > kMaxContextStages) {
      return fail("context_stages out of range");
    }
    if (!fs[ContextPrefix(context_stages) + "roots"].empty()) {
      return fail("holds more context forests than context_stages says");
    }
    if (context_stages > 0) {
      int context_version = 0, context_count = 0;
      fs["context_feature_version"] >> context_version;
      fs["context_feature_count"] >> context_count;
      if (context_version != kContextFeatureVersion || context_count != kContextFeatureCount) {
        return fail("context stages trained on layout v" + std::to_string(context_version) + " (" +
                    std::to_string(context_count) + " features), this build computes v" +
                    std::to_string(kContextFeatureVersion) + " (" +
                    std::to_string(kContextFeatureCount) + "); retrain");
      }
    }
    for (int i = 0; i < context_stages; ++i) {
      auto context_forest = std::make_shared<FlatForest>();
      if (std::string why =
              ReadForest(fs, ContextPrefix(i), kStackedFeatureCount, context_forest.get());
          !why.empty()) {
        return fail(why);
      }
      segmenter->context_forests_.push_back(std::move(context_forest));
    }
  } catch (const cv::Exception& e) {
    // Truncated or garbled gzip/YAML surfaces as a parse exception.
    return fail(std::string("cannot parse: ") + e.what());
  }
  segmenter->forest_ = std::move(forest);
  return segmenter;
}

void RefineClassByColour(const cv::Mat& bgr_u8, size_t class_index, double power,
                         std::span<cv::Mat> maps) {
  if (!(power > 0.0) || class_index >= maps.size() || bgr_u8.type() != CV_8UC3) return;
  for (const cv::Mat& m : maps) {
    if (m.type() != CV_32FC1 || m.size() != bgr_u8.size()) return;
  }
  constexpr int kLevels = 8;  // per channel: 512 bins for ~10^4 pixels
  constexpr int kBins = kLevels * kLevels * kLevels;
  cv::Mat& target = maps[class_index];
  const int rows = target.rows, cols = target.cols;
  std::vector<double> h_class(kBins, 0.0), h_rest(kBins, 0.0);
  cv::Mat bins(rows, cols, CV_16U);
  double class_mass = 0.0;
  for (int y = 0; y < rows; ++y) {
    const cv::Vec3b* c = bgr_u8.ptr<cv::Vec3b>(y);
    const float* p = target.ptr<float>(y);
    uint16_t* b = bins.ptr<uint16_t>(y);
    for (int x = 0; x < cols; ++x) {
      b[x] = static_cast<uint16_t>((c[x][0] * kLevels / 256) * kLevels * kLevels +
                                   (c[x][1] * kLevels / 256) * kLevels + c[x][2] * kLevels / 256);
      h_class[b[x]] += p[x];
      h_rest[b[x]] += 1.0 - p[x];
      class_mass += p[x];
    }
  }
  const double n = static_cast<double>(rows) * cols;
  if (class_mass < 0.01 * n || class_mass > 0.99 * n) return;  // too little to model either side
  std::vector<float> ratio(kBins);
  for (int k = 0; k < kBins; ++k) {
    const double l_class = (h_class[k] + 0.5) / (class_mass + 0.5 * kBins);
    const double l_rest = (h_rest[k] + 0.5) / (n - class_mass + 0.5 * kBins);
    ratio[k] = static_cast<float>(std::pow(l_class / l_rest, power));
  }
  for (int y = 0; y < rows; ++y) {
    const uint16_t* b = bins.ptr<uint16_t>(y);
    float* pc = target.ptr<float>(y);
    for (int x = 0; x < cols; ++x) {
      const float old_p = pc[x];
      const float r = ratio[b[x]];
      const float new_p = old_p * r / (old_p * r + (1.0f - old_p));
      const float scale = old_p < 1.0f ? (1.0f - new_p) / (1.0f - old_p) : 0.0f;
      pc[x] = new_p;
      for (size_t m = 0; m < maps.size(); ++m) {
        if (m != class_index) maps[m].ptr<float>(y)[x] *= scale;
      }
    }
  }
}

StatusOr<SegmentationResult> PatchClassifierSegmenter::Segment(const cv::Mat& bgr) const {
  if (Status s = CheckImage(bgr); !s.ok()) return s;
  try {
    const PatchFeatures features = ComputeFeatures(ToBgr(bgr), features_);
    SegmentationResult result;
    result.input_size = bgr.size();
    result.working_size = features.grid_size;
    const Votes votes = ModelVotes(*forest_, context_forests_, features);
    auto maps = ProbabilitiesFromVotes(votes.counts, features.grid_size, votes.trees, temperature_,
                                       vote_floor_, smoothing_sigma_cells_);
    const int factor = options_.edge_refinement_factor;
    // The photo at the served maps' size: the guided filter's guide and the colour steps' pixels.
    const cv::Size served =
        factor > 0 ? cv::Size(features.grid_size.width * factor, features.grid_size.height * factor)
                   : features.grid_size;
    cv::Mat colours;
    cv::resize(features.working_bgr, colours, served, 0, 0, cv::INTER_AREA);
    if (factor > 0) {
      SnapProbabilitiesToEdges(colours, factor, options_.edge_refinement_eps, maps);
      result.working_size = served;
    }
    // Forest outputs 2 and 3: sky, vegetation (a power of 0 is a no-op).
    RefineClassByColour(colours, 2, options_.sky_colour_power, maps);
    RefineClassByColour(colours, 3, options_.vegetation_colour_power, maps);
    const cv::Size map_size = maps[0].size();
    // Outputs: other, wall, sky, vegetation, ground, window. Façade = wall + window.
    result.probabilities[0] = maps[0];
    result.probabilities[1] = maps[1] + maps[5];
    result.probabilities[2] = maps[2];
    result.probabilities[3] = cv::Mat::zeros(map_size, CV_32F);
    result.probabilities[4] = maps[3];
    result.probabilities[5] = maps[4];
    result.window_probability = maps[5];
    result.labels = ArgmaxLabels(result.probabilities, result.window_probability);
    return result;
  } catch (const cv::Exception& e) {
    return InternalError(std::string("patch segmenter failed: ") + e.what());
  }
}

}  // namespace citypose
