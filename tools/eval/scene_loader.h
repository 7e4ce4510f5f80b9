#pragma once

// Reads evaluation scenes in the format of DESIGN.md §4, whoever wrote them:
//   NAME.jpg | NAME.png   the photo
//   NAME.json             {"request": LocalizeRequest without "image", "truth": {...}, "map":
//   "..."} NAME_label.png        optional class ids
// The request goes through the wire codec (proto/localize_codec.h), so a scene is read exactly
// as the server would read the same request; fields other tools add (e.g. "synth") are ignored.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/estimate/localize_types.h"
#include "core/geo/camera.h"
#include "core/geo/local_frame.h"

namespace citypose::eval {

struct TruthPose {
  LatLon position;
  double height_above_ground_m = kDefaultCameraHeightM;
  Eigen::Matrix3d world_from_cam = Eigen::Matrix3d::Identity();  // ENU at `position`
};

struct EvalScene {
  std::string name;
  std::string json_path;
  std::string image_path;
  std::string label_path;  // empty when the scene has no label image
  std::string map_name;    // "map" of the scene file; empty when absent
  cv::Mat image;           // 8-bit BGR (empty when loaded with load_image = false)
  PinholeCamera camera;
  SensorPose sensor;
  EstimateMode mode = EstimateMode::kPose;
  TruthPose truth;
};

// Scene names in `dir`: every NAME.json, sorted by name. NotFound when `dir` is not a directory.
StatusOr<std::vector<std::string>> ListScenes(const std::string& dir);

struct SceneLoadOptions {
  // Decode the photo (false: read only its header for the intrinsics, for listing and checks).
  bool load_image = true;
  int64_t max_pixels = 50'000'000;
};

// Loads NAME from `dir`. Errors name the scene file and what is wrong: NotFound (no JSON, no
// photo), InvalidArgument (broken JSON, a request the codec refuses, missing or bad truth, an
// undecodable photo).
StatusOr<EvalScene> LoadScene(const std::string& dir, const std::string& name,
                              const SceneLoadOptions& options = {});

}  // namespace citypose::eval
