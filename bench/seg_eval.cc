// citypose-eval-seg: scores the segmenters on the LabelMeFacade val split (never used for
// training) and prints tables: per-class IoU and pixel accuracy per backend, façade-vs-rest IoU
// of p(façade) > 0.5 (the decision eq. 10 effectively makes), median time per 1024x768 photo on
// one core, a reliability table of p(façade) (eq. 10 uses log p, so calibration matters), and
// the sky errors by their distance from the labelled sky boundary (how much of the sky IoU's gap
// lies within a few pixels of hand-drawn polygon edges, and how much is whole regions).
//
//   citypose-eval-seg [--data DIR] [--model FILE] [--enet-model FILE] [--cnn-model FILE]
//                     [--backends patch,cnn,enet]
//                     [--limit N] [--enet-limit N] [--timing-runs N] [--per-photo CSV]
//
// --per-photo writes one row per photo and backend (IoU of façade, sky, vegetation, ground,
// pixel accuracy, windows merged into façade, and the false and missed sky shares), to find the
// photos a change helps or breaks.

#include <algorithm>
#include <array>
#include <boost/program_options.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "core/base/allocator.h"
#include "core/estimate/segmenter_probability.h"
#include "core/vision/cnn_segmenter.h"
#include "core/vision/enet_segmenter.h"
#include "core/vision/patch_classifier_segmenter.h"
#include "core/vision/segmentation_data.h"

namespace po = boost::program_options;

namespace citypose {
namespace {

constexpr int kBins = 10;
// Upper edges of the distance bands (pixels) of the sky error table; the last band is open.
constexpr std::array<double, 5> kSkyBandEdges = {2.0, 4.0, 8.0, 16.0, 32.0};
constexpr int kSkyBands = static_cast<int>(kSkyBandEdges.size()) + 1;

struct Evaluation {
  std::string name;
  int photos = 0;
  SegmentationConfusion confusion;
  int64_t facade_tp = 0, facade_fp = 0, facade_fn = 0;  // p(façade) > 0.5 vs truth 1|6
  // The window mask the translation stage is served (FacadeProbabilityFromSegmentation) vs 6.
  int64_t window_tp = 0, window_fp = 0, window_fn = 0;
  std::array<int64_t, kBins> bin_count{};
  std::array<double, kBins> bin_p_sum{};
  std::array<int64_t, kBins> bin_facade{};
  std::vector<double> times_ms;      // wall clock at 1024x768
  std::vector<double> cpu_times_ms;  // process CPU time: what one free core would take
  std::string working;
  // Sky errors by their distance (label pixels) from the labelled sky boundary: a trimap
  // analysis. LabelMeFacade's polygons are hand-drawn, so errors along the boundary are partly
  // the labels'; errors far from it are whole regions taken for the wrong class.
  std::array<int64_t, kSkyBands> false_sky_by_band{};
  std::array<int64_t, kSkyBands> missed_sky_by_band{};
  int64_t sky_tp = 0;
};

// Per pixel of a label image (CV_32F): the distance to the nearest pixel on the other side of
// its sky boundary. Depends on the labels only, so it is computed once per photo, not per
// backend.
cv::Mat SkyBoundaryDistance(const cv::Mat& truth) {
  const cv::Mat truth_sky = truth == static_cast<uint8_t>(SegClass::kSky);
  cv::Mat inside, outside;
  cv::distanceTransform(truth_sky, inside, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  cv::distanceTransform(~truth_sky, outside, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  outside.copyTo(inside, ~truth_sky);
  return inside;
}

// Returns the photo's own confusion, which `eval` also accumulates. `sky_distance` is
// SkyBoundaryDistance(truth).
SegmentationConfusion Score(const SegmentationResult& result, const cv::Mat& truth,
                            const cv::Mat& sky_distance, Evaluation* eval) {
  const cv::Mat labels = result.LabelsAt(truth.size());
  StatusOr<FacadeProbabilityMap> served = FacadeProbabilityFromSegmentation(result, truth.size());
  if (served.ok() && !served->window_mask.empty()) {
    const cv::Mat is_window = truth == 6;
    const cv::Mat said_window = served->window_mask != 0;
    eval->window_tp += cv::countNonZero(is_window & said_window);
    eval->window_fp += cv::countNonZero(~is_window & said_window);
    eval->window_fn += cv::countNonZero(is_window & ~said_window);
  }
  {
    const uint8_t sky = static_cast<uint8_t>(SegClass::kSky);
    const cv::Mat truth_sky = truth == sky;
    const cv::Mat said_sky = labels == sky;
    for (int y = 0; y < truth.rows; ++y) {
      const uint8_t* t = truth_sky.ptr<uint8_t>(y);
      const uint8_t* l = said_sky.ptr<uint8_t>(y);
      const float* dist = sky_distance.ptr<float>(y);
      for (int x = 0; x < truth.cols; ++x) {
        if ((t[x] != 0) == (l[x] != 0)) {
          eval->sky_tp += t[x] != 0;
          continue;
        }
        const double d = dist[x];
        const int band =
            static_cast<int>(std::lower_bound(kSkyBandEdges.begin(), kSkyBandEdges.end(), d) -
                             kSkyBandEdges.begin());
        ++(t[x] != 0 ? eval->missed_sky_by_band : eval->false_sky_by_band)[band];
      }
    }
  }
  SegmentationConfusion photo;
  photo.Add(truth, labels);
  eval->confusion.Merge(photo);
  const cv::Mat p = result.ProbabilityAt(SegClass::kFacade, truth.size());
  for (int y = 0; y < truth.rows; ++y) {
    const uint8_t* t = truth.ptr<uint8_t>(y);
    const float* pf = p.ptr<float>(y);
    for (int x = 0; x < truth.cols; ++x) {
      const bool is_facade = t[x] == 1 || t[x] == 6;
      const bool said_facade = pf[x] > 0.5f;
      eval->facade_tp += is_facade && said_facade;
      eval->facade_fp += !is_facade && said_facade;
      eval->facade_fn += is_facade && !said_facade;
      const int bin = std::clamp(static_cast<int>(pf[x] * kBins), 0, kBins - 1);
      ++eval->bin_count[bin];
      eval->bin_p_sum[bin] += pf[x];
      eval->bin_facade[bin] += is_facade;
    }
  }
  return photo;
}

std::string Fmt(double v) {
  if (std::isnan(v)) return "   n/a";
  char buf[16];
  std::snprintf(buf, sizeof(buf), "%6.3f", v);
  return buf;
}

double ProcessCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

double Median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace
}  // namespace citypose

int main(int argc, char** argv) {
  citypose::KeepLargeBuffersInHeap();
  using namespace citypose;
  std::string data_dir =
      std::string(CITYPOSE_SOURCE_DIR) + "/../shared/data/segmentation/labelmefacade";
  std::string model = std::string(CITYPOSE_SOURCE_DIR) + "/" + kDefaultPatchModelRelativePath;
  std::string enet_model =
      std::string(CITYPOSE_SOURCE_DIR) + "/../shared/data/models/enet-cityscapes/enet-model.net";
  std::string cnn_model = std::string(CITYPOSE_SOURCE_DIR) + "/" + kDefaultCnnModelRelativePath;
  std::string backends = "patch,enet";
  std::string scenes_dir, per_photo_path;
  int limit = 0, enet_limit = 0, timing_runs = 20;
  double smoothing = PatchClassifierOptions{}.smoothing_sigma_cells;
  int refine = PatchClassifierOptions{}.edge_refinement_factor;
  double refine_eps = PatchClassifierOptions{}.edge_refinement_eps;
  double sky_power = PatchClassifierOptions{}.sky_colour_power;
  double vegetation_power = PatchClassifierOptions{}.vegetation_colour_power;
  po::options_description desc("citypose-eval-seg: segmenters on the LabelMeFacade val split");
  desc.add_options()("help,h", "this help")("data", po::value(&data_dir),
                                            "LabelMeFacade directory")("model", po::value(&model),
                                                                       "patch segmenter model")(
      "enet-model", po::value(&enet_model), "ENet Torch7 model")("cnn-model", po::value(&cnn_model),
                                                                 "CNN segmenter ONNX model")(
      "backends", po::value(&backends), "comma-separated: patch, cnn, enet")(
      "limit", po::value(&limit), "score only the first N val photos (0 = all 400)")(
      "enet-limit", po::value(&enet_limit),
      "score ENet on only the first N of those (it takes about 1 s a photo; 0 = same as --limit)")(
      "smoothing", po::value(&smoothing), "patch segmenter smoothing sigma (cells; <0: model's)")(
      "refine", po::value(&refine), "patch segmenter edge refinement factor (0 = off)")(
      "refine-eps", po::value(&refine_eps), "patch segmenter guided filter eps")(
      "sky-power", po::value(&sky_power), "patch segmenter sky colour step power (0 = off)")(
      "vegetation-power", po::value(&vegetation_power),
      "patch segmenter vegetation colour step power (0 = off)")(
      "timing-runs", po::value(&timing_runs), "timed runs per backend at 1024x768")(
      "per-photo", po::value(&per_photo_path),
      "also write per-photo IoUs to this CSV (photo, backend, pixels, facade, sky, vegetation, "
      "ground, "
      "acc, and the shares of its pixels falsely called sky and of sky missed)")(
      "scenes", po::value(&scenes_dir),
      "score on the labelled scenes of this citypose-synth directory instead of LabelMeFacade val "
      "(the classifier on the renderer's domain)");
  po::variables_map vm;
  try {
    po::store(po::parse_command_line(argc, argv, desc), vm);
    if (vm.count("help") != 0) {
      std::cout << desc << "\n";
      return 0;
    }
    po::notify(vm);
  } catch (const po::error& e) {
    std::cerr << "citypose-eval-seg: " << e.what() << "\n";
    return 2;
  }
  // One core, as the timing goal says; also keeps this benchmark off the other engineers' CPUs.
  cv::setNumThreads(1);

  StatusOr<std::vector<std::string>> stems = scenes_dir.empty()
                                                 ? ReadSegmentationSplit(data_dir, "val.txt")
                                                 : ListLabelledScenes(scenes_dir);
  const LabelledPhotoRef::Layout layout = scenes_dir.empty()
                                              ? LabelledPhotoRef::Layout::kLabelMeFacade
                                              : LabelledPhotoRef::Layout::kScene;
  if (!scenes_dir.empty()) data_dir = scenes_dir;
  if (!stems.ok()) {
    std::cerr << "citypose-eval-seg: " << stems.status().ToString() << "\n";
    return 1;
  }
  if (limit > 0 && static_cast<size_t>(limit) < stems->size()) stems->resize(limit);

  std::vector<std::unique_ptr<Segmenter>> segmenters;
  std::vector<int> photo_limits;
  std::stringstream list(backends);
  for (std::string b; std::getline(list, b, ',');) {
    StatusOr<std::unique_ptr<Segmenter>> created = InternalError("no backend");
    int photo_limit = static_cast<int>(stems->size());
    if (b == "patch") {
      PatchClassifierOptions options;
      options.model_path = model;
      options.smoothing_sigma_cells = smoothing;
      options.edge_refinement_factor = refine;
      options.edge_refinement_eps = refine_eps;
      options.sky_colour_power = sky_power;
      options.vegetation_colour_power = vegetation_power;
      created = AsSegmenter(PatchClassifierSegmenter::Create(options));
    } else if (b == "cnn") {
      CnnSegmenterOptions options;
      options.model_path = cnn_model;
      created = AsSegmenter(CnnSegmenter::Create(options));
    } else if (b == "enet") {
      EnetOptions options;
      options.model_path = enet_model;
      created = AsSegmenter(EnetSegmenter::Create(options));
      if (!created.ok()) {  // the peer lives in ../shared: skipped, not fatal, when absent
        std::cerr << "citypose-eval-seg: skipping enet: " << created.status().ToString() << "\n";
        continue;
      }
      if (enet_limit > 0) photo_limit = std::min(enet_limit, photo_limit);
    } else {
      std::cerr << "citypose-eval-seg: unknown backend '" << b << "'\n";
      return 2;
    }
    if (!created.ok()) {
      std::cerr << "citypose-eval-seg: " << created.status().ToString() << "\n";
      return 1;
    }
    segmenters.push_back(std::move(created).value());
    photo_limits.push_back(photo_limit);
  }

  std::ofstream per_photo;
  if (!per_photo_path.empty()) {
    per_photo.open(per_photo_path);
    if (!per_photo) {
      std::cerr << "citypose-eval-seg: cannot write " << per_photo_path << "\n";
      return 1;
    }
    per_photo << "photo,backend,pixels,facade,sky,vegetation,ground,acc,false_sky,missed_sky\n";
  }
  std::vector<Evaluation> evals(segmenters.size());
  cv::Mat timing_photo;
  for (size_t i = 0; i < stems->size(); ++i) {
    StatusOr<LabelledPhoto> photo = ReadLabelledPhoto({layout, data_dir, (*stems)[i]});
    if (!photo.ok()) {
      std::cerr << "citypose-eval-seg: " << photo.status().ToString() << "\n";
      return 1;
    }
    const cv::Mat sky_distance = SkyBoundaryDistance(photo->labels);
    if (timing_photo.empty())
      cv::resize(photo->bgr, timing_photo, {1024, 768}, 0, 0, cv::INTER_LINEAR);
    for (size_t s = 0; s < segmenters.size(); ++s) {
      if (static_cast<int>(i) >= photo_limits[s]) continue;
      StatusOr<SegmentationResult> result = segmenters[s]->Segment(photo->bgr);
      if (!result.ok()) {
        std::cerr << "citypose-eval-seg: " << segmenters[s]->name() << " on " << (*stems)[i] << ": "
                  << result.status().ToString() << "\n";
        return 1;
      }
      const SegmentationConfusion c = Score(*result, photo->labels, sky_distance, &evals[s]);
      if (per_photo.is_open()) {
        per_photo << (*stems)[i] << ',' << segmenters[s]->name() << ',' << c.total();
        for (SegClass k :
             {SegClass::kFacade, SegClass::kSky, SegClass::kVegetation, SegClass::kGround}) {
          per_photo << ',' << c.MergedIoU(static_cast<int>(k));
        }
        // Shares of the photo's pixels called sky but not sky, and sky but called otherwise:
        // sky errors are whole regions, so the photos that hold them matter.
        const int sky = static_cast<int>(SegClass::kSky);
        int64_t false_sky = 0, missed_sky = 0;
        for (int t = 0; t < kNumSegLabelIds; ++t) {
          if (t == sky) continue;
          false_sky += c.count(t, sky);
          missed_sky += c.count(sky, t);
        }
        const double n = static_cast<double>(std::max<int64_t>(1, c.total()));
        per_photo << ',' << c.MergedPixelAccuracy() << ',' << false_sky / n << ',' << missed_sky / n
                  << '\n';
      }
      ++evals[s].photos;
    }
    if ((i + 1) % 20 == 0 || i + 1 == stems->size()) {
      std::fprintf(stderr, "scored %zu / %zu\n", i + 1, stems->size());
    }
  }
  for (size_t s = 0; s < segmenters.size(); ++s) {
    Evaluation& e = evals[s];
    e.name = segmenters[s]->name();
    // ENet takes about a second a run: a few runs give its median well enough.
    const int runs = e.name == "enet" ? std::min(timing_runs, 3) : timing_runs;
    for (int r = 0; r < runs + 1; ++r) {
      const auto start = std::chrono::steady_clock::now();
      const double cpu_start = ProcessCpuMs();
      StatusOr<SegmentationResult> result = segmenters[s]->Segment(timing_photo);
      const double cpu_ms = ProcessCpuMs() - cpu_start;
      const double ms =
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
              .count();
      if (!result.ok()) return 1;
      if (r > 0) {  // the first run warms caches and allocators
        e.times_ms.push_back(ms);
        e.cpu_times_ms.push_back(cpu_ms);
      }
      e.working = std::to_string(result->working_size.width) + "x" +
                  std::to_string(result->working_size.height);
    }
  }

  std::printf("%s (%s), OpenCV threads: 1\n",
              scenes_dir.empty() ? "LabelMeFacade val split" : "rendered scenes", data_dir.c_str());
  std::printf(
      "IoU per class (window merged into facade except in 'window'); acc = pixel accuracy\n\n");
  std::printf("%-8s %6s %6s %6s %6s %6s %6s %6s %6s %7s %8s %8s %8s %8s %8s\n", "backend", "photos",
              "facade", "sky", "roof", "veg", "ground", "other", "window", "acc", "acc(+w)",
              "f>0.5", "wall ms", "cpu ms", "working");
  for (const Evaluation& e : evals) {
    const SegmentationConfusion& c = e.confusion;
    const double facade_iou =
        static_cast<double>(e.facade_tp) /
        static_cast<double>(std::max<int64_t>(1, e.facade_tp + e.facade_fp + e.facade_fn));
    std::printf("%-8s %6d %s %s %s %s %s %s %s %7.3f %8.3f %8.3f %8.1f %8.1f %8s\n", e.name.c_str(),
                e.photos, Fmt(c.MergedIoU(1)).c_str(), Fmt(c.MergedIoU(2)).c_str(),
                Fmt(c.MergedIoU(3)).c_str(), Fmt(c.MergedIoU(4)).c_str(),
                Fmt(c.MergedIoU(5)).c_str(), Fmt(c.MergedIoU(0)).c_str(), Fmt(c.IoU(6)).c_str(),
                c.MergedPixelAccuracy(), c.PixelAccuracy(), facade_iou, Median(e.times_ms),
                Median(e.cpu_times_ms), e.working.c_str());
  }
  std::printf(
      "\n'acc' merges window into facade (the paper's classes); 'acc(+w)' scores all 7 ids.\n");
  std::printf("'f>0.5' = IoU of p(facade) > 0.5 against facade+window (façade-vs-rest).\n");
  for (const Evaluation& e : evals) {
    const int64_t d = e.window_tp + e.window_fp + e.window_fn;
    std::printf("served window mask (translation stage's rule), %s: IoU %s\n", e.name.c_str(),
                d == 0 ? "n/a" : Fmt(static_cast<double>(e.window_tp) / d).c_str());
  }
  std::printf("roof is n/a: LabelMeFacade has no roof class.\n");
  std::printf(
      "wall/cpu ms: median Segment() on a 1024x768 photo, one thread (cpu = process\n"
      "CPU time, i.e. without waiting for other processes on a shared machine).\n");

  for (const Evaluation& e : evals) {
    std::printf("\nConfusion, %s: row = truth, fraction of its pixels per predicted id\n",
                e.name.c_str());
    std::printf("%-11s", "truth\\pred");
    for (int p = 0; p < kNumSegLabelIds; ++p) {
      std::printf(" %7.7s", SegClassName(static_cast<SegClass>(p)));
    }
    std::printf("\n");
    for (int t = 0; t < kNumSegLabelIds; ++t) {
      int64_t row = 0;
      for (int p = 0; p < kNumSegLabelIds; ++p) row += e.confusion.count(t, p);
      if (row == 0) continue;
      std::printf("%-11s", SegClassName(static_cast<SegClass>(t)));
      for (int p = 0; p < kNumSegLabelIds; ++p) {
        std::printf(" %7.3f",
                    static_cast<double>(e.confusion.count(t, p)) / static_cast<double>(row));
      }
      std::printf("\n");
    }
  }
  for (const Evaluation& e : evals) {
    int64_t errors = 0;
    for (int b = 0; b < kSkyBands; ++b) errors += e.false_sky_by_band[b] + e.missed_sky_by_band[b];
    std::printf(
        "\nSky errors by distance from the labelled sky boundary, %s (label pixels; the IoU\n"
        "column counts the errors up to that distance as right: how much of the gap lies on\n"
        "the boundary, where hand-drawn polygons are not exact either)\n",
        e.name.c_str());
    std::printf("%-12s %12s %12s %10s %12s\n", "distance px", "false sky", "missed sky",
                "of errors", "sky IoU");
    std::printf("%-12s %12s %12s %10s %12.3f\n", "(plain IoU)", "", "", "",
                errors + e.sky_tp > 0
                    ? static_cast<double>(e.sky_tp) / static_cast<double>(e.sky_tp + errors)
                    : std::nan(""));
    int64_t forgiven = 0;
    for (int b = 0; b < kSkyBands; ++b) {
      const int64_t band = e.false_sky_by_band[b] + e.missed_sky_by_band[b];
      char label[24];
      if (b < static_cast<int>(kSkyBandEdges.size())) {
        std::snprintf(label, sizeof(label), "<= %.0f", kSkyBandEdges[b]);
      } else {
        std::snprintf(label, sizeof(label), "> %.0f", kSkyBandEdges.back());
      }
      // The IoU with the errors of this band and the nearer ones forgiven.
      forgiven += band;
      const double tp = static_cast<double>(e.sky_tp);
      const double rest = static_cast<double>(errors - forgiven);
      std::printf(
          "%-12s %12lld %12lld %9.1f %% %12.3f\n", label,
          static_cast<long long>(e.false_sky_by_band[b]),
          static_cast<long long>(e.missed_sky_by_band[b]),
          errors == 0 ? 0.0 : 100.0 * static_cast<double>(band) / static_cast<double>(errors),
          tp + rest > 0.0 ? tp / (tp + rest) : std::nan(""));
    }
  }
  for (const Evaluation& e : evals) {
    std::printf("\nReliability of p(facade), %s (all val pixels of %d photos)\n", e.name.c_str(),
                e.photos);
    std::printf("%-11s %12s %10s %10s\n", "p bin", "pixels", "mean p", "facade");
    double ece = 0.0;
    int64_t total = 0;
    for (int b = 0; b < kBins; ++b) total += e.bin_count[b];
    for (int b = 0; b < kBins; ++b) {
      if (e.bin_count[b] == 0) continue;
      const double mean_p = e.bin_p_sum[b] / static_cast<double>(e.bin_count[b]);
      const double freq =
          static_cast<double>(e.bin_facade[b]) / static_cast<double>(e.bin_count[b]);
      ece += std::abs(mean_p - freq) * static_cast<double>(e.bin_count[b]) /
             static_cast<double>(std::max<int64_t>(1, total));
      std::printf("[%.1f, %.1f%c %12lld %10.3f %10.3f\n", b / 10.0, (b + 1) / 10.0,
                  b == kBins - 1 ? ']' : ')', static_cast<long long>(e.bin_count[b]), mean_p, freq);
    }
    std::printf("expected calibration error %.3f\n", ece);
  }
  return 0;
}
