#pragma once

// Minimal problem: the vertical vanishing point from line segments, and the rotation R_v that
// aligns the camera's vertical with gravity (corrected pitch and roll). Arth et al., CVPR 2015,
// §3.1, eqs. 1-3:
//
//   (1) each segment with endpoints p1, p2 back-projects to the plane through the camera centre
//       with unit normal n = normalize(K^-1 p1~ x K^-1 p2~) (p~ homogeneous); a 3D line with
//       direction d (camera frame) can project onto the segment iff n . d = 0;
//   (2) two vertical segments i, j give the vertical direction d = normalize(n_i x n_j) (their
//       image lines meet at the vertical vanishing point K d); a segment k is an inlier when the
//       angle between d and its plane, asin|n_k . d|, is under sigma;
//   (3) R_v is the rotation that maps d to the world's up axis; here the smallest one applied to
//       the sensor rotation, so the sensor's heading is kept for the yaw stage.
//
// Preconditions: lens distortion removed; K valid for the image the segments come from; the
// sensor rotation is within about max_correction_deg of the truth in pitch and roll (phones:
// 1-5 degrees); at least min_inliers vertical segments are visible (façade edges, windows).
// The sign of d is not observable from lines; the sensor's gravity picks it.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/geo/camera.h"
#include "core/vision/line_segments.h"

namespace citypose {

struct VerticalOptions {
  // Paper filter 1: short segments have poorly determined directions.
  double min_length_px = 20.0;
  // Paper filter 2: segments entirely below the horizon implied by the sensor rotation (cars,
  // people, kerbs) are dropped; `horizon_margin_deg` moves that line down to allow for the
  // sensor's pitch error.
  bool drop_below_horizon = true;
  double horizon_margin_deg = 5.0;
  // Paper filter 3: vertical candidates are segments whose image direction is within this angle
  // of the projected sensor gravity at their midpoint. Covers 3-sigma of a 3-degree roll error.
  double candidate_angle_deg = 12.0;
  // Inlier threshold on asin|n . d|, degrees. Real photos need more than pixel noise: lens
  // distortion left in (York Urban: hand-labelled verticals disagree with the ground truth by
  // 0.4 degrees median, 1.2 at the 90th percentile); 2 was best of 1 / 1.5 / 2 there.
  double sigma_deg = 2.0;
  // The longest candidates kept for the O(n^2) pair search (O(n^3) with scoring); the inliers
  // are then selected among all candidates (refine_on_all_candidates). York Urban 1024x768:
  // 100 -> 60 took the stage from 1.1 to 0.4 ms with the same vertical errors.
  int max_candidates = 60;
  int min_inliers = 3;
  // Hypotheses farther than this from the sensor's vertical are rejected.
  double max_correction_deg = 15.0;
  int refine_iterations = 3;
  // Least-squares weights of the inliers: length^power. Endpoint noise tilts a plane by about
  // sigma_px / length (power 2 is inverse variance), but on real photos the errors that matter
  // are not pixel noise (lens distortion, lines that are not quite vertical).
  double refine_weight_power = 2.0;
  // The refinement selects inliers among all candidates, not only the max_candidates longest
  // the pair search ran on.
  bool refine_on_all_candidates = true;

  bool IsValid(std::string* error) const;
};

struct VerticalEstimate {
  bool found = false;
  std::string reason;  // why not found, for the response's message
  // Unit up direction in the camera frame (world +z seen from the camera).
  Eigen::Vector3d up_in_cam = Eigen::Vector3d::Zero();
  // The sensor rotation corrected by the smallest world rotation that maps up_in_cam to +z:
  // pitch and roll from the lines, heading (almost exactly) from the sensor.
  Eigen::Matrix3d world_from_cam = Eigen::Matrix3d::Identity();
  double correction_deg = 0.0;  // angle between the sensor's and the estimated vertical
  int candidates = 0;           // segments passing the three filters
  int inliers = 0;
  double inlier_rms_deg = 0.0;
  std::vector<int> inlier_indices;  // into the input segments
};

// The plane normal of eq. 1 for a segment (unit, camera frame); zero for a degenerate segment.
Eigen::Vector3d InterpretationPlaneNormal(const LineSegment& segment, const PinholeCamera& camera);

// The least-squares form of eq. 2: the unit direction d minimising sum w (n . d)^2 over the
// planes' normals n, given their weighted scatter sum w n n^T: its smallest eigenvalue's
// eigenvector (sign arbitrary). *conditioning, when not null: the middle eigenvalue over
// `total_weight`, how far the planes are from all being one plane (near 0: the lines nearly lie
// on one image line, and the direction along it is not determined).
Eigen::Vector3d DirectionInPlanes(const Eigen::Matrix3d& scatter, double total_weight = 1.0,
                                  double* conditioning = nullptr);

// Never fails on data: too few lines give found = false and a reason. InvalidArgument only for
// invalid options, camera or a sensor rotation that is not finite.
StatusOr<VerticalEstimate> EstimateVerticalVanishingPoint(
    const std::vector<LineSegment>& segments, const PinholeCamera& camera,
    const Eigen::Matrix3d& sensor_world_from_cam, const VerticalOptions& options);

// The smallest world rotation applied to world_from_cam so that up_in_cam maps to +z.
Eigen::Matrix3d AlignVertical(const Eigen::Matrix3d& world_from_cam,
                              const Eigen::Vector3d& up_in_cam);

}  // namespace citypose
