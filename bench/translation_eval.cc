// citypose-eval-translation: the translation stage (issue 6) on citypose-synth scenes.
//
//   citypose-eval-translation --map nyc-lower-east-side.osm.pbf --scenes /tmp/scenes [--count N]
//                             [--segmenter MODEL] [--heading-offset-deg D]
//
// p(façade) comes from each scene's label image (0.9 façade / 0.1 elsewhere), so this measures
// the geometry of §3.2 (columns, eq. 9, eq. 10, refinement) without a classifier. Two runs per
// scene: the translation stage alone with the true rotation, and the whole estimator
// (Localize: orientation stage, then translation). Prints position error tables against the
// sensor baseline, the confidence's calibration and per-stage timings.
//
// --heading-offset-deg D gives the "true rotation" run the true rotation turned by +D degrees of
// heading on every other scene and -D on the rest: how much of the translation stage survives
// the orientation stage's heading errors (the refinement may turn the yaw by
// max_yaw_change_deg). The whole-estimator run is unchanged.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "core/base/allocator.h"
#include "core/estimate/localizer.h"
#include "core/estimate/pose_scorer.h"
#include "core/estimate/segmenter_probability.h"
#include "core/estimate/translation.h"
#include "core/estimate/upright_rectification.h"
#include "core/geo/rotation.h"
#include "core/map/city_map.h"
#include "core/map/in_memory_tile_source.h"
#include "core/map/osm_import.h"

namespace citypose {
namespace {

struct Row {
  std::string name;
  double sensor_m = 0;
  double truth_rot_m = 0;  // translation stage, true rotation, most likely position
  double truth_rot_conf = 0;
  bool truth_rot_localized = false;
  double full_m = 0;       // Localize() answer (sensor position when unsure)
  double full_best_m = 0;  // Localize()'s most likely position, even when unsure
  double full_rot_deg = 0;
  double sensor_rot_deg = 0;
  bool full_localized = false;
  double full_conf = 0;
  double l_truth = 0, l_est = 0, margin = 0, deficit = 0, agreement = 0, hyps = 0, cols = 0;
  // L(truth) - L(est) over the upright rows above the horizon only (the skyline and the walls'
  // upper parts); the rest of L(truth) - L(est) is the wall feet and the ground.
  double l_above_diff = 0;
};

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const double k = q * (v.size() - 1);
  const size_t i = static_cast<size_t>(k);
  return i + 1 < v.size() ? v[i] + (k - i) * (v[i + 1] - v[i]) : v[i];
}

void ErrorRow(const char* label, const std::vector<double>& e) {
  const auto share = [&](double t) {
    return 100.0 * std::count_if(e.begin(), e.end(), [t](double x) { return x < t; }) /
           std::max<size_t>(1, e.size());
  };
  std::printf("| %-46s | %5.1f%% | %5.1f%% | %5.1f%% | %7.2f |\n", label, share(1), share(2),
              share(4), Quantile(e, 0.5));
}

// Thread CPU time: wall time on a shared, loaded machine measures the neighbours' compiles.
double ThreadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

int Run(int argc, char** argv) {
  std::string map_path, scenes, segmenter_model;
  int count = 1000;
  double heading_offset_deg = 0.0;
  for (int i = 1; i + 1 < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--map")
      map_path = argv[i + 1];
    else if (a == "--scenes")
      scenes = argv[i + 1];
    else if (a == "--count")
      count = std::atoi(argv[i + 1]);
    else if (a == "--segmenter")
      segmenter_model = argv[i + 1];
    else if (a == "--heading-offset-deg") {
      char* end = nullptr;
      heading_offset_deg = std::strtod(argv[i + 1], &end);
      if (end == argv[i + 1] || *end != '\0') heading_offset_deg = std::nan("");
    }
  }
  if (map_path.empty() || scenes.empty() || !std::isfinite(heading_offset_deg) ||
      std::abs(heading_offset_deg) > 45.0) {
    std::fprintf(stderr,
                 "usage: %s --map FILE.osm.pbf --scenes DIR [--count N] [--segmenter MODEL]\n"
                 "       [--heading-offset-deg D (|D| <= 45)]\n"
                 "(the confidence is fitted by citypose-fit-confidence on citypose-eval's "
                 "eval.csv)\n",
                 argv[0]);
    return 2;
  }
  // --segmenter MODEL: p(façade) from that model's segmenter (patch classifier, or the CNN for
  // an .onnx file) instead of the label image.
  std::shared_ptr<const Segmenter> segmenter;
  if (!segmenter_model.empty()) {
    StatusOr<std::shared_ptr<const Segmenter>> created =
        CreateSegmenterForTranslation(segmenter_model);
    if (!created.ok()) {
      std::fprintf(stderr, "%s\n", created.status().ToString().c_str());
      return 1;
    }
    segmenter = std::move(created).value();
  }
  StatusOr<ImportResult> imported = ImportOsmFile(map_path, ImportOptions{});
  if (!imported.ok()) {
    std::fprintf(stderr, "%s\n", imported.status().ToString().c_str());
    return 1;
  }
  StatusOr<std::shared_ptr<InMemoryTileSource>> source =
      InMemoryTileSource::Create(std::move(imported->buildings));
  if (!source.ok()) return 1;
  StatusOr<CityMap> city = CityMap::Create(*source);
  if (!city.ok()) return 1;

  std::vector<std::filesystem::path> files;
  for (const auto& entry : std::filesystem::directory_iterator(scenes)) {
    if (entry.path().extension() == ".json") files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  if (static_cast<int>(files.size()) > count) files.resize(count);

  std::vector<Row> rows;
  std::map<std::string, std::vector<double>> stage_ms;
  std::vector<double> total_ms, translation_ms, total_cpu_ms, translation_cpu_ms;
  for (size_t scene_index = 0; scene_index < files.size(); ++scene_index) {
    const std::filesystem::path& file = files[scene_index];
    nlohmann::json j;
    std::ifstream(file) >> j;
    const auto& req = j["request"];
    const auto& sensor = req["sensor"];
    const auto& truth = j["truth"];
    const std::string stem = file.stem().string();
    const cv::Mat image = cv::imread((file.parent_path() / (stem + ".jpg")).string());
    const cv::Mat label =
        cv::imread((file.parent_path() / (stem + "_label.png")).string(), cv::IMREAD_UNCHANGED);
    if (image.empty() || label.empty()) continue;
    LocalizeQuery query;
    query.image = image;
    query.camera.width = image.cols;
    query.camera.height = image.rows;
    query.camera.fx = req["intrinsics"]["fx"];
    query.camera.fy = req["intrinsics"]["fy"];
    query.camera.cx = req["intrinsics"]["cx"];
    query.camera.cy = req["intrinsics"]["cy"];
    query.sensor.position = {sensor["latitude"], sensor["longitude"]};
    query.sensor.height_above_ground_m = sensor["heightAboveGroundM"];
    query.sensor.world_from_cam = WorldFromCamFromHeadingPitchRoll(
        {sensor["orientation"]["headingDeg"], sensor["orientation"]["pitchDeg"],
         sensor["orientation"]["rollDeg"]});
    const LatLon truth_ll{truth["latitude"], truth["longitude"]};
    const Eigen::Matrix3d truth_r = WorldFromCamFromHeadingPitchRoll(
        {truth["orientation"]["headingDeg"], truth["orientation"]["pitchDeg"],
         truth["orientation"]["rollDeg"]});
    // The true-rotation run's input: the truth, turned by the heading offset (alternate signs).
    const double offset_deg = scene_index % 2 == 0 ? heading_offset_deg : -heading_offset_deg;
    const Eigen::Matrix3d input_r =
        heading_offset_deg == 0.0
            ? truth_r
            : WorldFromCamFromHeadingPitchRoll(
                  {static_cast<double>(truth["orientation"]["headingDeg"]) + offset_deg,
                   truth["orientation"]["pitchDeg"], truth["orientation"]["rollDeg"]});
    LocalizerOptions options;
    // The real wiring (provider and that segmenter's confidence calibration); the true-rotation
    // run below uses the same translation options and the same provider.
    if (segmenter != nullptr) UseSegmenter(segmenter, &options);
    FacadeProbabilityMap prob = FacadeProbabilityFromLabels(label);
    if (segmenter != nullptr) {
      StatusOr<FacadeProbabilityMap> from_segmenter = options.facade_probability(image);
      if (!from_segmenter.ok()) {
        std::fprintf(stderr, "%s: %s\n", stem.c_str(), from_segmenter.status().ToString().c_str());
        continue;
      }
      prob = std::move(from_segmenter).value();
    }

    Row row;
    row.name = stem;
    row.sensor_m = GeodesicDistanceM(query.sensor.position, truth_ll);
    row.sensor_rot_deg = RotationAngleBetweenDeg(query.sensor.world_from_cam, truth_r);
    StatusOr<LocalMap> local =
        city->QueryNeighbourhood(query.sensor.position, options.translation.map_radius_m);
    if (!local.ok()) continue;
    const Eigen::Vector3d truth_enu = local->frame.EnuFromWgs84(truth_ll);
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = ThreadCpuMs();
    StatusOr<TranslationEstimate> est =
        EstimateTranslation(image, prob, query.camera, input_r, query.sensor.height_above_ground_m,
                            Eigen::Vector2d::Zero(), *local, options.translation);
    translation_ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    translation_cpu_ms.push_back(ThreadCpuMs() - c0);
    if (!est.ok()) {
      std::fprintf(stderr, "%s: %s\n", stem.c_str(), est.status().ToString().c_str());
      continue;
    }
    row.truth_rot_m = (est->position - truth_enu.head<2>()).norm();
    {
      // Search or model failure? eq. 10 at the truth vs at the answer (true rotation).
      StatusOr<UprightView> view = MakeUprightView(query.camera, truth_r);
      if (view.ok()) {
        const cv::Mat up = WarpToUpright(prob.facade, *view, cv::INTER_LINEAR, true);
        StatusOr<PoseScorer> scorer =
            PoseScorer::Create(up, UprightValidMask(prob.facade.size(), *view), view->camera, 1.6,
                               options.translation.scorer);
        PoseScorerOptions above_only = options.translation.scorer;
        above_only.below_horizon_weight = 0.0;
        StatusOr<PoseScorer> above = PoseScorer::Create(
            up, UprightValidMask(prob.facade.size(), *view), view->camera, 1.6, above_only);
        if (scorer.ok() && above.ok()) {
          row.l_truth = scorer->Score(local->index, truth_enu.head<2>(), view->heading_rad);
          row.l_est = est->log_likelihood;
          // The answer's pose as the stage scored it: its yaw, and its residual tilt as a row
          // shift and slope (PoseScorer::Score).
          const double fy = view->camera.fy;
          row.l_above_diff =
              above->Score(local->index, truth_enu.head<2>(), view->heading_rad) -
              above->Score(local->index, est->position,
                           view->heading_rad + DegToRad(offset_deg) + est->yaw_correction_rad, 1,
                           fy * std::tan(est->pitch_correction_rad), -est->roll_correction_rad);
        }
      }
      row.margin = est->margin_per_column;
      row.deficit = est->deficit_per_column;
      row.agreement = est->edge_agreement;
      row.hyps = est->counters["translationHypotheses"];
      row.cols = est->counters["candidateColumns"];
    }
    row.truth_rot_conf = est->confidence;
    row.truth_rot_localized = est->localized;

    if (segmenter == nullptr) {
      options.facade_probability = [&prob](const cv::Mat&) -> StatusOr<FacadeProbabilityMap> {
        return prob;
      };
    }
    const double c1 = ThreadCpuMs();
    StatusOr<LocalizeResult> result = Localize(query, *city, options);
    total_cpu_ms.push_back(ThreadCpuMs() - c1);
    if (!result.ok()) {
      std::fprintf(stderr, "%s: %s\n", stem.c_str(), result.status().ToString().c_str());
      continue;
    }
    row.full_m = GeodesicDistanceM(result->position, truth_ll);
    row.full_rot_deg = RotationAngleBetweenDeg(result->world_from_cam, truth_r);
    row.full_localized = result->status == LocalizeStatus::kLocalized;
    row.full_conf = result->confidence;
    double total = 0;
    for (const auto& [stage, ms] : result->timings_ms) {
      stage_ms[stage].push_back(ms);
      total += ms;
    }
    total_ms.push_back(total);
    std::printf(
        "%s sensor %5.1f m %4.1f deg | true-R: %6.2f m conf %.2f margin %.3f deficit %.3f agree "
        "%.2f "
        "L(truth)-L(est) "
        "%.0f (above the horizon %.0f) cols %.0f hyps %.0f | full: %6.2f m %5.2f deg %s conf "
        "%.2f\n",
        stem.c_str(), row.sensor_m, row.sensor_rot_deg, row.truth_rot_m, row.truth_rot_conf,
        row.margin, row.deficit, row.agreement, row.l_truth - row.l_est, row.l_above_diff, row.cols,
        row.hyps, row.full_m, row.full_rot_deg, row.full_localized ? "LOC" : "ORI", row.full_conf);
    std::fflush(stdout);
    rows.push_back(row);
  }
  std::vector<double> sensor, tr_best, tr_final, full, rot_s, rot_f;
  int worse = 0, tr_worse = 0;
  for (const Row& r : rows) {
    sensor.push_back(r.sensor_m);
    tr_best.push_back(r.truth_rot_m);
    tr_final.push_back(r.truth_rot_localized ? r.truth_rot_m : r.sensor_m);
    full.push_back(r.full_m);
    rot_s.push_back(r.sensor_rot_deg);
    rot_f.push_back(r.full_rot_deg);
    if (r.full_m > r.sensor_m) ++worse;
    if (r.truth_rot_localized && r.truth_rot_m > r.sensor_m) ++tr_worse;
  }
  std::printf("\n%zu scenes\n\n", rows.size());
  if (heading_offset_deg != 0.0) {
    std::printf("the \"true rotation\" rows: heading turned by +-%.2f deg (alternate scenes)\n\n",
                heading_offset_deg);
  }
  std::printf(
      "| position error                                 |  < 1 m |  < 2 m |  < 4 m | median  |\n");
  std::printf(
      "|------------------------------------------------|--------|--------|--------|---------|\n");
  ErrorRow("sensor (baseline)", sensor);
  ErrorRow("true rotation, most likely position", tr_best);
  ErrorRow("true rotation, sensor kept when unsure", tr_final);
  ErrorRow("Localize() (estimated rotation), answer", full);
  std::printf(
      "| paper (32 real images)                         |  59.4%% |  68.8%% |  87.5%% |    -    "
      "|\n");
  std::printf("\nworse than the sensor: Localize %d of %zu; true-rotation confident answers %d\n",
              worse, rows.size(), tr_worse);
  std::printf("rotation error median: sensor %.2f deg, Localize %.2f deg\n", Quantile(rot_s, 0.5),
              Quantile(rot_f, 0.5));
  // Why the true-rotation most likely position is off: the search missed a better-scoring truth
  // (L(truth) - L(est) above the tolerance), or eq. 10 itself scores the answer at least as well
  // as the truth (with label images: the photo does not determine the position under the
  // model, e.g. one wall filling the frame; with a classifier: also its errors). The second
  // kind bounds what any maximiser of eq. 10 can reach on these scenes.
  constexpr double kSearchToleranceNats = 50.0;
  std::printf(
      "\n| true rotation, most likely off by | scenes | search missed the truth | eq. 10 prefers "
      "the answer |\n|---|---|---|---|\n");
  for (double threshold : {1.0, 4.0}) {
    int n = 0, search = 0, model = 0;
    for (const Row& r : rows) {
      if (!(r.truth_rot_m >= threshold)) continue;
      ++n;
      if (r.l_truth - r.l_est > kSearchToleranceNats) {
        ++search;
      } else {
        ++model;
      }
    }
    std::printf("| >= %.0f m | %d | %d | %d |\n", threshold, n, search, model);
  }
  // Where eq. 10 loses the truth: above the horizon (skyline, upper walls) or below it (wall
  // feet and ground: in one Lower East Side miss looked at, the classifier took a near wall's
  // grey lower part for the pavement, and the rows below the horizon preferred the answer by
  // 27 800 nats while those above preferred the truth by 7 600).
  {
    std::vector<double> above, below;
    int above_prefers_truth = 0, below_prefers_truth = 0;
    for (const Row& r : rows) {
      if (!(r.truth_rot_m >= 1.0) || r.l_truth - r.l_est > kSearchToleranceNats) continue;
      above.push_back(r.l_above_diff);
      below.push_back(r.l_truth - r.l_est - r.l_above_diff);
      above_prefers_truth += above.back() > 0.0;
      below_prefers_truth += below.back() > 0.0;
    }
    std::printf(
        "\n| eq. 10 prefers an answer >= 1 m off | scenes | rows above the horizon prefer the "
        "truth | rows below it prefer the truth | median L(truth) - L(est), above / below (nats) "
        "|\n|---|---|---|---|---|\n| true rotation | %zu | %d | %d | %.0f / %.0f |\n",
        above.size(), above_prefers_truth, below_prefers_truth, Quantile(above, 0.5),
        Quantile(below, 0.5));
  }
  {
    int reachable = 0;
    for (const Row& r : rows) {
      reachable += r.truth_rot_m < 4.0 || r.l_truth - r.l_est > kSearchToleranceNats;
    }
    std::printf(
        "an exact maximiser of eq. 10 at the true rotation: at most %.1f%% within 4 m "
        "(search tolerance %.0f nats)\n",
        rows.empty() ? 0.0 : 100.0 * reachable / rows.size(), kSearchToleranceNats);
  }
  // Confidence calibration (true rotation run).
  std::printf("\n| confidence | scenes | error < 1 m | error < 2 m |\n|---|---|---|---|\n");
  for (double lo : {0.0, 0.25, 0.5, 0.75, 0.9}) {
    const double hi = lo == 0.9 ? 1.01 : (lo == 0.75 ? 0.9 : lo + 0.25);
    int n = 0, n1 = 0, n2 = 0;
    for (const Row& r : rows) {
      if (r.truth_rot_conf < lo || r.truth_rot_conf >= hi) continue;
      ++n;
      n1 += r.truth_rot_m < 1;
      n2 += r.truth_rot_m < 2;
    }
    std::printf("| [%.2f, %.2f) | %d | %d | %d |\n", lo, std::min(hi, 1.0), n, n1, n2);
  }
  std::printf("\n| stage | median ms | p95 ms |\n|---|---|---|\n");
  for (const auto& [stage, v] : stage_ms) {
    std::printf("| %s | %.1f | %.1f |\n", stage.c_str(), Quantile(v, 0.5), Quantile(v, 0.95));
  }
  std::printf("| Localize total | %.1f | %.1f |\n", Quantile(total_ms, 0.5),
              Quantile(total_ms, 0.95));
  std::printf("| translation stage alone (true R) | %.1f | %.1f |\n", Quantile(translation_ms, 0.5),
              Quantile(translation_ms, 0.95));
  std::printf("| Localize total, thread CPU time | %.1f | %.1f |\n", Quantile(total_cpu_ms, 0.5),
              Quantile(total_cpu_ms, 0.95));
  std::printf("| translation stage alone, thread CPU time | %.1f | %.1f |\n",
              Quantile(translation_cpu_ms, 0.5), Quantile(translation_cpu_ms, 0.95));
  return 0;
}

}  // namespace
}  // namespace citypose

int main(int argc, char** argv) {
  citypose::KeepLargeBuffersInHeap();
  return citypose::Run(argc, argv);
}
