#pragma once

// A LocalizeRequest (DESIGN.md §3) for one photo, from what the photo's metadata says
// (photo_metadata.h), what an existing request file says, and what the user says on the command
// line, in rising precedence. The result is validated by the server's own codec before it is
// sent, so a request the server would refuse is refused here, with the server's message.

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "client/photo_metadata.h"
#include "core/base/status.h"
#include "core/geo/camera.h"

namespace citypose::client {

// Values the user gives explicitly; each wins over the request file and the photo. The photo's
// accuracies are only used with the photo's own position and heading.
struct RequestOverrides {
  std::optional<double> latitude_deg;
  std::optional<double> longitude_deg;
  std::optional<double> height_above_ground_m;
  std::optional<double> heading_deg;
  std::optional<double> pitch_deg;
  std::optional<double> roll_deg;
  std::optional<double> horizontal_accuracy_m;
  std::optional<double> heading_accuracy_deg;
  // Pixels of the photo as given (turned upright when its EXIF orientation says so; the client
  // scales it when it resizes the photo); fy = fx, principal point centred.
  std::optional<double> fx;
  std::optional<double> horizontal_fov_deg;
  std::optional<std::string> estimate;  // "POSE" or "ORIENTATION"
  std::optional<int> deadline_ms;
  bool return_diagnostics = false;
};

// Gravity in the camera's axes (x right, y down, z forward) from an accelerometer reading in
// the device's axes (photo_metadata.h), for the back camera of a phone whose photo is stored
// upright (the Mapillary app writes its photos upright, EXIF orientation 1): the optical axis
// is the device's -z, and the image's down is whichever of the device's +-x, +-y is nearest to
// gravity in the screen plane (the phone was held in that portrait or landscape orientation).
// Nullopt when gravity is (nearly) along the optical axis: phone held flat, no upright side.
std::optional<Eigen::Vector3d> DownInCamFromDevice(const Eigen::Vector3d& down_in_device);

// The 35 mm equivalent focal length as pixels of a width x height image: 35 mm film is 36 mm
// wide, and phones state the equivalent for the long side (OpenSfM's prior does the same).
double FocalPixelsFrom35mm(double focal_length_35mm, int width, int height);

struct PhotoRequest {
  // The LocalizeRequest without "image": the multipart "request" part, or, with the image
  // added as base64, the application/json body.
  nlohmann::json request;
  // Where each value came from ("sensor.latitude: EXIF GPSLatitude"), and the photo's notes.
  std::vector<std::string> provenance;
  PinholeCamera camera;  // the intrinsics as the server will resolve them for this image
};

// `base`: a LocalizeRequest or a DESIGN.md §4 scene file (its "request"), or null. `width` and
// `height`: the uploaded image's, after any EXIF rotation. Fails (InvalidArgument, naming the
// value and how to give it) when the position, the heading or the intrinsics are known from
// nowhere, or when the server's codec refuses the result.
StatusOr<PhotoRequest> BuildLocalizeRequest(const PhotoMetadata& photo, int width, int height,
                                            const nlohmann::json* base,
                                            const RequestOverrides& overrides);

// Replaces the request's intrinsics by `camera`'s, given explicitly (fx, fy, cx, cy): for an
// image the client resized before sending (PinholeCamera::Scaled maps the pixel centres the way
// cv::resize does).
void UseIntrinsics(const PinholeCamera& camera, PhotoRequest* request);

}  // namespace citypose::client
