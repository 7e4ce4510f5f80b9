#pragma once

// Minimal problem: the camera's yaw in the map frame from horizontal line segments on façades of
// known orientation. Arth et al., CVPR 2015, §3.1, eqs. 4-8:
//
//   (4) with the vertical fixed (R_v from vertical_vanishing_point.h), the rotation is
//       world_from_cam = Rz(phi) * R_v: one unknown, the yaw correction phi about world up;
//   (5) a horizontal segment on façade f has the 3D direction h_f = n_f x z (n_f the façade's
//       outward unit normal), which must lie in the segment's back-projected plane; with
//       m = R_v n (the plane normal of eq. 1 in the gravity-aligned frame): m . Rz(-phi) h_f = 0;
//   (6) written out this is A cos(phi) + B sin(phi) = 0 with A = m_x h_x + m_y h_y and
//       B = m_x h_y - m_y h_x;
//   (7) with q = tan(phi / 2) (cos = (1-q^2)/(1+q^2), sin = 2q/(1+q^2)) it becomes the quadratic
//       A q^2 - 2 B q - A = 0, whose roots q1 q2 = -1 are phi and phi + pi;
//   (8) the root where the camera looks against n_f (the segment's viewing ray, rotated by phi,
//       has a negative dot product with n_f) is the hypothesis; hypotheses are scored by inliers
//       over all pairs and the best refined by least squares on its inliers.
//
// Preconditions: R_v is good to about sigma (the vertical stage ran); segments were assigned to
// façades visible from the camera (map ray casts); the façade normals are horizontal; the true
// yaw is within max_correction_deg of the sensor's. Lines parallel to the façade normal (depth
// edges) and lines on the horizon (plane through the camera's height) carry no yaw.

#include <Eigen/Core>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/geo/camera.h"
#include "core/vision/line_segments.h"

namespace citypose {

struct YawOptions {
  double min_length_px = 20.0;
  // Segments within this image angle of the vertical vanishing direction are not horizontal.
  double vertical_exclusion_deg = 10.0;
  // Segments whose back-projected plane is within this angle of horizontal (lines at the
  // camera's height, on the horizon line) constrain no yaw.
  double min_plane_tilt_deg = 3.0;
  // The paper's below-horizon filter, off by default here: on York Urban keeping those lines
  // (door frames, ground floors) cut the rotation errors over 5 degrees from 10% to 4%, and
  // kerbs and cars are outliers the consensus already rejects.
  bool drop_below_horizon = false;
  double horizon_margin_deg = 2.0;
  // Inlier threshold on the angle between the rotated façade direction and the segment's plane
  // (York Urban: 2 beat 1, 1.5 and 3; see sigma in VerticalOptions for why not pixel noise).
  double sigma_deg = 2.0;
  // The yaw correction searched, either side of the sensor heading.
  double max_correction_deg = 45.0;
  // Façade assignment is redone from several heading starts (the sensor may be 30 degrees off):
  // offsets -start_range_deg..start_range_deg in steps of start_step_deg.
  double start_range_deg = 30.0;
  double start_step_deg = 10.0;
  int max_lines = 150;  // the longest horizontal candidates
  // Hypothesis-histogram peaks evaluated with a full re-assignment. 4 rather than 8: the same
  // errors on 300 Heidelberg and Lower East Side scenes, a third less time.
  int max_peaks = 4;
  int min_inliers = 4;
  int refine_iterations = 3;
  // Consensus weights (MSAC score, hypothesis density): length^power.
  double score_weight_power = 1.0;
  // The sensor heading's 1-sigma error, degrees (0: no prior). The consensus of one group of
  // parallel lines cannot tell which façade orientation they lie on when the map offers several
  // within the search range (façades not square to each other, a sensor position that sees the
  // wrong ones); the peaks' consensus scores are then weighted by a Gaussian in the correction.
  double heading_prior_sigma_deg = 0.0;

  bool IsValid(std::string* error) const;
};

// A horizontal-line candidate in the gravity-aligned frame (camera rotated by R_v).
struct HorizontalLine {
  int index = -1;                                          // into the input segments
  Eigen::Vector3d plane_normal = Eigen::Vector3d::Zero();  // m = R_v n, unit
  // Viewing rays through the endpoints and the midpoint (R_v K^-1 p), for the facing test and
  // the ray casts that assign the segment to a façade.
  Eigen::Vector3d ray_a = Eigen::Vector3d::Zero();
  Eigen::Vector3d ray_mid = Eigen::Vector3d::Zero();
  Eigen::Vector3d ray_b = Eigen::Vector3d::Zero();
  double weight = 1.0;  // segment length
};

// One evaluated hypothesis of the consensus (a peak of the pair hypotheses, refined).
struct YawPeak {
  double correction_rad = 0.0;  // phi
  double score = 0.0;           // MSAC consensus
  int inliers = 0;
  // The outward normals of the façades each of YawEstimate::lines may lie on under phi (the
  // assignment the score was computed with).
  std::vector<std::vector<Eigen::Vector2d>> facade_normals;
  double prior = 1.0;  // the heading prior at correction_rad; peaks rank by score * prior
};

struct YawEstimate {
  bool found = false;
  std::string reason;
  double correction_rad = 0.0;  // phi: world_from_cam = Rz(phi) * R_v
  Eigen::Matrix3d world_from_cam = Eigen::Matrix3d::Identity();
  int candidates = 0;  // horizontal lines considered
  int hypotheses = 0;  // (segment, façade) pairs that gave a facing root within range
  int inliers = 0;
  double inlier_rms_deg = 0.0;
  std::vector<int> inlier_indices;  // into the input segments
  // The outward normal of the façade each inlier was explained by (parallel to the above).
  std::vector<Eigen::Vector2d> inlier_facade_normals;
  // For a later joint refinement (orientation.h): the horizontal candidates, the R_v they were
  // computed in, and every hypothesis evaluated, best first (peaks[0] is the estimate).
  std::vector<HorizontalLine> lines;
  Eigen::Matrix3d world_from_cam_v = Eigen::Matrix3d::Identity();
  std::vector<YawPeak> peaks;
};

// Eq. 7-8 for one pair: the facing root phi (radians, wrapped to (-pi, pi]), or nullopt when
// the pair is degenerate (the line's plane is horizontal or the façade direction lies in it
// for every phi).
std::optional<double> YawFromLineAndFacade(const HorizontalLine& line,
                                           const Eigen::Vector2d& facade_normal);
// Angle between the rotated façade direction and the line's plane, degrees.
double YawResidualDeg(const HorizontalLine& line, const Eigen::Vector2d& facade_normal, double phi);

// The horizontal candidates among `segments` (the filters above), in the frame of R_v.
std::vector<HorizontalLine> HorizontalLines(const std::vector<LineSegment>& segments,
                                            const PinholeCamera& camera,
                                            const Eigen::Matrix3d& world_from_cam_v,
                                            const YawOptions& options);

// The map-free core: each line comes with the outward normals (2D, ENU) of the façades it may
// lie on. Hypotheses from every (line, façade) pair, scored by inliers over all pairs, refined.
StatusOr<YawEstimate> SolveYaw(const std::vector<HorizontalLine>& lines,
                               const std::vector<std::vector<Eigen::Vector2d>>& facade_normals,
                               const Eigen::Matrix3d& world_from_cam_v, const YawOptions& options);

// The outward normal of the façade a viewing ray from the camera meets, or nullopt. The ray is
// a world-frame (ENU) direction; its horizontal part is what a 2D cast follows, and its
// elevation lets a caster with heights skip walls the ray passes over (a low building in front
// of a tall one). Wraps the map's façade index (core/map) or a test's synthetic façades.
using FacadeRayCast =
    std::function<std::optional<Eigen::Vector2d>(const Eigen::Vector3d& ray_in_world)>;

// With a map: segments are assigned to façades by 2D ray casts through their endpoints and
// midpoint, from several heading starts; every hypothesis is scored after re-assigning all lines
// under it, so a wrong start cannot win by explaining lines with façades it would not see.
StatusOr<YawEstimate> EstimateYawFromFacades(const std::vector<LineSegment>& segments,
                                             const PinholeCamera& camera,
                                             const Eigen::Matrix3d& world_from_cam_v,
                                             const FacadeRayCast& cast, const YawOptions& options);
// The same with casts from several viewpoints (the sensor position and points within its error):
// a line may lie on any façade one of them meets, so a sensor position metres off (behind a
// corner, inside a footprint) still offers the façades the camera really sees.
StatusOr<YawEstimate> EstimateYawFromFacades(const std::vector<LineSegment>& segments,
                                             const PinholeCamera& camera,
                                             const Eigen::Matrix3d& world_from_cam_v,
                                             const std::vector<FacadeRayCast>& casts,
                                             const YawOptions& options);

}  // namespace citypose
