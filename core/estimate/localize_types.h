#pragma once

// The estimator's one entry point's inputs and outputs (DESIGN.md §3 in core types). The server,
// citypose-localize and citypose-eval all fill a LocalizeQuery and read a LocalizeResult; the
// JSON codec in proto/ converts between these and the wire.

#include <Eigen/Core>
#include <atomic>
#include <chrono>
#include <map>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/geo/camera.h"
#include "core/geo/local_frame.h"

namespace citypose {

inline constexpr double kDefaultCameraHeightM = 1.6;

// What the phone's sensors say.
struct SensorPose {
  LatLon position;
  double height_above_ground_m = kDefaultCameraHeightM;
  // Camera to local ENU (at `position`), from heading/pitch/roll or a quaternion.
  Eigen::Matrix3d world_from_cam = Eigen::Matrix3d::Identity();
  std::optional<double> horizontal_accuracy_m;  // 1-sigma, when the phone reports it
  std::optional<double> heading_accuracy_deg;   // 1-sigma
};

enum class EstimateMode {
  kPose,         // full 6-DoF
  kOrientation,  // rotation only; keep the sensor position (clients with a good GNSS fix)
};

enum class LocalizeStatus {
  // Position corrected from the photo: fully (with the rotation the translation stage refined),
  // or across the one façade it pins (PositionCorrection::kAcrossFacade; the rotation is then
  // the orientation stage's, and the covariance's long axis, along the façade, the fix's sigma).
  kLocalized,
  kOrientationOnly,  // rotation corrected, sensor position kept
  kSensorOnly,       // nothing could be improved; the sensor pose is returned
};
const char* LocalizeStatusName(LocalizeStatus status);  // "LOCALIZED", ...

// How much of the position the photo corrected (a LOCALIZED answer is one of the last two).
enum class PositionCorrection {
  kNotCorrected,  // the sensor position (ORIENTATION_ONLY, SENSOR_ONLY)
  kFull,          // the translation stage's answer
  // Unsure of the place, but the photo pins the distance to the one façade in view: corrected
  // across it, the sensor's along it (RidgeCorrectionOptions, position_uncertainty.h).
  kAcrossFacade,
};
const char* PositionCorrectionName(PositionCorrection c);  // "NOT_CORRECTED", "FULL", ...

struct LocalizeQuery {
  cv::Mat image;         // decoded photo, 8-bit BGR (or grey), lens distortion removed
  PinholeCamera camera;  // intrinsics in the pixels of `image`
  SensorPose sensor;
  EstimateMode mode = EstimateMode::kPose;
  // Absolute deadline; the estimator checks it between stages and gives up with
  // DeadlineExceeded. Unset: no deadline.
  std::optional<std::chrono::steady_clock::time_point> deadline;
  // Set by the caller (e.g. when the client disconnects); checked between stages like the
  // deadline. Not owned; may be null.
  const std::atomic<bool>* cancelled = nullptr;
};

struct LocalizeResult {
  LocalizeStatus status = LocalizeStatus::kSensorOnly;
  PositionCorrection position_correction = PositionCorrection::kNotCorrected;
  LatLon position;
  double height_above_ground_m = kDefaultCameraHeightM;
  Eigen::Matrix3d world_from_cam = Eigen::Matrix3d::Identity();  // ENU at `position`
  double log_likelihood = 0.0;
  // 0..1: the translation stage's probability that its most likely position is within 2 m
  // (translation_confidence.h); 0 when it did not run.
  double confidence = 0.0;
  // Covariance of `position` in the ENU plane at it (east, north; m^2): the translation stage's
  // error ellipse (position_uncertainty.h) when corrected fully, the ridge correction's when
  // across a façade, otherwise the fix's own accuracy
  // (LocalizerOptions::default_horizontal_accuracy_m and min_horizontal_accuracy_m) squared.
  Eigen::Matrix2d position_covariance = Eigen::Matrix2d::Identity() * 100.0;
  // The translation stage's most likely pose, also when it was unsure and `position` is the
  // sensor's or only corrected across a façade: evaluations measure how often the confidence
  // gate rejects a right answer, and overlays draw the guess the estimator did not dare to
  // return.
  struct MostLikelyPose {
    LatLon position;
    Eigen::Matrix3d world_from_cam = Eigen::Matrix3d::Identity();
  };
  std::optional<MostLikelyPose> most_likely;
  // Why the status is what it is, in one sentence (e.g. "too few vertical line segments").
  std::string message;
  // Per-stage wall times in milliseconds, in pipeline order.
  std::vector<std::pair<std::string, double>> timings_ms;
  // Counters for diagnostics: "lineSegments", "hypotheses", ...
  std::map<std::string, double> counters;
};

}  // namespace citypose
