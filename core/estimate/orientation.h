#pragma once

// The orientation stage (paper §3.1): line segments -> vertical vanishing point (R_v, pitch and
// roll) -> yaw from façades (R_h) -> world_from_cam = R_h R_v. Each substage that cannot run
// (too few lines, no façades) keeps what the previous one had and says so, down to the sensor
// rotation; nothing here fails on photo content.

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>
#include <string>
#include <utility>
#include <vector>

#include "core/base/status.h"
#include "core/estimate/vertical_vanishing_point.h"
#include "core/estimate/yaw_from_facades.h"
#include "core/geo/camera.h"
#include "core/vision/line_segments.h"

namespace citypose {

struct OrientationOptions {
  VerticalOptions vertical;
  YawOptions yaw;
  // After the two minimal problems, all three rotation angles are refined together on the
  // vertical and the façade inliers (Gauss-Newton on SO(3)): R_v alone ignores what horizontal
  // lines say about pitch and roll, and the yaw was solved with R_v fixed.
  bool joint_refinement = true;
  int joint_iterations = 5;
  // A joint refinement that moves the rotation farther than this from the two-stage result is
  // discarded (it would mean the inlier sets disagree).
  double max_joint_change_deg = 3.0;

  bool IsValid(std::string* error) const;
};

struct OrientationEstimate {
  Eigen::Matrix3d world_from_cam = Eigen::Matrix3d::Identity();
  bool vertical_corrected = false;  // pitch and roll from the lines
  bool yaw_corrected = false;       // heading from the façades
  bool jointly_refined = false;     // all three angles refined on all inliers
  double joint_change_deg = 0.0;    // how far the joint refinement moved the rotation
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

// The joint refinement alone (for callers that ran the two stages themselves): refines
// *world_from_cam (the two-stage result) on the vertical and the façade inliers; false, and
// *world_from_cam unchanged, when it would move more than options.max_joint_change_deg.
bool RefineOrientationJointly(const std::vector<LineSegment>& segments, const PinholeCamera& camera,
                              const VerticalEstimate& vertical, const YawEstimate& yaw,
                              const OrientationOptions& options, Eigen::Matrix3d* world_from_cam,
                              double* change_deg);

// The same from the photo, line detection included (timed as "lines").
StatusOr<OrientationEstimate> EstimateOrientationFromImage(
    const cv::Mat& image, const PinholeCamera& camera, const Eigen::Matrix3d& sensor_world_from_cam,
    const FacadeRayCast& cast, const LineSegmentOptions& line_options,
    const OrientationOptions& options);

}  // namespace citypose
