#pragma once

// What citypose-client draws for an answer: the poses and the error ellipse of a
// LocalizeResponse (DESIGN.md §3) as the PoseOverlay of core/synth/pose_overlay.h, drawn over
// the buildings the server's GET /v1/buildings returns.

#include <nlohmann/json.hpp>

#include "core/base/status.h"
#include "core/synth/pose_overlay.h"

namespace citypose::client {

// "pose" and "sensorPose" (latitude, longitude, heightAboveGroundM, orientation.quaternion) and
// "quality" (status, confidence, horizontalAccuracyM, errorEllipse). InvalidArgument naming the
// field when one the overlay needs is missing or malformed.
StatusOr<PoseOverlay> PoseOverlayFromResponse(const nlohmann::json& response);

}  // namespace citypose::client
