#include "core/estimate/localizer.h"

#include <Eigen/LU>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <utility>

#include "core/estimate/facade_ray_cast.h"
#include "core/geo/rotation.h"
#include "core/map/city_map.h"

namespace citypose {
namespace {

using Clock = std::chrono::steady_clock;

// Times the stages and checks deadline / cancellation between them.
class StageClock {
 public:
  StageClock(const LocalizeQuery& query, LocalizeResult* result)
      : query_(query), result_(result), start_(Clock::now()) {}

  // Records the time since the previous mark under `stage`.
  void Mark(const char* stage) {
    const Clock::time_point now = Clock::now();
    result_->timings_ms.emplace_back(
        stage, std::chrono::duration<double, std::milli>(now - start_).count());
    start_ = now;
  }

  // Starts the next stage without recording (when a stage reported its own substage times).
  void Restart() { start_ = Clock::now(); }

  Status CheckBudget(const char* next_stage) const {
    if (query_.cancelled != nullptr && query_.cancelled->load(std::memory_order_relaxed)) {
      return CancelledError(std::string("cancelled before ") + next_stage);
    }
    if (query_.deadline.has_value() && Clock::now() >= *query_.deadline) {
      return DeadlineExceededError(std::string("deadline exceeded before ") + next_stage);
    }
    return Status::Ok();
  }

 private:
  const LocalizeQuery& query_;
  LocalizeResult* result_;
  Clock::time_point start_;
};

// The sensor pose as the answer: what every stage falls back to.
LocalizeResult SensorOnlyResult(const LocalizeQuery& query) {
  LocalizeResult result;
  result.status = LocalizeStatus::kSensorOnly;
  result.position = query.sensor.position;
  result.height_above_ground_m = query.sensor.height_above_ground_m;
  result.world_from_cam = query.sensor.world_from_cam;
  return result;
}

}  // namespace

bool LocalizerOptions::IsValid(std::string* error) const {
  if (!lines.IsValid(error) || !orientation.IsValid(error) || !translation.IsValid(error)) {
    return false;
  }
  if (!(orientation_viewpoint_radius_m >= 0.0 && orientation_viewpoint_radius_m <= 100.0)) {
    if (error != nullptr) *error = "orientation_viewpoint_radius_m must be in [0, 100]";
    return false;
  }
  if (orientation_viewpoints < 1 || orientation_viewpoints > 32) {
    if (error != nullptr) *error = "orientation_viewpoints must be in [1, 32]";
    return false;
  }
  if (!(default_heading_accuracy_deg >= 0.0 && default_heading_accuracy_deg <= 180.0) ||
      !(min_heading_accuracy_deg > 0.0 && min_heading_accuracy_deg <= 180.0)) {
    if (error != nullptr) {
      *error =
          "default_heading_accuracy_deg must be in [0, 180], min_heading_accuracy_deg in (0, 180]";
    }
    return false;
  }
  if (!(default_horizontal_accuracy_m > 0.0 && default_horizontal_accuracy_m <= 1000.0) ||
      !(min_horizontal_accuracy_m > 0.0 && min_horizontal_accuracy_m <= 1000.0)) {
    if (error != nullptr) {
      *error = "default_horizontal_accuracy_m and min_horizontal_accuracy_m must be in (0, 1000]";
    }
    return false;
  }
  if (!(alternative_heading_min_score_share >= 0.0)) {
    if (error != nullptr) *error = "alternative_heading_min_score_share must be >= 0";
    return false;
  }
  if (max_image_long_side < 0 || (max_image_long_side > 0 && max_image_long_side < 64)) {
    if (error != nullptr) *error = "max_image_long_side must be 0 (off) or >= 64";
    return false;
  }
  if (!(map_radius_m > 0.0 && map_radius_m <= 2000.0)) {
    if (error != nullptr) *error = "map_radius_m must be in (0, 2000]";
    return false;
  }
  return true;
}

Status ValidateLocalizeQuery(const LocalizeQuery& query) {
  if (query.image.empty()) return InvalidArgumentError("image is empty");
  if (query.image.depth() != CV_8U ||
      (query.image.channels() != 1 && query.image.channels() != 3 && query.image.channels() != 4)) {
    return InvalidArgumentError("image must be 8-bit grey, BGR or BGRA");
  }
  std::string error;
  if (!query.camera.IsValid(&error)) return InvalidArgumentError("intrinsics: " + error);
  if (query.camera.width != query.image.cols || query.camera.height != query.image.rows) {
    return InvalidArgumentError("intrinsics are for a " + std::to_string(query.camera.width) + "x" +
                                std::to_string(query.camera.height) + " image but the image is " +
                                std::to_string(query.image.cols) + "x" +
                                std::to_string(query.image.rows));
  }
  // A principal point far outside the image means the intrinsics belong to another crop/scale.
  const double w = query.camera.width;
  const double h = query.camera.height;
  if (query.camera.cx < -0.5 * w || query.camera.cx > 1.5 * w || query.camera.cy < -0.5 * h ||
      query.camera.cy > 1.5 * h) {
    return InvalidArgumentError("intrinsics: principal point is far outside the image");
  }
  if (!IsValidLatLon(query.sensor.position.lat, query.sensor.position.lon)) {
    return InvalidArgumentError(
        "sensor position must be finite, latitude in [-90, 90] and "
        "longitude in [-180, 180]");
  }
  if (!std::isfinite(query.sensor.height_above_ground_m) ||
      std::abs(query.sensor.height_above_ground_m) > 1000.0) {
    return InvalidArgumentError("sensor height above ground must be finite and within 1 km");
  }
  const Eigen::Matrix3d& r = query.sensor.world_from_cam;
  if (!r.allFinite() || !(r.transpose() * r).isIdentity(1e-6) ||
      std::abs(r.determinant() - 1.0) > 1e-6) {
    return InvalidArgumentError("sensor orientation is not a rotation matrix");
  }
  if (query.mode != EstimateMode::kPose && query.mode != EstimateMode::kOrientation) {
    return InvalidArgumentError("estimate mode is unknown");
  }
  // They scale the confidence's offset term and the reported error ellipse: a NaN would reach
  // both (std::max(NaN, floor) is NaN).
  if (query.sensor.horizontal_accuracy_m.has_value() &&
      !(std::isfinite(*query.sensor.horizontal_accuracy_m) &&
        *query.sensor.horizontal_accuracy_m >= 0.0)) {
    return InvalidArgumentError("sensor horizontal accuracy must be finite and >= 0");
  }
  if (query.sensor.heading_accuracy_deg.has_value() &&
      !(std::isfinite(*query.sensor.heading_accuracy_deg) &&
        *query.sensor.heading_accuracy_deg >= 0.0)) {
    return InvalidArgumentError("sensor heading accuracy must be finite and >= 0");
  }
  return Status::Ok();
}

std::vector<double> AlternativeHeadingOffsets(const OrientationEstimate& orientation,
                                              const Eigen::Matrix3d& world_from_cam,
                                              double min_score_share) {
  std::vector<double> offsets;
  if (!orientation.yaw.found || min_score_share > 1.0) return offsets;
  double top = 0.0;
  for (const YawPeak& peak : orientation.yaw.peaks) top = std::max(top, peak.score);
  const double heading = HeadingPitchRollFromWorldFromCam(world_from_cam).heading_deg;
  for (const YawPeak& peak : orientation.yaw.peaks) {
    if (peak.score < min_score_share * top) continue;
    const Eigen::Matrix3d r = RotationZ(peak.correction_rad) * orientation.yaw.world_from_cam_v;
    offsets.push_back(
        DegToRad(WrapDeg180(HeadingPitchRollFromWorldFromCam(r).heading_deg - heading)));
  }
  return offsets;
}

StatusOr<LocalizeResult> Localize(const LocalizeQuery& query, const CityMap& map,
                                  const LocalizerOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) return InvalidArgumentError("localizer options: " + error);
  if (Status status = ValidateLocalizeQuery(query); !status.ok()) return status;
  if (Status status = map.CheckCoverage(query.sensor.position); !status.ok()) return status;

  LocalizeResult result = SensorOnlyResult(query);
  // The fix's accuracy as the estimator believes it: what an answer that keeps the sensor
  // position reports, and what the translation stage weighs its offsets and ellipse by.
  const double sensor_accuracy_m =
      query.sensor.horizontal_accuracy_m.has_value()
          ? std::max(*query.sensor.horizontal_accuracy_m, options.min_horizontal_accuracy_m)
          : options.default_horizontal_accuracy_m;
  result.position_covariance = sensor_accuracy_m * sensor_accuracy_m * Eigen::Matrix2d::Identity();
  StageClock clock(query, &result);
  // Every stage is tuned for photos of about 1024 px; a 12 MP phone photo would only cost more
  // (4032x3024: about 1 s instead of 0.1 s, and 0.5 GB) for the same pose. Larger photos are
  // resampled once, with the intrinsics.
  clock.Mark("validate");
  cv::Mat image = query.image;
  PinholeCamera camera = query.camera;
  const int long_side = std::max(camera.width, camera.height);
  if (options.max_image_long_side > 0 && long_side > options.max_image_long_side) {
    camera = query.camera.Scaled(static_cast<double>(options.max_image_long_side) / long_side);
    cv::resize(query.image, image, cv::Size(camera.width, camera.height), 0, 0, cv::INTER_AREA);
    result.counters["resampledFromLongSide"] = long_side;
    clock.Mark("resample");
  }

  // The neighbourhood in ENU about the sensor position: the camera is at (0, 0, height).
  if (Status status = clock.CheckBudget("map query"); !status.ok()) return status;
  // A full-pose request also needs everything the photo may show for the translation scorer;
  // the orientation stage's ray casts stop at options.map_radius_m, so the larger
  // neighbourhood does not change its result.
  const double radius = query.mode == EstimateMode::kPose
                            ? std::max(options.map_radius_m, options.translation.map_radius_m)
                            : options.map_radius_m;
  StatusOr<LocalMap> local = map.QueryNeighbourhood(query.sensor.position, radius);
  if (!local.ok()) return local.status();
  clock.Mark("map");
  result.counters["facades"] = static_cast<double>(local->facades.size());

  if (Status status = clock.CheckBudget("line segments"); !status.ok()) return status;
  StatusOr<std::vector<LineSegment>> segments = DetectLineSegments(image, options.lines);
  if (!segments.ok()) return segments.status();
  clock.Mark("lines");
  result.counters["lineSegments"] = static_cast<double>(segments->size());

  if (Status status = clock.CheckBudget("orientation"); !status.ok()) return status;
  FacadeRayCastOptions cast_options;
  cast_options.max_distance_m = options.map_radius_m;
  std::vector<FacadeRayCast> casts;
  if (!local->facades.empty()) {
    const double z = query.sensor.height_above_ground_m;
    casts.push_back(MakeFacadeRayCast(*local, {0.0, 0.0, z}, cast_options));
    const int ring =
        options.orientation_viewpoint_radius_m > 0.0 ? options.orientation_viewpoints : 0;
    for (int k = 0; k < ring; ++k) {
      const double a = 2.0 * std::numbers::pi * k / ring;
      const double r = options.orientation_viewpoint_radius_m;
      casts.push_back(
          MakeFacadeRayCast(*local, {r * std::cos(a), r * std::sin(a), z}, cast_options));
    }
  }
  OrientationOptions orientation_options = options.orientation;
  orientation_options.yaw.heading_prior_sigma_deg =
      query.sensor.heading_accuracy_deg.has_value()
          ? std::max(*query.sensor.heading_accuracy_deg, options.min_heading_accuracy_deg)
          : options.default_heading_accuracy_deg;
  StatusOr<OrientationEstimate> orientation = EstimateOrientation(
      *segments, camera, query.sensor.world_from_cam, casts, orientation_options);
  if (!orientation.ok()) return orientation.status();
  for (const auto& [stage, ms] : orientation->timings_ms) result.timings_ms.emplace_back(stage, ms);
  clock.Restart();
  result.counters["verticalCandidates"] = orientation->vertical.candidates;
  result.counters["verticalInliers"] = orientation->vertical.inliers;
  result.counters["horizontalCandidates"] = orientation->yaw.candidates;
  result.counters["yawInliers"] = orientation->yaw.inliers;
  result.counters["hypotheses"] = orientation->yaw.hypotheses;

  result.message = orientation->message;
  if (orientation->AnyCorrection()) {
    result.status = LocalizeStatus::kOrientationOnly;
    result.world_from_cam = orientation->world_from_cam;
  }
  if (query.mode != EstimateMode::kPose) return result;

  // Translation (issue 6): position and a small yaw correction from the façade probabilities.
  if (!options.facade_probability) {
    result.message += "; no façade classifier is configured, the sensor position is kept";
    return result;
  }
  if (Status status = clock.CheckBudget("segmentation"); !status.ok()) return status;
  StatusOr<FacadeProbabilityMap> probability = options.facade_probability(image);
  if (!probability.ok()) return probability.status();
  clock.Mark("segmentation");
  if (Status status = clock.CheckBudget("translation"); !status.ok()) return status;
  const auto budget = [&clock](const char* stage) { return clock.CheckBudget(stage); };
  TranslationOptions translation_options = options.translation;
  translation_options.sensor_accuracy_m = sensor_accuracy_m;
  const std::vector<double> alternative_headings = AlternativeHeadingOffsets(
      *orientation, result.world_from_cam, options.alternative_heading_min_score_share);
  StatusOr<TranslationEstimate> translation = EstimateTranslation(
      image, *probability, camera, result.world_from_cam, query.sensor.height_above_ground_m,
      Eigen::Vector2d::Zero(), *local, translation_options, budget, alternative_headings);
  if (!translation.ok()) return translation.status();
  for (const auto& [stage, ms] : translation->timings_ms) result.timings_ms.emplace_back(stage, ms);
  clock.Restart();
  for (const auto& [name, value] : translation->counters) result.counters[name] = value;
  result.counters["hypotheses"] += translation->counters["translationHypotheses"];
  result.counters["marginPerColumn"] = translation->margin_per_column;
  result.counters["deficitPerColumn"] = translation->deficit_per_column;
  result.log_likelihood = translation->log_likelihood;
  result.confidence = translation->confidence;
  result.message += "; " + translation->message;
  const auto lat_lon = [&local](const Eigen::Vector2d& enu) {
    const Wgs84Point p = local->frame.Wgs84FromEnu({enu.x(), enu.y(), 0.0});
    return LatLon{p.lat, p.lon};
  };
  result.most_likely =
      LocalizeResult::MostLikelyPose{lat_lon(translation->position), translation->world_from_cam};
  if (translation->localized) {
    result.status = LocalizeStatus::kLocalized;
    result.position_correction = PositionCorrection::kFull;
    // The ENU frame at the new position differs from the sensor's by the meridian convergence
    // over < 30 m (~1e-5 deg): the rotation carries over unchanged.
    result.position = result.most_likely->position;
    result.world_from_cam = translation->world_from_cam;
    result.position_covariance = translation->position_covariance;
  } else if (translation->ridge.applies) {
    // Unsure of the place, sure of the distance across the one façade in view: the position
    // is corrected across it only (its covariance keeps the fix's sigma along it), and the
    // rotation stays the orientation stage's (the yaw was refined at a place not trusted).
    result.status = LocalizeStatus::kLocalized;
    result.position_correction = PositionCorrection::kAcrossFacade;
    result.position = lat_lon(translation->ridge.position);
    result.position_covariance = translation->ridge.covariance;
  }
  return result;
}

}  // namespace citypose
