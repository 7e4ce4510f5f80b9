// citypose-localize: one LocalizeRequest answered without HTTP (issues 4 and 6).
//
//   citypose-localize --map FILE --request REQ.json [--image IMG] [--overlay OUT.png]
//                     [--facade-model none|auto|FILE] [--pretty]
//
// Prints the LocalizeResponse JSON of DESIGN.md §3 on stdout and exits 0, or prints the error body
// the server would answer with (same JSON, same reasons) and exits 1; usage errors exit 2. It
// runs the server's own path on purpose, so a CLI answer reproduces a server answer: the map and
// the facade model are loaded by the server's CityMapBackend, the request is read by the wire
// codec, the photo goes through the same header budget check and decoder, and the response is
// written by the same writer. Only the transport (and the queue) is missing.
//
// REQ.json is a LocalizeRequest (with a base64 "image", or without one when --image is given)
// or a DESIGN.md §4 scene file {"request": ..., "truth": ..., "map": ...}, whose request is used
// and whose photo NAME.jpg / NAME.png next to it is found when --image is not given.

#include <Eigen/Core>
#include <algorithm>
#include <boost/program_options.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <memory>
#include <nlohmann/json.hpp>
#include <numbers>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "core/base/allocator.h"
#include "core/base/status.h"
#include "core/estimate/localize_types.h"
#include "core/estimate/position_uncertainty.h"
#include "core/geo/camera.h"
#include "core/geo/local_frame.h"
#include "core/synth/pose_overlay.h"
#include "proto/api_error.h"
#include "proto/image_decode.h"
#include "proto/localize_codec.h"
#include "server/city_map_backend.h"
#include "server/server_options.h"

namespace po = boost::program_options;
using nlohmann::json;

namespace citypose {
namespace {

using Clock = std::chrono::steady_clock;
using wire::ApiError;
using wire::ApiErrorOr;

struct CliOptions {
  std::string map_path;
  std::string request_path;
  std::string image_path;
  std::string overlay_path;
  std::string facade_model = "auto";
  bool pretty = false;
};

// The request and where its photo comes from.
struct LoadedRequest {
  wire::LocalizeRequestData data;
  std::string image_bytes;  // encoded JPEG/PNG
};

double Millis(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

std::string Dump(const std::string& one_line_json, bool pretty) {
  if (!pretty) return one_line_json;
  return json::parse(one_line_json).dump(2);
}

// stdout carries exactly one JSON document (the response or the error body) so scripts can
// parse it; stderr gets one human line saying what went wrong.
int PrintError(const ApiError& error, bool pretty) {
  std::cout << Dump(wire::WriteErrorJson(error), pretty) << "\n";
  std::cerr << "citypose-localize: " << error.status << ": " << error.message << "\n";
  return 1;
}

std::optional<std::string> ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) return std::nullopt;
  return bytes;
}

// NAME.jpg / NAME.png next to a scene file NAME.json (DESIGN.md §4), as the evaluator finds it.
std::optional<std::string> ScenePhotoPath(const std::string& scene_path) {
  std::filesystem::path base(scene_path);
  base.replace_extension();
  for (const char* ext : {".jpg", ".jpeg", ".png", ".JPG", ".JPEG", ".PNG"}) {
    const std::string candidate = base.string() + ext;
    if (std::error_code ec; std::filesystem::is_regular_file(candidate, ec)) return candidate;
  }
  return std::nullopt;
}

ApiErrorOr<LoadedRequest> LoadRequest(const CliOptions& cli) {
  const std::optional<std::string> text = ReadFile(cli.request_path);
  if (!text) {
    return ApiError::Make(404, "NOT_FOUND", "REQUEST_FILE_NOT_FOUND",
                          "cannot read --request " + cli.request_path);
  }
  wire::RequestParseOptions parse;
  parse.max_deadline_ms = server::ServerOptions{}.max_deadline_ms;
  // With --image the photo is a file, as in the server's multipart form: a second one in the
  // JSON would leave it unclear which was localized.
  parse.image = cli.image_path.empty() ? wire::ImageField::kRequired : wire::ImageField::kOptional;

  // A scene file nests the request; LocalizeRequest has no field "request", so its presence
  // tells the two apart. Anything that is not a JSON object goes to the codec, whose
  // INVALID_JSON error is the server's.
  const json doc = json::parse(*text, nullptr, /*allow_exceptions=*/false);
  const bool is_scene = doc.is_object() && doc.contains("request");
  std::string image_path = cli.image_path;
  if (is_scene && image_path.empty()) {
    // Scenes never carry the photo inline; it sits next to the JSON.
    parse.image = wire::ImageField::kOptional;
    if (std::optional<std::string> photo = ScenePhotoPath(cli.request_path)) image_path = *photo;
  }
  ApiErrorOr<wire::LocalizeRequestData> parsed =
      is_scene ? wire::ParseLocalizeRequestValue(doc["request"], parse, "request.")
               : wire::ParseLocalizeRequest(*text, parse);
  if (!parsed.ok()) return parsed.error();

  LoadedRequest out;
  out.data = std::move(parsed).value();
  if (!cli.image_path.empty() && !out.data.image.empty()) {
    return ApiError::InvalidArgument(
        "image", "CONFLICTING_FIELDS",
        "the request carries an \"image\" and --image gives another; give one of them");
  }
  if (!out.data.image.empty()) {
    out.image_bytes = std::move(out.data.image);
    out.data.image.clear();
  } else if (image_path.empty()) {
    return ApiError::InvalidArgument("image", "REQUIRED_FIELD_MISSING",
                                     "the scene " + cli.request_path +
                                         " has no photo next to it (NAME.jpg or NAME.png); "
                                         "give --image");
  } else if (std::optional<std::string> bytes = ReadFile(image_path)) {
    out.image_bytes = std::move(*bytes);
  } else {
    return ApiError::Make(404, "NOT_FOUND", "IMAGE_FILE_NOT_FOUND", "cannot read " + image_path,
                          "image");
  }
  return out;
}

// --- overlay --------------------------------------------------------------------------------

// The photo with the model outline from the sensor pose and from the estimate, a legend and a
// map inset (core/synth/pose_overlay.h). The model is the map round the sensor, as the
// estimator saw it.
Status WriteOverlay(const std::string& path, const server::CityMapBackend& backend,
                    const cv::Mat& photo, const PinholeCamera& camera, const SensorPose& sensor,
                    const LocalizeResult& result) {
  StatusOr<std::vector<Building>> buildings =
      backend.BuildingsWithin(sensor.position, kPoseOverlayBuildingsRadiusM);
  if (!buildings.ok()) return buildings.status();
  PoseOverlay overlay;
  overlay.sensor = {sensor.position, sensor.height_above_ground_m, sensor.world_from_cam};
  overlay.estimate = {result.position, result.height_above_ground_m, result.world_from_cam};
  if (result.position_correction != PositionCorrection::kFull && result.most_likely.has_value()) {
    overlay.unsure = OverlayPose{result.most_likely->position, result.height_above_ground_m,
                                 result.most_likely->world_from_cam};
  }
  const ErrorEllipse ellipse = EllipseFromCovariance(result.position_covariance);
  overlay.ellipse_semi_major_m = ellipse.semi_major_m;
  overlay.ellipse_semi_minor_m = ellipse.semi_minor_m;
  overlay.ellipse_major_axis_heading_deg = ellipse.major_axis_heading_deg;
  overlay.estimate_label =
      EstimateLegend(LocalizeStatusName(result.status), result.confidence, ellipse.semi_major_m);
  return WritePoseOverlay(path, photo, camera, *buildings, overlay);
}

// --- the request, the server's way ------------------------------------------------------------

int Run(const CliOptions& cli) {
  const Clock::time_point received = Clock::now();
  const server::ServerOptions server_defaults;

  server::CityMapBackendOptions backend_options;
  // As the server's auto (under the working directory), then the source tree's, so the tool
  // also finds the repository's CNN segmenter when run from a build directory.
  backend_options.facade_model =
      server::ResolveFacadeModel(cli.facade_model, {"", CITYPOSE_SOURCE_DIR});
  const std::string facade_model =
      backend_options.facade_model.empty() ? "none" : backend_options.facade_model;

  // The request first: a malformed one is answered without the seconds a big map takes.
  ApiErrorOr<LoadedRequest> request = LoadRequest(cli);
  if (!request.ok()) return PrintError(request.error(), cli.pretty);
  const wire::LocalizeRequestData& data = request->data;

  wire::DecodeOptions decode;
  decode.max_pixels = server_defaults.max_image_pixels;
  decode.max_side = server_defaults.max_image_side;
  if (auto header = wire::CheckImageBudget(request->image_bytes, decode); !header.ok()) {
    return PrintError(header.error(), cli.pretty);
  }

  StatusOr<std::unique_ptr<server::CityMapBackend>> backend =
      server::CityMapBackend::Load(cli.map_path, backend_options);
  if (!backend.ok()) {
    const Status& s = backend.status();
    const std::string what =
        "--map " + cli.map_path +
        (backend_options.facade_model.empty() ? "" : ", --facade-model " + facade_model);
    return PrintError(
        wire::ApiErrorFromStatus(Status(s.code(), "cannot load " + what + ": " + s.message())),
        cli.pretty);
  }
  if (Status coverage = (*backend)->CheckCoverage(data.sensor.position); !coverage.ok()) {
    return PrintError(wire::ApiErrorFromStatus(coverage, "NO_MAP_COVERAGE", "sensor"), cli.pretty);
  }
  // The server's clock starts when the request arrives; here the map load is not the
  // request's time, so it starts once the map is ready.
  const Clock::time_point start = Clock::now();
  const Clock::time_point deadline =
      start +
      std::chrono::milliseconds(data.deadline_ms.value_or(server_defaults.default_deadline_ms));

  wire::ImageHeader header;
  auto image = wire::DecodeImage(request->image_bytes, decode, &header);
  const Clock::time_point decoded = Clock::now();
  if (!image.ok()) return PrintError(image.error(), cli.pretty);
  auto camera = wire::ResolveIntrinsics(data.intrinsics, header.width, header.height);
  if (!camera.ok()) return PrintError(camera.error(), cli.pretty);

  LocalizeQuery query;
  query.image = std::move(image).value();
  query.camera = *camera;
  query.sensor = data.sensor;
  query.mode = data.mode;
  query.deadline = deadline;
  StatusOr<LocalizeResult> result = (*backend)->Localize(query);
  const Clock::time_point finished = Clock::now();
  if (!result.ok()) {
    return PrintError(
        wire::ApiErrorFromStatus(
            result.status(), wire::EstimatorReasonFor(result.status()),
            result.status().code() == StatusCode::kFailedPrecondition ? "sensor" : ""),
        cli.pretty);
  }

  // Before the response is printed: exit 0 must mean everything asked for was done.
  if (!cli.overlay_path.empty()) {
    if (Status s = WriteOverlay(cli.overlay_path, **backend, query.image, query.camera, data.sensor,
                                *result);
        !s.ok()) {
      return PrintError(wire::ApiErrorFromStatus(s, "OVERLAY_FAILED"), cli.pretty);
    }
  }

  wire::ResponseExtras extras;
  extras.diagnostics = data.return_diagnostics;
  extras.image_width = header.width;
  extras.image_height = header.height;
  // The server's stage names; "load" is the CLI's own (the map and model, once per run).
  extras.extra_timings_ms = {{"load", Millis(start - received)},
                             {"decode", Millis(decoded - start)},
                             {"estimate", Millis(finished - decoded)},
                             {"total", Millis(finished - start)}};
  std::cout << Dump(wire::WriteLocalizeResponse(*result, data.sensor, extras), cli.pretty) << "\n";
  return 0;
}

int Main(int argc, char** argv) {
  CliOptions cli;
  po::options_description flags(
      "citypose-localize: the LocalizeResponse JSON (DESIGN.md §3) for one request, without HTTP,\n"
      "by the code the server runs. Errors print the server's error body and exit 1.\n\n"
      "usage: citypose-localize --map FILE --request REQ.json [--image IMG] [--overlay OUT.png]\n"
      "                         [--facade-model none|auto|FILE] [--pretty]\n\nFlags");
  // clang-format off
  flags.add_options()
      ("help,h", "print this help and exit")
      ("map", po::value(&cli.map_path)->required(),
       ".osm / .osm.pbf / .geojson or a map pack from citypose-mapbuild (as citypose-server)")
      ("request", po::value(&cli.request_path)->required(),
       "LocalizeRequest JSON (with a base64 \"image\", or without when --image is given), or a "
       "DESIGN.md §4 scene file (its \"request\"; the photo NAME.jpg/.png next to it)")
      ("image", po::value(&cli.image_path), "the photo (JPEG or PNG), when not in the request")
      ("overlay", po::value(&cli.overlay_path),
       "write the photo with the model outline from the sensor pose (red) and from the estimate "
       "(blue), a legend and a map inset (PNG)")
      ("facade-model", po::value(&cli.facade_model)->default_value(cli.facade_model),
       "segmenter for p(facade), which the translation stage needs: a model file (.onnx: the CNN "
       "segmenter, else the patch classifier), 'auto' (the server's default: "
       "models/cnn_segmenter.onnx under the working directory, else the source tree's) or "
       "'none' (positions are kept, POSE answers ORIENTATION_ONLY)")
      ("pretty", po::bool_switch(&cli.pretty), "indent the JSON");
  // clang-format on
  po::variables_map vm;
  try {
    po::store(po::command_line_parser(argc, argv).options(flags).run(), vm);
    if (vm.count("help")) {
      std::cout << flags << "\n";
      return 0;
    }
    po::notify(vm);
  } catch (const po::error& e) {
    std::cerr << "citypose-localize: " << e.what() << "\n\n" << flags << "\n";
    return 2;
  }
  return Run(cli);
}

}  // namespace
}  // namespace citypose

int main(int argc, char** argv) {
  citypose::KeepLargeBuffersInHeap();
  return citypose::Main(argc, argv);
}
