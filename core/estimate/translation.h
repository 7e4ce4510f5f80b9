#pragma once

// The translation stage (paper §3.2): with the rotation from the orientation stage, the
// camera's ground-plane position (height fixed above the ground) and a small yaw correction.
//
//   1. upright view of the photo (upright_rectification.h);
//   2. candidate columns: vertical building edges (column_evidence.h);
//   3. from the sensor position and six starts on a 12.5 m circle around it (paper §3.3): the
//      corners visible from each start, every column pair x corner pair solved with eq. 9 and
//      cheaply rejected (translation_hypotheses.h);
//   4. every hypothesis (and the starts themselves, and a grid over the search disc) scored by
//      eq. 10 (pose_scorer.h) on a coarse column subset; the best distinct ones rescored on all
//      scored columns;
//   5. pattern search on position and yaw on the likelihood from the best few; most likely wins.
//
// The seven starts share one scorer and one hypothesis list per heading (duplicates removed),
// which is the same as running the pipeline from each start and keeping the most likely result,
// without scoring a hypothesis twice. Alternative headings (EstimateTranslation below) share the
// upright view, the column evidence and the scorer; each has its own hypotheses.
//
// Confidence: the probability that the winner is within 2 m, from the likelihood margin to the
// best hypothesis farther than runner_up_separation_m from it (or searched from another
// heading) and a few other quantities of the
// answer (translation_confidence.h), fitted on rendered scenes. Below min_confidence the stage
// says it is unsure and the caller keeps the sensor position.

#include <Eigen/Core>
#include <functional>
#include <map>
#include <opencv2/core/mat.hpp>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "core/base/status.h"
#include "core/estimate/column_evidence.h"
#include "core/estimate/pose_scorer.h"
#include "core/estimate/position_uncertainty.h"
#include "core/estimate/translation_confidence.h"
#include "core/estimate/translation_hypotheses.h"
#include "core/estimate/upright_rectification.h"
#include "core/geo/camera.h"
#include "core/map/local_map.h"

namespace citypose {

// The classifier's output the translation stage needs, in photo pixels.
//
// `facade` is the probability that the 2.5D model covers the pixel, which is not quite
// p(façade): trees, people and cars hide façades and open sky alike, and the map knows none
// of them, so their mass is uninformative. Providers should pass
// p(façade) + occluder_share * (p(vegetation) + p(other)), occluder_share ~ 0.5: with plain
// p(façade) a tree in front of the true façade votes for any pose that puts sky there
// (measured: 4 of 30 Lower East Side scenes lost to trees this way).
//
// A horizon prior was measured and not kept: in the upright view, with ground impossible more
// than 1 deg above the horizon and sky more than 1 deg below it, p divided by 1 - lambda
// p(ground) or 1 - lambda p(sky) there. On the 400 validation renders (citypose-eval-translation,
// the 4 sets pooled) lambda = 1 gave 76.2 / 83.2 / 87.0 % at the true rotation and 66.2 / 75.8 /
// 82.0 % for Localize() within 1 / 2 / 4 m, lambda = 0.5 75.8 / 83.0 / 87.0 and 67.0 / 76.2 /
// 82.5 %, against 76.5 / 82.8 / 86.8 and 67.5 / 76.2 / 82.5 %. Likely why (not measured): the
// classifier's errors on them are confusions the horizon allows (wall feet against the
// pavement, both below it).
struct FacadeProbabilityMap {
  cv::Mat facade;       // CV_32FC1, see above (windows and doors count as façade), photo size
  cv::Mat window_mask;  // CV_8UC1, non-zero on windows; may be empty
};

// Produces the map for a photo (the segmenter, or a label image in tests and evaluations).
using FacadeProbabilityProvider = std::function<StatusOr<FacadeProbabilityMap>(const cv::Mat&)>;

struct TranslationOptions {
  // The map neighbourhood the scorer needs: every building the photo may show. Photos along an
  // avenue see façades 300 m away; a model without them scores the truth as "sky there".
  double map_radius_m = 400.0;
  UprightOptions upright;
  ColumnEvidenceOptions columns;
  TranslationHypothesisOptions hypotheses;
  PoseScorerOptions scorer;
  int num_circle_starts = 6;
  double start_circle_radius_m = 12.5;
  // Screening: every hypothesis on every coarse_stride-th scored column.
  int coarse_stride = 4;
  int max_screened = 8000;  // per heading: hypotheses beyond this (weakest column pairs) dropped
  // Eq. 9 hypotheses of one heading in the same hypothesis_merge_m square are one: the one with
  // the strongest column pair stays. Why: where a photo has many candidate columns and corners,
  // tens of thousands of pairs solve to positions centimetres apart (one wall's corners against
  // neighbouring columns), each costing a pre-screen; the refinement (refine_step_m) moves
  // farther than this anyway. 0.25 m on the 400 validation renders (citypose-eval-translation):
  // the same answers within a few centimetres but one (Heidelberg, 9.9 m kept -> 5.6 m
  // localized), at the true rotation and in Localize() the same shares within 1 / 2 / 4 m, 40-50 %
  // fewer hypotheses in the scenes with the most; with the lazy CastColumns, Heidelberg's
  // scoring p95 41-46 % lower (README.md). Squares, not a radius: two hypotheses 1 mm apart
  // across a square's edge both stay, which costs a pre-screen and no answer. 0: off.
  double hypothesis_merge_m = 0.25;
  // Above prescreen_keep hypotheses, all are first scored on every prescreen_stride-th scored
  // column and only the prescreen_keep most likely go on to the screening: bounds the stage's
  // p95 (a photo with many corners and columns yields thousands of hypotheses).
  // Screening (not rescoring or refinement) sees only the façades this close to the sensor
  // position (plus the search radius): the scoring stage's cost is per façade, per hypothesis.
  double screening_distance_m = 150.0;
  int prescreen_stride = 16;
  int prescreen_keep = 1500;
  // Grid starts: positions every grid_spacing_m over the search disc (outside the buildings,
  // min_wall_clearance_m off the walls) compete with the eq. 9 hypotheses; the grid_keep most
  // likely on every prescreen_stride-th column are screened with them. Why: eq. 9 needs two
  // candidate columns on the right corners, and where the classifier's edges are off (trees,
  // single walls) the truth was never hypothesised; at the true rotation 17 of 100 Lower East
  // Side validation scenes scored better at the truth than at the answer. 2 m is inside the
  // refinement's basin: there, most likely within 1 / 2 / 4 m 56 / 70 / 77 -> 68 / 79 / 82 %
  // (1.5 m: the same, for 14 ms more), for about 12 ms of one core. 0: off. grid_keep 100 and
  // 400 gave the same answers on the validation scenes (LES and Heidelberg, 100 each). With
  // several heading hypotheses the best grid_keep x headings over all of them are kept.
  double grid_spacing_m = 2.0;
  int grid_keep = 100;
  // Distinct hypotheses (farther apart than distinct_m) rescored on all scored columns, and
  // how many of those are refined. 8 of 24 rather than 3 of 12: on 100 Manhattan renders
  // (label oracle) 62/73/78 % within 1/2/4 m instead of 58/68/76 %, for ~40 ms more CPU.
  int num_rescored = 24;
  int num_refined = 8;
  double distinct_m = 1.5;
  // Pattern search on (x, y, yaw): initial and final steps, and a cap on evaluations. Moves
  // along the valley of a sideways step and a yaw turn that keeps the façades' median depth at
  // the same bearing were added and measured, and not kept: with the classifier, at the true
  // rotation, most likely within 1 m 73 -> 68 % (100 Lower East Side validation renders), and
  // Localize() 59 / 72 / 76 -> 59 / 69 / 74 % within 1 / 2 / 4 m.
  double refine_step_m = 0.5;
  double refine_min_step_m = 0.04;
  double refine_yaw_step_deg = 0.4;
  double refine_min_yaw_step_deg = 0.03;
  int refine_max_evaluations = 200;
  // Restarts around the winner: after the refinement, the pattern search runs again from
  // restart_directions points on a circle of restart_radius_m around the best pose, and the
  // best on all scored columns wins. Why: the axis-aligned search stops in local optima a metre
  // or two from the truth, where a near building's edges move fast with the position. With
  // label images at the true rotation (citypose-eval-translation, 100 Heidelberg validation
  // scenes) the search had missed a better-scoring truth in 17 scenes (most likely within
  // 1 / 2 / 4 m 79 / 93 / 96 %); with 6 restarts at 1.5 m 92 / 95 / 96 % (16 restarts at 1
  // and 2 m: 94 / 95 / 97 %; a larger first step instead: worse). With the patch classifier
  // the likelihood itself is the limit: Localize()'s answers within 1 m 49 -> 56 % (Lower East
  // Side validation), 54 -> 57 % (Heidelberg) before the confidence was refitted for the new
  // search (57 and 60 % after), for 12 ms of one core at the median.
  // 0 directions: off.
  double restart_radius_m = 1.5;
  int restart_directions = 6;
  // Refinement scores every refine_stride-th scored column (then the result on all of them).
  int refine_stride = 2;
  // The refinement's yaw range. 5 deg instead of 3 left the 400 validation renders' answers
  // where they were (Localize() within 1 / 2 / 4 m 67.2 / 76.0 / 83.2 % against 67.5 / 76.2 /
  // 82.5 %, citypose-eval-translation, the 4 sets pooled), though the heading the stage is given
  // is 1 deg or more off in about a fifth of them.
  double max_yaw_change_deg = 3.0;
  // Residual pitch/roll of the orientation stage, refined as a row shift and slope of the
  // model intervals (PoseScorer::Score) and folded into the returned rotation. Off: 0 steps.
  double refine_tilt_step_deg = 0.3;
  double refine_min_tilt_step_deg = 0.02;
  double max_tilt_change_deg = 3.0;
  // The best hypothesis this far from the winner (or from another heading hypothesis) is the
  // runner-up of the confidence's margin.
  double runner_up_separation_m = 3.0;
  // A candidate column agrees with the winner when a model edge is this close (share of the
  // image width: 1 % is 10 px at 1024).
  double edge_agreement_tolerance = 0.01;
  // The fix's reported 1-sigma horizontal accuracy (the localizer sets it per request): how far
  // the answer may plausibly be from the sensor position, for the confidence.
  double sensor_accuracy_m = 10.0;
  // The answer's quantities -> a confidence; depends on the p(façade) source (see
  // translation_confidence.h). The default is the label-image oracle's.
  TranslationConfidenceCalibration confidence;
  // The answer's error ellipse (position_uncertainty.h): eq. 10 is sampled this far either side
  // of the winner (a sample inside a building is replaced by its mirror through the winner).
  // 1 m gave the errors of the 272 right answers of the 350 fitting renders (measured with the
  // previous, smaller segmenter forests) a higher likelihood
  // under their ellipses than 0.25, 0.5 or 2 m: smaller steps see the likelihood's
  // column-discretisation ripples, larger ones leave the peak. The calibration depends on the
  // p(façade) source, like the confidence's.
  double uncertainty_step_m = 1.0;
  PositionUncertaintyCalibration uncertainty;
  // Unsure answers on a ridge of eq. 10 still correct the sensor position across it
  // (position_uncertainty.h): TranslationEstimate::ridge.
  RidgeCorrectionOptions ridge;

  bool IsValid(std::string* error) const;
};

struct TranslationEstimate {
  bool localized = false;  // confident enough to replace the sensor position
  Eigen::Vector2d position = Eigen::Vector2d::Zero();  // most likely (ENU), even when unsure
  double yaw_correction_rad = 0.0;    // added to the input heading (clockwise from north)
  double pitch_correction_rad = 0.0;  // residual tilt found by the refinement
  double roll_correction_rad = 0.0;
  Eigen::Matrix3d world_from_cam = Eigen::Matrix3d::Identity();  // input with the yaw applied
  double log_likelihood = 0.0;  // eq. 10 of the winner (full-image estimate)
  double runner_up_log_likelihood = 0.0;
  double sensor_log_likelihood = 0.0;  // at the sensor position with the input rotation
  double margin_per_column = 0.0;
  // (PoseScorer::UpperBound() - log_likelihood) / width: what the winner leaves unexplained.
  double deficit_per_column = 0.0;
  // Share of the candidate columns within edge_agreement_tolerance of a model edge at the winner.
  double edge_agreement = 0.0;
  double confidence = 0.0;
  // -H of eq. 10 at the winner in (east, north), nats per m^2 (position_uncertainty.h), and the
  // covariance of `position` it gives (m^2); sensor_accuracy_m^2 I when nothing was scored.
  Eigen::Matrix2d curvature = Eigen::Matrix2d::Zero();
  Eigen::Matrix2d position_covariance = Eigen::Matrix2d::Identity();
  // When not localized: the sensor position corrected across a ridge of eq. 10, if the
  // confidence is at least ridge.min_confidence and -H is one (CorrectAcrossRidge).
  RidgeCorrection ridge;
  std::string message;
  std::vector<std::pair<std::string, double>> timings_ms;
  std::map<std::string, double> counters;  // candidateColumns, cornerCandidates, hypotheses...
};

// Budget check between substages: returns non-OK (DeadlineExceeded / Cancelled) to stop.
using BudgetCheck = std::function<Status(const char* next_stage)>;

// `photo`: 8-bit grey/BGR/BGRA of camera's size; `probability` in photo pixels;
// `world_from_cam` the estimated rotation; the camera is camera_height_m above the ground at
// `sensor_position` (ENU of `map`). Errors: InvalidArgument (options, sizes), the budget
// check's status. A photo without usable evidence is not an error: localized = false, message.
// `alternative_heading_offsets_rad`: other headings to search besides world_from_cam's (added to
// its heading, clockwise from north; LocalizerOptions::alternative_heading_min_score_share says
// where they come from). Each is searched like the input's, with hypotheses and grid starts of
// its own; those not finite, more than 45 degrees from the input's (offsets wrapped) or within
// twice max_yaw_change_deg of one before them are dropped; the winner's
// yaw correction may then be any of them plus the refinement's.
StatusOr<TranslationEstimate> EstimateTranslation(
    const cv::Mat& photo, const FacadeProbabilityMap& probability, const PinholeCamera& camera,
    const Eigen::Matrix3d& world_from_cam, double camera_height_m,
    const Eigen::Vector2d& sensor_position, const LocalMap& map, const TranslationOptions& options,
    const BudgetCheck& check_budget = nullptr,
    std::span<const double> alternative_heading_offsets_rad = {});

// The map and window mask from a DESIGN.md §4 label image (tests and evaluations without a
// classifier): façade and window pixels get p_facade, sky and ground 1 - p_facade, and the
// classes the model cannot predict (other: people, cars, poles; vegetation; roofs) 0.5.
FacadeProbabilityMap FacadeProbabilityFromLabels(const cv::Mat& labels, double p_facade = 0.9);

}  // namespace citypose
