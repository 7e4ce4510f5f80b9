#pragma once

// The one codec between the wire contract's JSON (proto/citypose/v1/localize.proto in its proto3
// JSON form) and the core types. The server, the tools and the client all read requests and
// write responses through it, so the contract is enforced in one place.
//
// Reading is strict and field-precise: every error names the field path and a reason
// (FIELD_OUT_OF_RANGE, REQUIRED_FIELD_MISSING, UNKNOWN_FIELD, ...). NaN and infinities (also as
// the proto3 JSON strings "NaN" / "Infinity") are rejected; unknown fields and unknown enum
// values are rejected, as protobuf's own JSON parser does, so a typo never silently does
// nothing. Like protobuf, both lowerCamelCase and snake_case field names are accepted, numbers
// may also be given as numeric strings, and `null` means "not given".

#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "core/estimate/localize_types.h"
#include "core/geo/camera.h"
#include "proto/api_error.h"

namespace citypose::wire {

// Intrinsics as the client gave them; resolved against the decoded image size by
// ResolveIntrinsics() because the defaults (principal point at the centre, a field of view)
// depend on it.
struct IntrinsicsSpec {
  std::optional<double> fx;
  std::optional<double> fy;
  std::optional<double> cx;
  std::optional<double> cy;
  std::optional<double> horizontal_fov_deg;
};

// A LocalizeRequest, validated: everything a LocalizeQuery needs except the decoded image and
// the absolute deadline (both are the caller's: it decodes the image on a worker and starts the
// clock when the request arrived).
struct LocalizeRequestData {
  std::string image;  // encoded JPEG/PNG bytes (base64-decoded); empty when not in the JSON
  IntrinsicsSpec intrinsics;
  SensorPose sensor;
  EstimateMode mode = EstimateMode::kPose;
  std::optional<int> deadline_ms;
  bool return_diagnostics = false;
};

enum class ImageField {
  kRequired,   // application/json: the request carries the base64 image
  kForbidden,  // multipart part "request": the image is its own part
  kOptional,   // scene files and tools: the image comes from elsewhere when absent
};

struct RequestParseOptions {
  ImageField image = ImageField::kRequired;
  int max_deadline_ms = 60000;  // options.deadlineMs above this is FIELD_OUT_OF_RANGE
  int max_json_depth = 32;      // deeper nesting is INVALID_JSON (no request needs more than 4)
};

// Parses and validates a LocalizeRequest JSON document.
ApiErrorOr<LocalizeRequestData> ParseLocalizeRequest(std::string_view json,
                                                     const RequestParseOptions& options);
// The same for an already parsed value (scene files embed a request under "request").
// `path_prefix` is prepended to field paths in errors ("request." for a scene file).
ApiErrorOr<LocalizeRequestData> ParseLocalizeRequestValue(const nlohmann::json& value,
                                                          const RequestParseOptions& options,
                                                          std::string_view path_prefix = "");

// The camera for an image of width x height pixels. Errors name intrinsics.* fields (e.g. a
// principal point outside the image, a field of view outside (0, 180)).
ApiErrorOr<PinholeCamera> ResolveIntrinsics(const IntrinsicsSpec& spec, int width, int height);

// What the response carries besides the estimator's result.
struct ResponseExtras {
  bool diagnostics = false;  // write "diagnostics"
  std::string request_id;
  int image_width = 0;
  int image_height = 0;
  // Stages measured by the caller (queue wait, decode, total), appended to the estimator's.
  std::vector<std::pair<std::string, double>> extra_timings_ms;
};

// LocalizeResponse JSON for a result and the sensor pose it started from.
std::string WriteLocalizeResponse(const LocalizeResult& result, const SensorPose& sensor,
                                  const ResponseExtras& extras);

// {"latitude", "longitude", "heightAboveGroundM", "orientation": {headingDeg, pitchDeg, rollDeg,
// quaternion}} — the Pose message, for tools that print poses.
nlohmann::json PoseToJson(const LatLon& position, double height_above_ground_m,
                          const Eigen::Matrix3d& world_from_cam);

// Standard or URL-safe base64, padding optional, no whitespace (what proto3 JSON accepts for
// bytes). Returns false on any other character or a bad length.
bool DecodeBase64(std::string_view text, std::string* out);
std::string EncodeBase64(std::string_view bytes);

}  // namespace citypose::wire
