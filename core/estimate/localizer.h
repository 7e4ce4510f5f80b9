#pragma once

// The estimator's one entry point (paper §3 end to end). The server's workers, citypose-localize
// and the evaluators all call Localize(); nothing else in core is meant to be called per request.
//
// Stages, each timed into LocalizeResult::timings_ms and separated by deadline / cancellation
// checks: validate -> map query -> line segments -> vertical (R_v) -> yaw (R_h) -> translation
// -> scoring. A stage that cannot improve on the sensor keeps the sensor's value and says so in
// `status` and `message`; only malformed input, missing coverage, deadline and cancellation are
// errors.

#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/estimate/localize_types.h"
#include "core/estimate/orientation.h"
#include "core/estimate/translation.h"
#include "core/vision/line_segments.h"

namespace citypose {

class CityMap;

struct LocalizerOptions {
  // Photos whose longer side exceeds this are resampled to it (with the intrinsics) before any
  // stage runs; 0 keeps every photo as it is. The stages' pixel parameters were tuned at 1024.
  int max_image_long_side = 1024;
  LineSegmentOptions lines;
  OrientationOptions orientation;
  // Radius of the map neighbourhood queried around the sensor position (façades for the yaw,
  // corners for the translation). The sensor can be 16 m off and façades are seen from 100 m+.
  double map_radius_m = 150.0;
  // The yaw stage assigns line segments to the façades visible from the sensor position; a GPS
  // fix metres off (behind a corner, inside a footprint) offers the wrong ones, and the
  // consensus then locks onto a heading 20-40 degrees off (Heidelberg: 4 of 100 scenes; from
  // the true position all four were within 2 degrees). The façades are also cast from
  // orientation_viewpoints points on a circle of this radius around the sensor position (0: the
  // sensor position only), so a segment may lie on any façade one of them sees. 6 m and 3
  // points: Heidelberg (200 scenes) rotation worse than the sensor 12 -> 4.5 %, Lower East Side
  // (300) 1.3 -> 0.7 %, for about 2.5 ms more in the yaw stage; 8 m or 6 points were no better.
  double orientation_viewpoint_radius_m = 6.0;
  int orientation_viewpoints = 3;
  // The yaw stage's hypotheses (YawEstimate::peaks) whose consensus score is at least this
  // share of the highest peak's (the raw consensus, before the heading prior) are searched by
  // the translation stage too, beside the orientation's answer; eq. 10 picks the heading with
  // the position (0: every peak; above 1: off). The yaw stage's own answer, peaks[0], is among
  // them when its raw score passes (the prior may have ranked it first): the joint refinement may
  // have turned up to 10 degrees away from it, and only headings more than twice max_yaw_change_deg
  // from one already searched are added (AlternativeHeadingOffsets, EstimateTranslation). Why:
  // where the map offers façades at several angles (Heidelberg's old town), the line consensus
  // sometimes settles on the wrong set, 5-27 degrees off, and the prior on the compass cannot tell;
  // the photo's façade layout can (16 of the 400 validation renders were more than 5 degrees off,
  // 15 of them Heidelberg; 9 of those are then within 1 m, and 1 answer within 5 degrees was turned
  // past it). The headings differ only about the vertical, so they share the upright view and are
  // scored on the same columns. Measured (citypose-eval-translation, Localize() within 1 / 2 / 4 m,
  // the 4 validation sets pooled, confidence not refitted): none 64.5 / 71.8 / 77.5 %, 0.5 66.0
  // / 73.3 / 78.3 %, every peak (0) 65.8 / 73.3 / 78.3 % for twice the scoring time (Heidelberg
  // median 45 against 21 ms); the sensor's own heading as one more was no better (65.8 / 72.5
  // / 77.5 %), nor were two fixed headings 6.5 degrees either side of the answer's (with the
  // refitted confidence: 65.3 / 73.5 / 79.5 % against 67.0 / 76.0 / 81.3 %).
  double alternative_heading_min_score_share = 0.5;
  // The heading prior of the yaw stage (YawOptions::heading_prior_sigma_deg): the request's
  // headingAccuracyDeg, not below min_heading_accuracy_deg (phones report optimistic figures),
  // or default_heading_accuracy_deg when the request has none (0: no prior then).
  double default_heading_accuracy_deg = 15.0;
  double min_heading_accuracy_deg = 5.0;
  // The same for the position fix (TranslationOptions::sensor_accuracy_m, which the confidence
  // measures the answer's offset from the sensor in): horizontalAccuracyM, not below
  // min_horizontal_accuracy_m, or default_horizontal_accuracy_m when absent.
  double default_horizontal_accuracy_m = 10.0;
  double min_horizontal_accuracy_m = 3.0;
  // The translation stage (issue 6). It needs p(façade) for the photo: without a provider (no
  // classifier configured) a kPose request keeps the sensor position and says so.
  TranslationOptions translation;
  FacadeProbabilityProvider facade_probability;

  bool IsValid(std::string* error) const;
};

// The headings LocalizerOptions::alternative_heading_min_score_share selects from the yaw
// stage's peaks, as offsets (radians, clockwise from north, wrapped to (-pi, pi]) from the
// heading of `world_from_cam`, the rotation the orientation stage returned. Empty when the yaw
// stage found nothing or the share is above 1.
std::vector<double> AlternativeHeadingOffsets(const OrientationEstimate& orientation,
                                              const Eigen::Matrix3d& world_from_cam,
                                              double min_score_share);

// Checks a query without running anything: InvalidArgument for an empty or non-8-bit image,
// intrinsics that are invalid or sized for another image, a sensor rotation that is not a
// rotation, or a position / height that is not finite and in range.
Status ValidateLocalizeQuery(const LocalizeQuery& query);

// Photo + intrinsics + sensor pose + map -> pose with a quality status and diagnostics.
// Errors: InvalidArgument (see ValidateLocalizeQuery, or invalid options), FailedPrecondition
// (no map coverage at the sensor position), DeadlineExceeded / Cancelled (query.deadline /
// query.cancelled, checked between stages), Internal (a bug or a library failure).
// Thread-safe: `map` is only read; concurrent calls need no locking.
StatusOr<LocalizeResult> Localize(const LocalizeQuery& query, const CityMap& map,
                                  const LocalizerOptions& options);

}  // namespace citypose
