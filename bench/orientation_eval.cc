// citypose-eval-orientation: the orientation stage (paper §3.1) on the York Urban Database.
// Prints, per configuration (detector, working scale, image size, façade map), the vertical
// direction error, the full rotation error and per-substage timings, as the tables of issue 4.
//
//   citypose-eval-orientation [--yud DIR] [--trials N] [--seed S] [--quick] [option overrides]
//
// The sensor starts from the truth with N(0, 3 deg) pitch/roll errors and a heading error
// uniform in [-30, 30] deg (seeded). Timings are wall times on one thread.

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <opencv2/core/utility.hpp>
#include <string>
#include <vector>

#include "bench/yud_orientation.h"
#include "core/base/allocator.h"

namespace citypose {
namespace {

struct Config {
  std::string label;
  LineDetector detector = LineDetector::kLsd;
  double working_scale = 1.0;  // 0: LineSegmentOptions{} as is
  double resize = 1.0;
  bool labelled = false;
  yud::FacadeMap map = yud::FacadeMap::kManhattan;
};

double LoadAverage() {
  double load[3] = {0.0, 0.0, 0.0};
  return getloadavg(load, 3) < 0 ? -1.0 : load[0];
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5))];
}

const char* MapName(yud::FacadeMap map) {
  switch (map) {
    case yud::FacadeMap::kNone:
      return "none";
    case yud::FacadeMap::kManhattan:
      return "manhattan";
    case yud::FacadeMap::kBox:
      return "box-raycast";
  }
  return "?";
}

int Main(int argc, char** argv) {
  std::string dir = yud::DefaultDir();
  int trials = 3;
  uint32_t seed = 20150607;
  bool quick = false;
  bool dump = false;
  bool area_resize = false;
  std::string only;
  OrientationOptions orientation;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto number = [&](double* out) {
      *out = std::atof(argv[++i]);
      return true;
    };
    if (arg == "--vertical-sigma" && i + 1 < argc) {
      number(&orientation.vertical.sigma_deg);
    } else if (arg == "--yaw-sigma" && i + 1 < argc) {
      number(&orientation.yaw.sigma_deg);
    } else if (arg == "--candidate-angle" && i + 1 < argc) {
      number(&orientation.vertical.candidate_angle_deg);
    } else if (arg == "--min-length" && i + 1 < argc) {
      number(&orientation.vertical.min_length_px);
      orientation.yaw.min_length_px = orientation.vertical.min_length_px;
    } else if (arg == "--no-manhattan") {
      orientation.manhattan_without_facades = false;
    } else if (arg == "--no-joint") {
      orientation.joint_refinement = false;
    } else if (arg == "--vertical-weight-power" && i + 1 < argc) {
      number(&orientation.vertical.refine_weight_power);
    } else if (arg == "--vertical-max-candidates" && i + 1 < argc) {
      orientation.vertical.max_candidates = std::atoi(argv[++i]);
    } else if (arg == "--vertical-top-only") {
      orientation.vertical.refine_on_all_candidates = false;
    } else if (arg == "--yaw-min-tilt" && i + 1 < argc) {
      number(&orientation.yaw.min_plane_tilt_deg);
    } else if (arg == "--yaw-weight-power" && i + 1 < argc) {
      number(&orientation.yaw.score_weight_power);
    } else if (arg == "--yaw-drop-below-horizon") {
      orientation.yaw.drop_below_horizon = true;
    } else if (arg == "--no-reselect") {
      orientation.joint_reselect = false;
    } else if (arg == "--joint-peaks" && i + 1 < argc) {
      double v = 0;
      number(&v);
      orientation.joint_peaks = static_cast<int>(v);
    } else if (arg == "--max-joint-change" && i + 1 < argc) {
      number(&orientation.max_joint_change_deg);
    } else if (arg == "--joint-group-prior" && i + 1 < argc) {
      number(&orientation.joint_group_prior_lines);
    } else if (arg == "--joint-cauchy" && i + 1 < argc) {
      orientation.joint_loss = OrientationOptions::JointLoss::kCauchy;
      number(&orientation.joint_loss_scale_deg);
    } else if (arg == "--joint-huber" && i + 1 < argc) {
      orientation.joint_loss = OrientationOptions::JointLoss::kHuber;
      number(&orientation.joint_loss_scale_deg);
    } else if (arg == "--joint-normalise-groups") {
      orientation.joint_normalise_groups = true;
    } else if (arg == "--area-resize") {
      area_resize = true;
    } else if (arg == "--joint-lines") {
      orientation.joint_method = OrientationOptions::JointMethod::kLineLeastSquares;
    } else if (arg == "--joint-weight-power" && i + 1 < argc) {
      number(&orientation.joint_line_weight_power);
    } else if (arg == "--keep-below-horizon") {
      orientation.vertical.drop_below_horizon = false;
      orientation.yaw.drop_below_horizon = false;
    } else if (arg == "--yud" && i + 1 < argc) {
      dir = argv[++i];
    } else if (arg == "--trials" && i + 1 < argc) {
      trials = std::atoi(argv[++i]);
    } else if (arg == "--seed" && i + 1 < argc) {
      seed = static_cast<uint32_t>(std::strtoul(argv[++i], nullptr, 10));
    } else if (arg == "--quick") {
      quick = true;
    } else if (arg == "--only" && i + 1 < argc) {
      only = argv[++i];
    } else if (arg == "--dump") {
      dump = true;
    } else {
      std::fprintf(
          stderr,
          "usage: %s [--yud DIR] [--trials N] [--seed S] [--quick] [--vertical-sigma D] "
          "[--yaw-sigma D] [--candidate-angle D] [--min-length PX] "
          "[--keep-below-horizon] [--no-joint] [--no-manhattan] [--joint-lines] "
          "[--joint-weight-power P] "
          "[--vertical-weight-power P] [--vertical-top-only] [--yaw-weight-power P] "
          "[--yaw-min-tilt D] "
          "[--yaw-drop-below-horizon] [--no-reselect] [--joint-peaks N] "
          "[--max-joint-change D] [--joint-group-prior N] [--joint-cauchy D] [--joint-huber D] "
          "[--joint-normalise-groups] [--area-resize] "
          "[--only KEY] [--dump]\n"
          "  --only KEY: run the configurations whose key ('LSD 0.625 1024x768 "
          "manhattan') contains KEY\n"
          "  --dump: per-sample diagnostics after each row, worst rotation first\n",
          argv[0]);
      return 2;
    }
  }
  if (trials < 1) trials = 1;
  // One core, as the goal is stated: OpenCV would otherwise parallelise resize / colour code.
  cv::setNumThreads(1);
  std::string error;
  if (!orientation.IsValid(&error)) {
    std::fprintf(stderr, "invalid options: %s\n", error.c_str());
    return 2;
  }
  StatusOr<std::vector<yud::Photo>> photos = yud::Load(dir);
  if (!photos.ok()) {
    std::fprintf(stderr, "%s\n", photos.status().ToString().c_str());
    return photos.status().code() == StatusCode::kNotFound ? 77 : 1;
  }
  const int w = photos->front().camera.width;
  const int h = photos->front().camera.height;

  std::vector<Config> configs;
  const double up = 1024.0 / w;  // 640x480 -> 1024x768
  configs.push_back({"labelled segments", LineDetector::kLsd, 1.0, 1.0, true});
  configs.push_back({"LSD", LineDetector::kLsd, 1.0, 1.0, false});
  configs.push_back({"FLD", LineDetector::kFastLineDetector, 1.0, 1.0, false});
  configs.push_back({"default", LineDetector::kLsd, 0.0, 1.0, false});
  if (!quick) {
    configs.push_back({"LSD", LineDetector::kLsd, 1.0, up, false});
    configs.push_back({"LSD", LineDetector::kLsd, 0.625, up, false});
    configs.push_back({"LSD", LineDetector::kLsd, 0.5625, up, false});
    configs.push_back({"LSD", LineDetector::kLsd, 0.5, up, false});
    configs.push_back({"FLD", LineDetector::kFastLineDetector, 1.0, up, false});
    configs.push_back({"FLD", LineDetector::kFastLineDetector, 0.625, up, false});
    configs.push_back({"default", LineDetector::kLsd, 0.0, up, false});
  }
  const size_t plain = configs.size();
  for (size_t i = 0; i < plain; ++i) {  // the same with a ray-cast façade map, and without map
    Config c = configs[i];
    c.map = yud::FacadeMap::kBox;
    configs.push_back(c);
    c.map = yud::FacadeMap::kNone;
    configs.push_back(c);
  }

  std::printf(
      "York Urban DB, %zu photos x %d sensor draws (seed %u): pitch/roll N(0, 3 deg), "
      "heading U(-30, 30) deg\n",
      photos->size(), trials, seed);
  std::printf(
      "Errors in degrees; vertical = angle between estimated and true up; rotation = "
      "angle of R_est^T R_true. Times: thread CPU ms with OpenCV on one thread, medians (p95 "
      "of the total); load average %.1f while measuring. 'default' = LineSegmentOptions{}.\n\n",
      LoadAverage());
  std::printf(
      "| %-17s | %-5s | %-9s | %-11s | vert med | <1   | <2   | rot med | <1   | <2   "
      "| found v/y       | lines | vert | yaw  | total | p95   |\n",
      "segments", "scale", "image", "map");
  std::printf(
      "|-------------------|-------|-----------|-------------|----------|------|------|-"
      "--------|------|------|-----------------|-------|------|------|-------|-------|\n");
  for (const Config& c : configs) {
    const std::string image = std::to_string(static_cast<int>(std::lround(w * c.resize))) + "x" +
                              std::to_string(static_cast<int>(std::lround(h * c.resize)));
    char scale[16];
    const LineSegmentOptions defaults;
    const double longer = std::max(w, h) * c.resize;
    double effective_scale =
        c.working_scale > 0.0
            ? c.working_scale
            : std::min(defaults.working_scale, defaults.max_working_side_px / longer);
    if (c.working_scale <= 0.0 && defaults.min_working_side_px > 0 &&
        longer * effective_scale < defaults.min_working_side_px) {
      effective_scale = defaults.min_working_side_px / longer;
    }
    std::snprintf(scale, sizeof(scale), "%.3g", effective_scale);
    const std::string key =
        c.label + " " + (c.labelled ? "-" : scale) + " " + image + " " + MapName(c.map);
    if (!only.empty() && key.find(only) == std::string::npos) continue;
    yud::RunOptions options;
    options.orientation = orientation;
    if (c.working_scale > 0.0) {  // otherwise the defaults, whatever they are
      options.lines.detector = c.detector;
      options.lines.working_scale = c.working_scale;
      options.lines.max_working_side_px = 1 << 16;
      options.lines.min_working_side_px = 0;
    }
    if (area_resize) options.lines.lsd_subsampling = false;
    options.labelled_segments = c.labelled;
    options.resize = c.resize;
    options.map = c.map;
    options.trials = trials;
    options.seed = seed;
    const std::vector<yud::Sample> samples = yud::Run(*photos, options);
    std::vector<double> vertical, rotation, lines, vert_ms, yaw_ms, total;
    int found_v = 0;
    int found_y = 0;
    for (const yud::Sample& s : samples) {
      vertical.push_back(s.vertical_error_deg);
      rotation.push_back(s.rotation_error_deg);
      lines.push_back(s.lines_ms);
      vert_ms.push_back(s.vertical_ms);
      yaw_ms.push_back(s.yaw_ms);
      total.push_back(s.lines_ms + s.vertical_ms + s.yaw_ms);
      found_v += s.vertical_found;
      found_y += s.yaw_found;
    }
    char found[32];
    std::snprintf(found, sizeof(found), "%d/%d of %zu", found_v, found_y, samples.size());
    std::printf(
        "| %-17s | %-5s | %-9s | %-11s | %8.3f | %3.0f%% | %3.0f%% | %7.3f | %3.0f%% | "
        "%3.0f%% | %-15s | %5.1f | %4.1f | %4.1f | %5.1f | %5.1f |\n",
        c.label.c_str(), c.labelled ? "-" : scale, image.c_str(), MapName(c.map),
        yud::Median(vertical), 100 * yud::ShareBelow(vertical, 1.0),
        100 * yud::ShareBelow(vertical, 2.0), yud::Median(rotation),
        100 * yud::ShareBelow(rotation, 1.0), 100 * yud::ShareBelow(rotation, 2.0), found,
        c.labelled ? 0.0 : yud::Median(lines), yud::Median(vert_ms), yud::Median(yaw_ms),
        yud::Median(total), Percentile(total, 0.95));
    if (dump) {
      std::vector<const yud::Sample*> order;
      for (const yud::Sample& s : samples) order.push_back(&s);
      std::sort(order.begin(), order.end(), [](const yud::Sample* a, const yud::Sample* b) {
        return a->rotation_error_deg > b->rotation_error_deg;
      });
      std::printf("  %-10s %7s %7s %7s %7s %6s %6s %6s %6s %5s %6s %6s\n", "photo", "rot", "2stage",
                  "vert", "vstage", "v cand", "v inl", "h cand", "h inl", "joint", "change",
                  "sensor");
      for (const yud::Sample* s : order) {
        std::printf("  %-10s %7.3f %7.3f %7.3f %7.3f %6d %6d %6d %6d %5d %6.2f %6.2f\n",
                    s->name.c_str(), s->rotation_error_deg, s->two_stage_rotation_error_deg,
                    s->vertical_error_deg, s->vertical_stage_error_deg, s->vertical_candidates,
                    s->vertical_inliers, s->yaw_candidates, s->yaw_inliers, s->jointly_refined,
                    s->joint_change_deg, s->sensor_rotation_error_deg);
      }
    }
    std::fflush(stdout);
  }
  std::printf(
      "\nGoals (issue 4): vertical median < 0.5, > 95%% < 2; rotation median < 1, "
      "> 90%% < 2; orientation stage < 25 ms at 1024x768. Paper: 50%% < 1, 84.4%% < 2.\n");
  return 0;
}

}  // namespace
}  // namespace citypose

int main(int argc, char** argv) {
  citypose::KeepLargeBuffersInHeap();
  return citypose::Main(argc, argv);
}
