#pragma once

// The orientation stage (paper §3.1): line segments -> vertical vanishing point (R_v, pitch and
// roll) -> yaw from façades (R_h) -> world_from_cam = R_h R_v. Each substage that cannot run
// (too few lines, no façades) keeps what the previous one had and says so, down to the sensor
// rotation; nothing here fails on photo content. Without façades, the vertical is refined on
// the horizontal lines' own Manhattan frame instead (manhattan_heading.h), heading kept.

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>
#include <string>
#include <utility>
#include <vector>

#include "core/base/status.h"
#include "core/estimate/manhattan_heading.h"
#include "core/estimate/vertical_vanishing_point.h"
#include "core/estimate/yaw_from_facades.h"
#include "core/geo/camera.h"
#include "core/vision/line_segments.h"

namespace citypose {

struct OrientationOptions {
  VerticalOptions vertical;
  YawOptions yaw;
  // After the two minimal problems, all three rotation angles are refined together on the
  // vertical and the façade lines: R_v alone ignores what horizontal lines say about pitch and
  // roll, and the yaw was solved with R_v fixed (a vertical a degree off is compensated by a
  // yaw several degrees off when the façade lines are near the horizon).
  bool joint_refinement = true;
  enum class JointMethod {
    // Gauss-Newton on SO(3) over all line constraints at once (loss below): each direction
    // counts by how many (long) lines it has.
    kLineLeastSquares,
    // Each vanishing direction (the vertical, each group of parallel façade lines) is fitted on
    // its own lines, then one orthonormal frame is fitted to the directions (Wahba's problem,
    // rotation_from_directions.h): a direction that disagrees with the others (lens distortion
    // or focal error, a building not square to its neighbours) shares the disagreement instead
    // of the direction with fewer lines absorbing all of it. York Urban (1024x768, LSD): rotation
    // median 0.70 / 92 % under 2 deg against 0.81 / 86 % for kLineLeastSquares (both with
    // re-selection); on exact synthetic scenes (Lower East Side) kLineLeastSquares is better
    // (median 0.20 against 0.32 deg), since there the lines' own noise is all there is.
    kVanishingDirections,
  };
  JointMethod joint_method = JointMethod::kVanishingDirections;
  // The inliers are re-selected among all segments under each refined rotation (vertical: the
  // vertical stage's filters and sigma; horizontal: the yaw stage's candidates and façade
  // assignment), joint_iterations times, starting from each of the joint_peaks best yaw
  // hypotheses; the one with the best consensus (MSAC, both kinds of lines) wins. Without
  // re-selection, the two stages' inliers are refined once. More than one peak was worse on
  // York Urban (a wrong yaw trades a degree of pitch for many clutter lines).
  bool joint_reselect = true;
  int joint_peaks = 1;
  int joint_iterations = 5;
  // Weights of the lines in the fits: length^power (2: inverse variance of pixel noise).
  double joint_line_weight_power = 1.0;
  // kVanishingDirections: a façade direction needs this many inlier lines to take part.
  int joint_min_group_lines = 3;
  // kVanishingDirections: a direction fitted on n lines has weight n / (n + this) in the frame.
  double joint_group_prior_lines = 0.0;
  // kVanishingDirections: a direction whose lines nearly lie in one plane through the camera is
  // determined in one axis only; its weight is scaled by min(1, c / this), c the middle
  // eigenvalue of its lines' weight-normalised plane-normal scatter (0: one plane).
  double joint_full_weight_conditioning = 0.05;
  // kLineLeastSquares: the loss on the line residuals (sines of angles) and its scale, the
  // Gauss-Newton iterations, and whether each world direction's weights are normalised to sum
  // to one.
  enum class JointLoss { kSquared = 0, kCauchy = 1, kHuber = 2 };
  JointLoss joint_loss = JointLoss::kSquared;
  double joint_loss_scale_deg = 1.0;
  int joint_gauss_newton_iterations = 5;
  bool joint_normalise_groups = false;
  // The refinement stops before moving the rotation farther than this from where it started
  // (the two-stage result); beyond, the inlier sets would disagree. 10 rather than 3: a
  // two-stage yaw 9 degrees off (York Urban, long non-Manhattan path edges) walks back.
  double max_joint_change_deg = 10.0;
  // Without façades to align with (no map, or the yaw stage found none), pitch and roll are
  // still refined with the horizontal lines: they are assigned to the lines' own Manhattan frame
  // (manhattan_heading.h) and fitted jointly with the vertical lines as above; the heading stays
  // the sensor's. The vertical stage alone fits a vanishing point whose lines often crowd one
  // part of the photo (a 3-degree error from 30 lines on one building edge); the frame's two
  // horizontal directions pin the vertical through their orthogonality. York Urban (51 real
  // photos x 3, 1024x768, default lines): vertical median 0.73 -> 0.34 deg, under 2 deg 91 ->
  // 97 %. Off for scenes that are not built on right angles.
  bool manhattan_without_facades = true;
  ManhattanHeadingOptions manhattan;
  // The Manhattan refinement is rejected when it moves the vertical farther than this from the
  // vertical stage's: the frame is an assumption, the vertical lines are evidence. York Urban's
  // largest accepted correction that was right: 3.4 deg.
  double max_manhattan_vertical_change_deg = 5.0;

  bool IsValid(std::string* error) const;
};

struct OrientationEstimate {
  Eigen::Matrix3d world_from_cam = Eigen::Matrix3d::Identity();
  bool vertical_corrected = false;  // pitch and roll from the lines
  bool yaw_corrected = false;       // heading from the façades
  bool jointly_refined = false;     // all three angles refined on all inliers
  // Pitch and roll refined on the vertical lines and the horizontal lines' own Manhattan frame
  // (no façades to align with); manhattan_lines horizontal lines took part.
  bool manhattan_refined = false;
  int manhattan_lines = 0;
  double joint_change_deg = 0.0;  // how far the joint refinement moved the rotation
  VerticalEstimate vertical;
  YawEstimate yaw;
  int line_segments = 0;
  // What was corrected and, when something was not, why (one sentence for the response).
  std::string message;
  // Per-substage wall times, milliseconds, in order ("lines" when the image path is used).
  std::vector<std::pair<std::string, double>> timings_ms;

  bool AnyCorrection() const { return vertical_corrected || yaw_corrected; }
};

// From detected segments. `cast` may be empty (no map): then only R_v is estimated. When the
// vertical stage fails the yaw stage runs on the sensor's vertical (still better than the
// compass), and the message says so. InvalidArgument only for invalid options or camera.
StatusOr<OrientationEstimate> EstimateOrientation(const std::vector<LineSegment>& segments,
                                                  const PinholeCamera& camera,
                                                  const Eigen::Matrix3d& sensor_world_from_cam,
                                                  const FacadeRayCast& cast,
                                                  const OrientationOptions& options);
// The same with façade ray casts from several viewpoints (EstimateYawFromFacades); none: no map.
StatusOr<OrientationEstimate> EstimateOrientation(const std::vector<LineSegment>& segments,
                                                  const PinholeCamera& camera,
                                                  const Eigen::Matrix3d& sensor_world_from_cam,
                                                  const std::vector<FacadeRayCast>& casts,
                                                  const OrientationOptions& options);

// The joint refinement alone (for callers that ran the two stages themselves): refines
// *world_from_cam (the two-stage result, RotationZ(yaw.correction_rad) * R_v) on the vertical
// and the façade lines. With re-selection (and yaw.peaks filled by the yaw stage) it may start
// from other yaw hypotheses and returns true with the best; without, false and *world_from_cam
// unchanged when the fit fails or would move more than options.max_joint_change_deg.
bool RefineOrientationJointly(const std::vector<LineSegment>& segments, const PinholeCamera& camera,
                              const VerticalEstimate& vertical, const YawEstimate& yaw,
                              const OrientationOptions& options, Eigen::Matrix3d* world_from_cam,
                              double* change_deg);

// The Manhattan refinement alone (OrientationOptions::manhattan_without_facades): from the
// vertical stage's estimate, the vertical refined with the horizontal lines assigned to their
// own Manhattan frame. True with *up_in_cam (unit, camera frame) and *horizontal_lines when a
// frame was found and the refined vertical is within max_manhattan_vertical_change_deg of the
// vertical stage's; false (outputs unchanged) otherwise.
bool RefineVerticalByManhattanFrame(const std::vector<LineSegment>& segments,
                                    const PinholeCamera& camera, const VerticalEstimate& vertical,
                                    const OrientationOptions& options, Eigen::Vector3d* up_in_cam,
                                    int* horizontal_lines);

// The same from the photo, line detection included (timed as "lines").
StatusOr<OrientationEstimate> EstimateOrientationFromImage(
    const cv::Mat& image, const PinholeCamera& camera, const Eigen::Matrix3d& sensor_world_from_cam,
    const FacadeRayCast& cast, const LineSegmentOptions& line_options,
    const OrientationOptions& options);

}  // namespace citypose
