#include "tools/eval/scene_loader.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/geo/rotation.h"
#include "proto/image_decode.h"
#include "proto/localize_codec.h"

namespace citypose::eval {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

StatusOr<std::string> ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return NotFoundError("cannot open " + path.string());
  std::ostringstream s;
  s << in.rdbuf();
  if (in.bad()) return DataLossError("cannot read " + path.string());
  return s.str();
}

std::string ApiErrorText(const wire::ApiError& e) {
  std::string field;
  for (const wire::ErrorDetail& d : e.details) {
    if (!d.field.empty()) field = " (" + d.field + ")";
  }
  return e.message + field;
}

// A finite number under `key`, or an error naming "truth.<key>".
Status GetNumber(const json& object, const char* key, const std::string& path, double* out) {
  const auto it = object.find(key);
  if (it == object.end() || it->is_null()) {
    return InvalidArgumentError(path + key + " is missing");
  }
  if (!it->is_number() || !std::isfinite(it->get<double>())) {
    return InvalidArgumentError(path + key + " must be a finite number");
  }
  *out = it->get<double>();
  return Status::Ok();
}

Status ParseTruth(const json& j, TruthPose* truth) {
  if (!j.is_object()) return InvalidArgumentError("truth is missing or not an object");
  Status s = GetNumber(j, "latitude", "truth.", &truth->position.lat);
  if (s.ok()) s = GetNumber(j, "longitude", "truth.", &truth->position.lon);
  if (!s.ok()) return s;
  if (!IsValidLatLon(truth->position.lat, truth->position.lon)) {
    return InvalidArgumentError("truth.latitude/longitude out of range");
  }
  if (j.contains("heightAboveGroundM") && !j["heightAboveGroundM"].is_null()) {
    s = GetNumber(j, "heightAboveGroundM", "truth.", &truth->height_above_ground_m);
    if (!s.ok()) return s;
  }
  const auto o = j.find("orientation");
  if (o == j.end() || !o->is_object()) {
    return InvalidArgumentError("truth.orientation is missing or not an object");
  }
  // Like the request, truth may give a quaternion (world_from_cam) instead of angles.
  if (const auto q = o->find("quaternion"); q != o->end() && q->is_object()) {
    QuaternionWxyz wxyz;
    s = GetNumber(*q, "w", "truth.orientation.quaternion.", &wxyz.w);
    if (s.ok()) s = GetNumber(*q, "x", "truth.orientation.quaternion.", &wxyz.x);
    if (s.ok()) s = GetNumber(*q, "y", "truth.orientation.quaternion.", &wxyz.y);
    if (s.ok()) s = GetNumber(*q, "z", "truth.orientation.quaternion.", &wxyz.z);
    if (!s.ok()) return s;
    if (!RotationFromQuaternion(wxyz, &truth->world_from_cam)) {
      return InvalidArgumentError("truth.orientation.quaternion has zero norm");
    }
    return Status::Ok();
  }
  HeadingPitchRoll hpr;
  s = GetNumber(*o, "headingDeg", "truth.orientation.", &hpr.heading_deg);
  if (s.ok()) s = GetNumber(*o, "pitchDeg", "truth.orientation.", &hpr.pitch_deg);
  if (s.ok()) s = GetNumber(*o, "rollDeg", "truth.orientation.", &hpr.roll_deg);
  if (!s.ok()) return s;
  truth->world_from_cam = WorldFromCamFromHeadingPitchRoll(hpr);
  return Status::Ok();
}

}  // namespace

StatusOr<std::vector<std::string>> ListScenes(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return NotFoundError(dir + " is not a directory");
  std::vector<std::string> names;
  for (const fs::directory_entry& e : fs::directory_iterator(dir, ec)) {
    if (e.path().extension() == ".json" && e.is_regular_file(ec)) {
      names.push_back(e.path().stem().string());
    }
  }
  if (ec) return NotFoundError("cannot list " + dir + ": " + ec.message());
  std::sort(names.begin(), names.end());
  return names;
}

StatusOr<EvalScene> LoadScene(const std::string& dir, const std::string& name,
                              const SceneLoadOptions& options) {
  EvalScene scene;
  scene.name = name;
  const fs::path base = fs::path(dir) / name;
  scene.json_path = base.string() + ".json";
  StatusOr<std::string> text = ReadFile(scene.json_path);
  if (!text.ok()) return text.status();
  // Parse without exceptions so a broken file is one error line, not an abort.
  const json j = json::parse(*text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return InvalidArgumentError(scene.json_path + ": not valid JSON");
  if (!j.is_object()) return InvalidArgumentError(scene.json_path + ": not a JSON object");
  if (const auto m = j.find("map"); m != j.end() && m->is_string()) {
    scene.map_name = m->get<std::string>();
  }
  const auto request = j.find("request");
  if (request == j.end()) return InvalidArgumentError(scene.json_path + ": request is missing");
  wire::RequestParseOptions parse_options;
  parse_options.image = wire::ImageField::kOptional;
  wire::ApiErrorOr<wire::LocalizeRequestData> data =
      wire::ParseLocalizeRequestValue(*request, parse_options, "request.");
  if (!data.ok()) {
    return InvalidArgumentError(scene.json_path + ": " + ApiErrorText(data.error()));
  }
  const auto truth = j.find("truth");
  if (Status s = ParseTruth(truth == j.end() ? json() : *truth, &scene.truth); !s.ok()) {
    return InvalidArgumentError(scene.json_path + ": " + s.message());
  }
  scene.sensor = data->sensor;
  scene.mode = data->mode;

  for (const char* ext : {".jpg", ".jpeg", ".png", ".JPG", ".PNG"}) {
    std::error_code ec;
    if (fs::is_regular_file(base.string() + ext, ec)) {
      scene.image_path = base.string() + ext;
      break;
    }
  }
  if (scene.image_path.empty()) {
    return NotFoundError(scene.json_path + ": no photo " + name + ".jpg or " + name + ".png");
  }
  if (std::error_code ec; fs::is_regular_file(base.string() + "_label.png", ec)) {
    scene.label_path = base.string() + "_label.png";
  }
  StatusOr<std::string> bytes = ReadFile(scene.image_path);
  if (!bytes.ok()) return bytes.status();
  wire::DecodeOptions decode_options;
  decode_options.max_pixels = options.max_pixels;
  wire::ImageHeader header;
  if (options.load_image) {
    wire::ApiErrorOr<cv::Mat> image = wire::DecodeImage(*bytes, decode_options, &header);
    if (!image.ok()) {
      return InvalidArgumentError(scene.image_path + ": " + ApiErrorText(image.error()));
    }
    scene.image = std::move(image).value();
  } else {
    wire::ApiErrorOr<wire::ImageHeader> h = wire::CheckImageBudget(*bytes, decode_options);
    if (!h.ok()) return InvalidArgumentError(scene.image_path + ": " + ApiErrorText(h.error()));
    header = *h;
  }
  wire::ApiErrorOr<PinholeCamera> camera =
      wire::ResolveIntrinsics(data->intrinsics, header.width, header.height);
  if (!camera.ok()) {
    return InvalidArgumentError(scene.json_path + ": " + ApiErrorText(camera.error()));
  }
  scene.camera = *camera;
  return scene;
}

}  // namespace citypose::eval
