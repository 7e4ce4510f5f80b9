#pragma once

// The York Urban Database orientation evaluation of issue 4, shared by the evaluation command
// (bench/orientation_eval.cc) and the regression test (core/estimate/orientation_yud_test.cc)
// so the test checks exactly what the table prints. Header-only: it needs JSON and JPEG
// decoding, which the core library does not link.
//
// Per photo the ground truth gives the camera-frame Manhattan directions (index 1 vertical).
// The true rotation maps the vertical to world up and the first horizontal direction to a world
// axis, then a random true heading is applied (the façades rotate with it). The sensor rotation
// is the truth with seeded pitch/roll errors (N(0, sigma)) and a heading error uniform in
// [-max, max]. Façades are perpendicular to the two horizontal directions:
//   - kManhattan: every segment may lie on any of the four façade orientations; the map-free
//     solver (SolveYaw) must pick the assignment by consensus;
//   - kNone: no façades: the vertical stage, then (OrientationOptions::manhattan_without_facades)
//     the vertical refined on the horizontal lines' own Manhattan frame; heading the sensor's;
//   - kBox: a square "street box" around the camera whose walls face it, assigned by 2D ray
//     casts through the segments (EstimateYawFromFacades), as with a real map.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/estimate/orientation.h"
#include "core/geo/rotation.h"

namespace citypose::yud {

struct Photo {
  std::string name;
  cv::Mat grey;  // decoded once: the evaluation times line detection, not JPEG decoding
  PinholeCamera camera;
  Eigen::Vector3d up_in_cam;  // ground-truth vertical, pointing up (y < 0 in OpenCV axes)
  Eigen::Vector3d h0_in_cam;  // ground-truth horizontal directions
  Eigen::Vector3d h2_in_cam;
  std::vector<LineSegment> labelled;  // hand-labelled segments (all three directions)
};

inline std::string DefaultDir() {
#ifdef CITYPOSE_SHARED_DATA_DIR
  return std::string(CITYPOSE_SHARED_DATA_DIR) + "/yud";
#else
  return "../shared/data/yud";
#endif
}

// NotFound when the directory is absent (callers skip), DataLoss for a damaged file.
inline StatusOr<std::vector<Photo>> Load(const std::string& dir) {
  namespace fs = std::filesystem;
  if (!fs::exists(fs::path(dir) / "index.json")) {
    return NotFoundError("York Urban DB not found at " + dir + " (index.json missing)");
  }
  std::vector<Photo> photos;
  try {
    std::ifstream index_file(fs::path(dir) / "index.json");
    const nlohmann::json index = nlohmann::json::parse(index_file);
    for (const auto& name_json : index.at("names")) {
      Photo p;
      p.name = name_json.get<std::string>();
      std::ifstream gt_file(fs::path(dir) / "gt" / (p.name + ".json"));
      const nlohmann::json gt = nlohmann::json::parse(gt_file);
      const cv::Mat image = cv::imread((fs::path(dir) / gt.at("image").get<std::string>()).string(),
                                       cv::IMREAD_GRAYSCALE);
      if (image.empty()) return DataLossError("cannot decode the image of " + p.name);
      p.grey = image;
      const auto& k = gt.at("K");
      p.camera.width = gt.at("width").get<int>();
      p.camera.height = gt.at("height").get<int>();
      p.camera.fx = k[0][0].get<double>();
      p.camera.fy = k[1][1].get<double>();
      p.camera.cx = k[0][2].get<double>();
      p.camera.cy = k[1][2].get<double>();
      const auto& vd = gt.at("vanishingDirections");
      auto vec = [&vd](int i) {
        return Eigen::Vector3d(vd[i][0].get<double>(), vd[i][1].get<double>(),
                               vd[i][2].get<double>())
            .normalized();
      };
      p.h0_in_cam = vec(0);
      p.up_in_cam = vec(1);
      if (p.up_in_cam.y() > 0.0) p.up_in_cam = -p.up_in_cam;  // up is image-up (y down)
      p.h2_in_cam = vec(2);
      for (const auto& s : gt.at("segments")) {
        LineSegment seg;
        seg.a = {s[0].get<double>(), s[1].get<double>()};
        seg.b = {s[2].get<double>(), s[3].get<double>()};
        p.labelled.push_back(seg);
      }
      photos.push_back(std::move(p));
    }
  } catch (const std::exception& e) {  // nlohmann and OpenCV throw; stop it here
    return DataLossError(std::string("York Urban DB: ") + e.what());
  }
  return photos;
}

enum class FacadeMap { kNone, kManhattan, kBox };

struct RunOptions {
  LineSegmentOptions lines;
  OrientationOptions orientation;
  FacadeMap map = FacadeMap::kManhattan;
  bool labelled_segments = false;  // use the hand-labelled segments instead of the detector
  double resize = 1.0;             // resize photos (and K) first, e.g. 1.6 for 1024x768
  double tilt_sigma_deg = 3.0;
  double max_heading_error_deg = 30.0;
  int trials = 1;  // sensor perturbations per photo
  uint32_t seed = 20150607;
};

struct Sample {
  std::string name;
  bool vertical_found = false;
  bool yaw_found = false;
  double vertical_error_deg = 0.0;  // angle between the estimated and true up
  double rotation_error_deg = 0.0;  // angle of R_est^T R_true
  double sensor_rotation_error_deg = 0.0;
  // Thread CPU times, ms.
  double lines_ms = 0.0;
  double vertical_ms = 0.0;
  double yaw_ms = 0.0;  // with the joint refinement
  int segments = 0;
  // Diagnostics for the failure analysis (citypose-eval-orientation --dump).
  int vertical_candidates = 0;
  int vertical_inliers = 0;
  int yaw_candidates = 0;
  int yaw_inliers = 0;
  double vertical_stage_error_deg = 0.0;      // the vertical after R_v alone
  double two_stage_rotation_error_deg = 0.0;  // R_h R_v before the joint refinement
  bool jointly_refined = false;
  double joint_change_deg = 0.0;
};

// The true world_from_cam: up -> +z, h0 -> a world axis, then the true heading (about +z).
inline Eigen::Matrix3d TrueWorldFromCam(const Photo& p, double heading_rad) {
  const Eigen::Vector3d x = (p.h0_in_cam - p.h0_in_cam.dot(p.up_in_cam) * p.up_in_cam).normalized();
  const Eigen::Vector3d y = p.up_in_cam.cross(x);
  Eigen::Matrix3d world_from_cam;
  world_from_cam.row(0) = x.transpose();
  world_from_cam.row(1) = y.transpose();
  world_from_cam.row(2) = p.up_in_cam.transpose();
  return RotationZ(heading_rad) * world_from_cam;
}

// This thread's CPU time, ms: on a shared machine wall time measures the neighbours' load, CPU
// time what one core spends on the stage.
inline double ThreadCpuMs() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}

inline std::vector<Sample> Run(const std::vector<Photo>& photos, const RunOptions& options) {
  using Clock = double;
  auto ms_since = [](Clock t) { return ThreadCpuMs() - t; };
  std::vector<Sample> samples;
  std::mt19937 rng(options.seed);
  std::normal_distribution<double> tilt(0.0, options.tilt_sigma_deg);
  std::uniform_real_distribution<double> heading_error(-options.max_heading_error_deg,
                                                       options.max_heading_error_deg);
  std::uniform_real_distribution<double> true_heading(0.0, 360.0);
  for (const Photo& p : photos) {
    cv::Mat grey = p.grey;
    PinholeCamera camera = p.camera;
    std::vector<LineSegment> labelled = p.labelled;
    if (options.resize != 1.0) {
      camera = p.camera.Scaled(options.resize);
      cv::resize(p.grey, grey, cv::Size(camera.width, camera.height), 0, 0, cv::INTER_LINEAR);
      for (LineSegment& s : labelled) {
        s.a = (s.a.array() + 0.5) * options.resize - 0.5;
        s.b = (s.b.array() + 0.5) * options.resize - 0.5;
      }
    }
    for (int trial = 0; trial < options.trials; ++trial) {
      Sample sample;
      sample.name = p.name;
      const double heading = DegToRad(true_heading(rng));
      const Eigen::Matrix3d truth = TrueWorldFromCam(p, heading);
      HeadingPitchRoll hpr = HeadingPitchRollFromWorldFromCam(truth);
      hpr.heading_deg += heading_error(rng);
      hpr.pitch_deg += tilt(rng);
      hpr.roll_deg += tilt(rng);
      const Eigen::Matrix3d sensor = WorldFromCamFromHeadingPitchRoll(hpr);
      sample.sensor_rotation_error_deg = RotationAngleBetweenDeg(sensor, truth);

      Clock start = ThreadCpuMs();
      std::vector<LineSegment> segments;
      if (options.labelled_segments) {
        segments = labelled;
      } else {
        StatusOr<std::vector<LineSegment>> detected = DetectLineSegments(grey, options.lines);
        if (detected.ok()) segments = std::move(detected).value();
      }
      sample.lines_ms = ms_since(start);
      sample.segments = static_cast<int>(segments.size());

      // No map: the production path, EstimateOrientation without façades (the vertical stage,
      // then the Manhattan refinement when OrientationOptions::manhattan_without_facades).
      // With a map: the vertical stage here, the yaw stage and the joint fit below.
      start = ThreadCpuMs();
      StatusOr<VerticalEstimate> vertical = InvalidArgumentError("orientation failed");
      std::optional<OrientationEstimate> no_map;
      if (options.map == FacadeMap::kNone) {
        StatusOr<OrientationEstimate> o = EstimateOrientation(
            segments, camera, sensor, std::vector<FacadeRayCast>{}, options.orientation);
        if (o.ok()) {
          vertical = o->vertical;
          no_map = std::move(o).value();
        }
      } else {
        vertical =
            EstimateVerticalVanishingPoint(segments, camera, sensor, options.orientation.vertical);
      }
      sample.vertical_ms = ms_since(start);
      Eigen::Matrix3d estimate = sensor;
      if (vertical.ok()) {
        sample.vertical_found = vertical->found;
        sample.vertical_candidates = vertical->candidates;
        sample.vertical_inliers = vertical->inliers;
        estimate = vertical->world_from_cam;
      }
      sample.vertical_stage_error_deg =
          AngleBetweenDirectionsDeg(estimate.transpose() * Eigen::Vector3d::UnitZ(), p.up_in_cam);
      if (no_map.has_value()) {
        estimate = no_map->world_from_cam;
        sample.jointly_refined = no_map->manhattan_refined;
        sample.yaw_inliers = no_map->manhattan_lines;
      }

      // Façade normals in the world: perpendicular to the true horizontal directions.
      const Eigen::Vector3d n0 = truth * p.h0_in_cam;
      const Eigen::Vector2d ex = Eigen::Vector2d(n0.x(), n0.y()).normalized();
      const Eigen::Vector2d ey(-ex.y(), ex.x());
      start = ThreadCpuMs();
      StatusOr<YawEstimate> yaw = InvalidArgumentError("no map");
      if (options.map == FacadeMap::kManhattan) {
        const std::vector<HorizontalLine> lines =
            HorizontalLines(segments, camera, estimate, options.orientation.yaw);
        const std::vector<std::vector<Eigen::Vector2d>> normals(lines.size(), {ex, -ex, ey, -ey});
        yaw = SolveYaw(lines, normals, estimate, options.orientation.yaw);
      } else if (options.map == FacadeMap::kBox) {
        // Walls 20 m away on the four sides, facing the camera: a ray meets the wall whose
        // axis it is closest to.
        const FacadeRayCast box = [ex, ey](const Eigen::Vector3d& ray) {
          const Eigen::Vector2d d = ray.head<2>();
          const double a = d.dot(ex);
          const double b = d.dot(ey);
          return std::optional<Eigen::Vector2d>(std::abs(a) >= std::abs(b)
                                                    ? Eigen::Vector2d(-std::copysign(1.0, a) * ex)
                                                    : Eigen::Vector2d(-std::copysign(1.0, b) * ey));
        };
        yaw = EstimateYawFromFacades(segments, camera, estimate, box, options.orientation.yaw);
      }
      if (yaw.ok()) {
        sample.yaw_candidates = yaw->candidates;
        sample.yaw_inliers = yaw->inliers;
      }
      if (yaw.ok() && yaw->found) {
        sample.yaw_found = true;
        estimate = yaw->world_from_cam;
        sample.two_stage_rotation_error_deg = RotationAngleBetweenDeg(estimate, truth);
        if (options.orientation.joint_refinement && sample.vertical_found) {
          sample.jointly_refined =
              RefineOrientationJointly(segments, camera, *vertical, *yaw, options.orientation,
                                       &estimate, &sample.joint_change_deg);
        }
      }
      sample.yaw_ms = options.map == FacadeMap::kNone ? 0.0 : ms_since(start);
      const Eigen::Vector3d up = estimate.transpose() * Eigen::Vector3d::UnitZ();
      sample.vertical_error_deg = AngleBetweenDirectionsDeg(up, p.up_in_cam);
      sample.rotation_error_deg = RotationAngleBetweenDeg(estimate, truth);
      samples.push_back(sample);
    }
  }
  return samples;
}

inline double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

inline double ShareBelow(const std::vector<double>& v, double threshold) {
  if (v.empty()) return 0.0;
  return static_cast<double>(
             std::count_if(v.begin(), v.end(), [threshold](double x) { return x < threshold; })) /
         v.size();
}

}  // namespace citypose::yud
