// citypose-client: sends one photo to a citypose server and prints the corrected pose.
//
// The sensor pose comes from the photo itself where it can (EXIF GPS, heading and focal length;
// the Mapillary app's compass and accelerometer), from a request file, and from flags, in
// rising precedence. --dry-run prints the request instead of sending it, so the same request
// can be sent with curl; --overlay draws the answer. Exit status: 0 the server answered 200;
// 1 it answered an error; 2 usage or a request that cannot be built; 3 the server could not be
// reached, timed out or did not answer as a citypose server; 4 answered, but the overlay could
// not be drawn.

#include <algorithm>
#include <boost/program_options.hpp>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "client/answer_overlay.h"
#include "client/localize_client.h"
#include "client/photo_metadata.h"
#include "client/sensor_from_photo.h"
#include "core/base/command_line.h"
#include "core/estimate/localizer.h"
#include "core/synth/pose_overlay.h"
#include "proto/geojson_buildings.h"
#include "proto/image_decode.h"

namespace {

namespace po = boost::program_options;
using nlohmann::json;
using namespace citypose;

constexpr char kUsage[] =
    "citypose-client: sends a photo to a citypose server (POST /v1/localize) and prints the\n"
    "LocalizeResponse JSON; a one-line summary goes to stderr.\n\n"
    "usage: citypose-client PHOTO [--server URL] [--request REQ.json] [--lat D --lon D]\n"
    "                       [--heading D] [--pitch D] [--roll D] [--fx PX | --hfov D] ...\n\n"
    "The sensor pose is read from the photo's EXIF (GPS position and accuracy, GPSImgDirection,\n"
    "FocalLengthIn35mmFilm, and the Mapillary app's compass and accelerometer), then from\n"
    "--request, then from the flags, each overriding the one before. --explain says where each\n"
    "value came from. Exit status: 0 answered (HTTP 200), 1 the server refused (its error is\n"
    "printed), 2 usage or an incomplete request, 3 the server could not be reached in time\n"
    "or did not answer as a citypose server, 4 answered but --overlay could not be drawn.\n\n"
    "Flags";

bool ReadFile(const std::string& path, std::string* out) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::ostringstream ss;
  ss << in.rdbuf();
  *out = ss.str();
  return static_cast<bool>(in) || in.eof();
}

template <typename T>
std::optional<T> Optional(const po::variables_map& vm, const char* name) {
  if (vm.count(name) == 0) return std::nullopt;
  return vm[name].as<T>();
}

// "LOCALIZED (confidence 0.99): 40.7203120, -73.9890120, heading 131.2, pitch 4.1, roll -0.9;
// moved 6.2 m, turned 1.3 deg; +-0.37 m (1 sigma); 212 ms"
std::string Summary(const json& response, double elapsed_ms) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  const json& quality = response.value("quality", json::object());
  const json& pose = response.value("pose", json::object());
  const json& orientation = pose.value("orientation", json::object());
  const json& correction = response.value("correction", json::object());
  s << quality.value("status", "?");
  s.precision(2);
  s << " (confidence " << quality.value("confidence", 0.0) << "): ";
  s.precision(7);
  s << pose.value("latitude", 0.0) << ", " << pose.value("longitude", 0.0);
  s.precision(1);
  s << ", heading " << orientation.value("headingDeg", 0.0) << ", pitch "
    << orientation.value("pitchDeg", 0.0) << ", roll " << orientation.value("rollDeg", 0.0)
    << "; moved " << correction.value("horizontalM", 0.0) << " m, turned "
    << correction.value("rotationDeg", 0.0) << " deg";
  if (quality.contains("horizontalAccuracyM")) {
    s.precision(2);
    s << "; +-" << quality.value("horizontalAccuracyM", 0.0) << " m (1 sigma)";
  }
  s.precision(0);
  s << "; " << elapsed_ms << " ms";
  return s.str();
}

// JPEG/PNG bytes to 8-bit BGR; empty when they do not decode. IMREAD_COLOR alone applies the
// EXIF orientation, as a viewer does.
cv::Mat Decode(const std::string& bytes, int flags) {
  return cv::imdecode(
      cv::Mat(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data())), flags);
}

// The answer drawn over the photo (core/synth/pose_overlay.h), with the buildings round the
// sensor from the same server.
Status WriteAnswerOverlay(const std::string& path, const client::ServerUrl& url,
                          const client::LocalizeCallOptions& call, const json& response,
                          const std::string& image, const PinholeCamera& camera) {
  StatusOr<PoseOverlay> overlay = client::PoseOverlayFromResponse(response);
  if (!overlay.ok()) return overlay.status();
  StatusOr<client::HttpAnswer> answer =
      client::GetBuildings(url, overlay->sensor.position.lat, overlay->sensor.position.lon,
                           kPoseOverlayBuildingsRadiusM, call);
  if (!answer.ok()) return answer.status();
  if (answer->status != 200) {
    return UnavailableError("GET /v1/buildings answered HTTP " + std::to_string(answer->status) +
                            ": " + answer->body.substr(0, 300));
  }
  StatusOr<ImportResult> buildings = ImportGeoJsonBuildings(answer->body, ImportOptions{});
  if (!buildings.ok()) return buildings.status();
  // As the server reads it: the stored pixels, EXIF orientation not applied.
  const cv::Mat photo = Decode(image, cv::IMREAD_COLOR | cv::IMREAD_IGNORE_ORIENTATION);
  if (photo.empty()) return InvalidArgumentError("cannot decode the photo for the overlay");
  return WritePoseOverlay(path, photo, camera, buildings->buildings, *overlay);
}

}  // namespace

int main(int argc, char** argv) {
  std::string photo_path, server, request_path, out_path, overlay_path, api_key, request_id;
  int timeout_ms = 30000;
  int max_side = LocalizerOptions{}.max_image_long_side;
  po::options_description desc(kUsage);
  desc.add_options()("help,h", "this help")("photo", po::value(&photo_path),
                                            "the photo (JPEG or PNG); also the first positional")(
      "server", po::value(&server)->default_value("http://127.0.0.1:8080"),
      "the server: http://HOST[:PORT][/PREFIX]")(
      "request", po::value(&request_path),
      "a LocalizeRequest JSON or a scene file (its \"request\") to take the sensor pose and "
      "intrinsics from")("lat", po::value<double>(), "sensor latitude, WGS84 degrees")(
      "lon", po::value<double>(), "sensor longitude, WGS84 degrees")(
      "height", po::value<double>(), "camera height above the ground, metres (default 1.6)")(
      "heading", po::value<double>(), "optical axis azimuth, degrees clockwise from true north")(
      "pitch", po::value<double>(), "optical axis elevation, degrees, positive up")(
      "roll", po::value<double>(), "degrees, positive when the image's right side goes down")(
      "accuracy", po::value<double>(), "1-sigma horizontal accuracy of the position, metres")(
      "heading-accuracy", po::value<double>(), "1-sigma heading accuracy, degrees")(
      "fx", po::value<double>(), "focal length in pixels of the photo (fy = fx, centred)")(
      "hfov", po::value<double>(), "horizontal field of view, degrees (instead of --fx)")(
      "orientation-only", "correct the rotation only and keep the position (options.estimate)")(
      "deadline-ms", po::value<int>(), "the server's time budget for this request")(
      "diagnostics", "ask for per-stage timings and counters in the answer")(
      "max-side", po::value(&max_side)->default_value(max_side),
      "photos longer than this are resized before sending, with their intrinsics (the server "
      "works at 1024 px and would resize them itself); 0 sends the photo as it is")(
      "timeout-ms", po::value(&timeout_ms)->default_value(30000),
      "give up when the exchange with the server takes longer (--overlay's fetch of the "
      "buildings gets what is left; a host name's lookup is bounded by the system resolver)")(
      "api-key", po::value(&api_key), "sent as Authorization: Bearer (default: $CITYPOSE_API_KEY)")(
      "request-id", po::value(&request_id), "sent as X-Request-Id")(
      "out", po::value(&out_path), "write the answer's JSON here instead of stdout")(
      "overlay", po::value(&overlay_path),
      "also draw the answer (PNG/JPEG): the model outline from the sensor pose (red) and the "
      "estimate (blue) over the photo, and a map inset with the error ellipse; the buildings "
      "come from the server's /v1/buildings")(
      "dry-run",
      "print the request JSON (the multipart 'request' part) for the photo file as it is, and "
      "do not send it (no resizing; a photo stored sideways is refused)")(
      "explain", "say on stderr where each value of the request came from")("pretty",
                                                                            "indent the JSON");
  po::positional_options_description positional;
  positional.add("photo", 1);
  po::variables_map vm;
  if (auto exit_code =
          ParseCommandLine("citypose-client", argc, argv, desc, desc, positional, &vm)) {
    return *exit_code;
  }
  if (photo_path.empty()) {
    std::cerr << "citypose-client: give the photo\n" << desc << "\n";
    return 2;
  }
  if (vm.count("fx") != 0 && vm.count("hfov") != 0) {
    std::cerr << "citypose-client: give --fx or --hfov, not both\n";
    return 2;
  }
  if (api_key.empty()) {
    if (const char* env = std::getenv("CITYPOSE_API_KEY")) api_key = env;
  }
  if (timeout_ms <= 0 || max_side < 0) {
    std::cerr << "citypose-client: --timeout-ms must be > 0 and --max-side >= 0\n";
    return 2;
  }
  // --dry-run prints a request for the file as it is, to be sent by another program (curl), so
  // the client must not change the image: no resizing, and a photo stored sideways is refused.
  const bool dry_run = vm.count("dry-run") != 0;

  std::string image;
  if (!ReadFile(photo_path, &image)) {
    std::cerr << "citypose-client: cannot read " << photo_path << "\n";
    return 2;
  }
  const wire::ApiErrorOr<wire::ImageHeader> header = wire::ReadImageHeader(image);
  if (!header.ok()) {
    std::cerr << "citypose-client: " << photo_path << ": " << header.error().message << "\n";
    return 2;
  }
  std::string content_type = header->format == wire::ImageFormat::kPng ? "image/png" : "image/jpeg";
  const client::PhotoMetadata metadata = client::ReadPhotoMetadata(image);
  int width = header->width, height = header->height;
  std::vector<std::string> notes;
  if (metadata.exif_orientation != 1 && dry_run) {
    std::cerr << "citypose-client: " << photo_path << " is stored sideways (EXIF orientation "
              << metadata.exif_orientation
              << ") and the server takes the pixels as they are stored: send it with "
                 "citypose-client, which turns it upright, or an upright copy with curl\n";
    return 2;
  }
  // The photo's pixels once they must change (turned upright, resized); the file's bytes are
  // sent as they are otherwise, and the changed pixels are encoded once at the end.
  cv::Mat pixels;
  if (metadata.exif_orientation != 1) {
    // The server takes the stored pixels as they are (the intrinsics refer to them), so a photo
    // stored sideways is turned upright here, as a viewer would show it.
    pixels = Decode(image, cv::IMREAD_COLOR);
    if (pixels.empty()) {
      std::cerr << "citypose-client: cannot decode " << photo_path << " to apply its EXIF "
                << "orientation " << metadata.exif_orientation << "\n";
      return 2;
    }
    notes.push_back("image: turned upright for EXIF orientation " +
                    std::to_string(metadata.exif_orientation) + " (" + std::to_string(pixels.cols) +
                    "x" + std::to_string(pixels.rows) + ")");
    width = pixels.cols;
    height = pixels.rows;
  }

  json base;
  if (!request_path.empty()) {
    std::string text;
    if (!ReadFile(request_path, &text)) {
      std::cerr << "citypose-client: cannot read " << request_path << "\n";
      return 2;
    }
    base = json::parse(text, nullptr, /*allow_exceptions=*/false);
    if (base.is_discarded()) {
      std::cerr << "citypose-client: " << request_path << " is not JSON\n";
      return 2;
    }
  }
  client::RequestOverrides overrides;
  overrides.latitude_deg = Optional<double>(vm, "lat");
  overrides.longitude_deg = Optional<double>(vm, "lon");
  overrides.height_above_ground_m = Optional<double>(vm, "height");
  overrides.heading_deg = Optional<double>(vm, "heading");
  overrides.pitch_deg = Optional<double>(vm, "pitch");
  overrides.roll_deg = Optional<double>(vm, "roll");
  overrides.horizontal_accuracy_m = Optional<double>(vm, "accuracy");
  overrides.heading_accuracy_deg = Optional<double>(vm, "heading-accuracy");
  overrides.fx = Optional<double>(vm, "fx");
  overrides.horizontal_fov_deg = Optional<double>(vm, "hfov");
  if (vm.count("orientation-only") != 0) overrides.estimate = "ORIENTATION";
  overrides.deadline_ms = Optional<int>(vm, "deadline-ms");
  overrides.return_diagnostics = vm.count("diagnostics") != 0;
  StatusOr<client::PhotoRequest> request = client::BuildLocalizeRequest(
      metadata, width, height, request_path.empty() ? nullptr : &base, overrides);
  if (!request.ok()) {
    std::cerr << "citypose-client: " << photo_path << ": " << request.status().message() << "\n";
    for (const std::string& note : metadata.notes) std::cerr << "  note: " << note << "\n";
    return 2;
  }
  if (const int long_side = std::max(width, height);
      !dry_run && max_side > 0 && long_side > max_side) {
    // The server would resample it to the same size on arrival (LocalizerOptions::
    // max_image_long_side); sending it small saves the upload and the server's decode.
    const PinholeCamera small = request->camera.Scaled(static_cast<double>(max_side) / long_side);
    if (pixels.empty()) pixels = Decode(image, cv::IMREAD_COLOR | cv::IMREAD_IGNORE_ORIENTATION);
    if (pixels.empty()) {
      std::cerr << "citypose-client: cannot decode " << photo_path << " to resize it\n";
      return 2;
    }
    cv::resize(pixels, pixels, cv::Size(small.width, small.height), 0, 0, cv::INTER_AREA);
    notes.push_back("image: resized from " + std::to_string(width) + "x" + std::to_string(height) +
                    " to " + std::to_string(small.width) + "x" + std::to_string(small.height) +
                    ", intrinsics scaled");
    client::UseIntrinsics(small, &*request);
  }
  if (!pixels.empty()) {
    std::vector<uint8_t> encoded;
    if (!cv::imencode(".jpg", pixels, encoded, {cv::IMWRITE_JPEG_QUALITY, 95})) {
      std::cerr << "citypose-client: cannot encode the photo\n";
      return 2;
    }
    notes.push_back("image: sent as a JPEG of " + std::to_string(encoded.size() / 1024) +
                    " KiB (the file: " + std::to_string(image.size() / 1024) + " KiB)");
    image.assign(encoded.begin(), encoded.end());
    content_type = "image/jpeg";
  }
  if (vm.count("explain") != 0) {
    std::cerr << photo_path << ": " << width << "x" << height
              << (metadata.camera_model.empty() ? "" : ", " + metadata.camera_model) << "\n";
    for (const std::string& note : notes) std::cerr << "  " << note << "\n";
    for (const std::string& line : request->provenance) std::cerr << "  " << line << "\n";
  }
  const int indent = vm.count("pretty") != 0 ? 2 : -1;
  if (dry_run) {
    std::cout << request->request.dump(indent) << "\n";
    return 0;
  }

  StatusOr<client::ServerUrl> url = client::ParseServerUrl(server);
  if (!url.ok()) {
    std::cerr << "citypose-client: " << url.status().message() << "\n";
    return 2;
  }
  client::LocalizeCallOptions call;
  call.timeout_ms = timeout_ms;
  call.api_key = api_key;
  call.request_id = request_id;
  StatusOr<client::HttpAnswer> answer =
      client::PostLocalize(*url, request->request.dump(), image, content_type, call);
  if (!answer.ok()) {
    std::cerr << "citypose-client: " << answer.status().message() << "\n";
    return 3;
  }
  const json body = json::parse(answer->body, nullptr, /*allow_exceptions=*/false);
  const std::string text = body.is_discarded() ? answer->body : body.dump(indent);
  if (out_path.empty()) {
    std::cout << text << "\n";
  } else {
    std::ofstream out(out_path, std::ios::binary);
    out << text << "\n";
    if (!out) {
      std::cerr << "citypose-client: cannot write " << out_path << "\n";
      return 2;
    }
  }
  if (answer->status != 200) {
    std::string message = body.is_object() && body.contains("error")
                              ? body["error"].value("message", std::string())
                              : std::string();
    std::cerr << "citypose-client: HTTP " << answer->status
              << (message.empty() ? "" : ": " + message)
              << (answer->retry_after.empty() ? "" : " (retry after " + answer->retry_after + " s)")
              << "\n";
    return 1;
  }
  if (!body.is_object() || !body.contains("pose") || !body.contains("quality")) {
    std::cerr << "citypose-client: the HTTP 200 answer is not a LocalizeResponse: is " << server
              << " a citypose server?\n";
    return 3;
  }
  std::cerr << Summary(body, answer->elapsed_ms)
            << (answer->request_id.empty() ? "" : "; request " + answer->request_id) << "\n";
  if (!overlay_path.empty()) {
    // The buildings' fetch gets what is left of the timeout.
    client::LocalizeCallOptions rest = call;
    rest.timeout_ms = timeout_ms - static_cast<int>(answer->elapsed_ms);
    Status s = rest.timeout_ms > 0
                   ? WriteAnswerOverlay(overlay_path, *url, rest, body, image, request->camera)
                   : DeadlineExceededError("no time left of --timeout-ms for the buildings");
    if (!s.ok()) {
      std::cerr << "citypose-client: --overlay: " << s.message() << "\n";
      return 4;
    }
    std::cerr << "overlay: " << overlay_path << "\n";
  }
  return 0;
}
