#include "proto/localize_codec.h"

#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <set>

#include "core/estimate/position_uncertainty.h"
#include "core/geo/rotation.h"

namespace citypose::wire {
namespace {

using json = nlohmann::json;

// "heading_deg" -> "headingDeg": proto3 JSON parsers accept the original field name too.
std::string CanonicalKey(std::string_view key) {
  std::string out;
  out.reserve(key.size());
  bool upper_next = false;
  for (char c : key) {
    if (c == '_') {
      upper_next = true;
      continue;
    }
    if (upper_next && c >= 'a' && c <= 'z') c = static_cast<char>(c - 'a' + 'A');
    upper_next = false;
    out.push_back(c);
  }
  return out;
}

std::string FormatNumber(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.10g", v);
  return buffer;
}

std::string JoinPath(std::string_view prefix, std::string_view key) {
  if (prefix.empty()) return std::string(key);
  std::string out(prefix);
  if (out.back() != '.') out.push_back('.');
  out.append(key);
  return out;
}

// The first error wins: later checks see failed() and stop, so the client gets the error of
// the first bad field in document order instead of a cascade.
class Errors {
 public:
  bool failed() const { return error_.has_value(); }
  void Fail(std::string field, std::string reason, std::string message) {
    if (!error_) {
      error_ = ApiError::InvalidArgument(std::move(field), std::move(reason), std::move(message));
    }
  }
  ApiError Take() { return std::move(*error_); }

 private:
  std::optional<ApiError> error_;
};

// Reads one JSON object by canonical (lowerCamelCase) key and, at Finish(), rejects every key
// nobody asked for.
class ObjectReader {
 public:
  ObjectReader(const json& value, std::string path, Errors* errors)
      : path_(std::move(path)), errors_(errors) {
    if (!value.is_object()) {
      errors_->Fail(path_, "INVALID_TYPE",
                    (path_.empty() ? "the request" : path_) + " must be a JSON object");
      return;
    }
    for (const auto& [key, item] : value.items()) {
      std::string canonical = CanonicalKey(key);
      for (const auto& entry : entries_) {
        if (entry.first == canonical) {
          errors_->Fail(Path(canonical), "CONFLICTING_FIELDS", Path(canonical) + " is given twice");
        }
      }
      entries_.emplace_back(std::move(canonical), &item);
    }
  }

  std::string Path(std::string_view key) const { return JoinPath(path_, key); }

  // The value under `key`; null when absent or JSON null (proto3: null means "not given").
  const json* Get(std::string_view key) {
    asked_.insert(std::string(key));
    for (const auto& entry : entries_) {
      if (entry.first == key) return entry.second->is_null() ? nullptr : entry.second;
    }
    return nullptr;
  }

  bool Has(std::string_view key) {
    for (const auto& entry : entries_) {
      if (entry.first == key && !entry.second->is_null()) return true;
    }
    return false;
  }

  std::optional<double> Double(std::string_view key) {
    const json* v = Get(key);
    if (v == nullptr || errors_->failed()) return std::nullopt;
    double d = 0.0;
    if (v->is_number()) {
      d = v->get<double>();
    } else if (v->is_string()) {
      const std::string& s = v->get_ref<const std::string&>();
      if (s == "NaN" || s == "Infinity" || s == "-Infinity") {
        errors_->Fail(Path(key), "NON_FINITE_NUMBER", Path(key) + " must be a finite number");
        return std::nullopt;
      }
      const char* end = s.data() + s.size();
      auto [ptr, ec] = std::from_chars(s.data(), end, d);
      if (ec != std::errc() || ptr != end || s.empty()) {
        errors_->Fail(Path(key), "INVALID_TYPE", Path(key) + " must be a number");
        return std::nullopt;
      }
    } else {
      errors_->Fail(Path(key), "INVALID_TYPE", Path(key) + " must be a number");
      return std::nullopt;
    }
    if (!std::isfinite(d)) {
      errors_->Fail(Path(key), "NON_FINITE_NUMBER", Path(key) + " must be a finite number");
      return std::nullopt;
    }
    return d;
  }

  // A number in [lo, hi] (open ends when the flags say so).
  std::optional<double> DoubleIn(std::string_view key, double lo, double hi, bool lo_open = false,
                                 bool hi_open = false) {
    std::optional<double> d = Double(key);
    if (!d) return d;
    const bool ok = (lo_open ? *d > lo : *d >= lo) && (hi_open ? *d < hi : *d <= hi);
    if (!ok) {
      errors_->Fail(Path(key), "FIELD_OUT_OF_RANGE",
                    Path(key) + " must be in " + (lo_open ? "(" : "[") + FormatNumber(lo) + ", " +
                        FormatNumber(hi) + (hi_open ? ")" : "]") + ", got " + FormatNumber(*d));
      return std::nullopt;
    }
    return d;
  }

  std::optional<int> IntIn(std::string_view key, int lo, int hi) {
    const json* v = Get(key);
    if (v == nullptr || errors_->failed()) return std::nullopt;
    std::optional<double> d = Double(key);
    if (!d) return std::nullopt;
    if (std::floor(*d) != *d) {
      errors_->Fail(Path(key), "INVALID_TYPE", Path(key) + " must be an integer");
      return std::nullopt;
    }
    if (*d < lo || *d > hi) {
      errors_->Fail(Path(key), "FIELD_OUT_OF_RANGE",
                    Path(key) + " must be in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                        "], got " + FormatNumber(*d));
      return std::nullopt;
    }
    return static_cast<int>(*d);
  }

  std::optional<bool> Bool(std::string_view key) {
    const json* v = Get(key);
    if (v == nullptr || errors_->failed()) return std::nullopt;
    if (!v->is_boolean()) {
      errors_->Fail(Path(key), "INVALID_TYPE", Path(key) + " must be true or false");
      return std::nullopt;
    }
    return v->get<bool>();
  }

  // A sub-object; nullptr when absent. Wrong types fail.
  const json* Object(std::string_view key) {
    const json* v = Get(key);
    if (v == nullptr || errors_->failed()) return nullptr;
    if (!v->is_object()) {
      errors_->Fail(Path(key), "INVALID_TYPE", Path(key) + " must be a JSON object");
      return nullptr;
    }
    return v;
  }

  void Require(std::string_view key, std::string_view what = "") {
    if (errors_->failed() || Has(key)) return;
    errors_->Fail(
        Path(key), "REQUIRED_FIELD_MISSING",
        Path(key) + " is required" + (what.empty() ? "" : std::string(": ") + std::string(what)));
  }

  void Finish() {
    if (errors_->failed()) return;
    for (const auto& entry : entries_) {
      if (asked_.count(entry.first) == 0) {
        errors_->Fail(Path(entry.first), "UNKNOWN_FIELD",
                      Path(entry.first) + " is not a field of this message");
        return;
      }
    }
  }

  Errors* errors() { return errors_; }

 private:
  std::string path_;
  Errors* errors_;
  std::vector<std::pair<std::string, const json*>> entries_;
  std::set<std::string, std::less<>> asked_;
};

void ParseIntrinsics(ObjectReader& parent, IntrinsicsSpec* spec) {
  parent.Require("intrinsics",
                 "give fx (and optionally fy, cx, cy) or horizontalFovDeg, in pixels of the image");
  const json* value = parent.Object("intrinsics");
  if (value == nullptr) return;
  ObjectReader r(*value, parent.Path("intrinsics"), parent.errors());
  spec->fx = r.DoubleIn("fx", 0.0, 1e7, /*lo_open=*/true);
  spec->fy = r.DoubleIn("fy", 0.0, 1e7, /*lo_open=*/true);
  spec->cx = r.Double("cx");
  spec->cy = r.Double("cy");
  spec->horizontal_fov_deg = r.DoubleIn("horizontalFovDeg", 0.0, 180.0, true, true);
  r.Finish();
  if (r.errors()->failed()) return;
  const bool any_explicit = spec->fx || spec->fy || spec->cx || spec->cy;
  if (spec->horizontal_fov_deg && any_explicit) {
    r.errors()->Fail(
        parent.Path("intrinsics"), "CONFLICTING_FIELDS",
        parent.Path("intrinsics") + ": give either fx/fy/cx/cy or horizontalFovDeg, not both");
  } else if (!spec->horizontal_fov_deg && !spec->fx) {
    r.errors()->Fail(r.Path("fx"), "REQUIRED_FIELD_MISSING",
                     r.Path("fx") + " (or " + r.Path("horizontalFovDeg") + ") is required");
  }
}

void ParseOrientation(ObjectReader& parent, Eigen::Matrix3d* world_from_cam) {
  parent.Require("orientation", "give headingDeg/pitchDeg/rollDeg or quaternion {w, x, y, z}");
  const json* value = parent.Object("orientation");
  if (value == nullptr) return;
  ObjectReader r(*value, parent.Path("orientation"), parent.errors());
  const bool has_quaternion = r.Has("quaternion");
  const bool has_angles = r.Has("headingDeg") || r.Has("pitchDeg") || r.Has("rollDeg");
  if (has_quaternion && has_angles) {
    r.errors()->Fail(parent.Path("orientation"), "CONFLICTING_FIELDS",
                     parent.Path("orientation") +
                         ": give either headingDeg/pitchDeg/rollDeg or quaternion, not both");
    return;
  }
  if (has_quaternion) {
    const json* q_value = r.Object("quaternion");
    if (q_value == nullptr) return;
    ObjectReader qr(*q_value, r.Path("quaternion"), r.errors());
    QuaternionWxyz q;
    q.w = qr.Double("w").value_or(0.0);
    q.x = qr.Double("x").value_or(0.0);
    q.y = qr.Double("y").value_or(0.0);
    q.z = qr.Double("z").value_or(0.0);
    qr.Finish();
    r.Finish();
    if (r.errors()->failed()) return;
    const double norm = std::sqrt(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
    // A quaternion far from unit length is a client bug (wrong field, wrong units), not
    // rounding: refuse it rather than silently normalising it into some other rotation.
    if (!(norm >= 0.9 && norm <= 1.1) || !RotationFromQuaternion(q, world_from_cam)) {
      r.errors()->Fail(r.Path("quaternion"), "FIELD_OUT_OF_RANGE",
                       r.Path("quaternion") + " must be a unit quaternion {w, x, y, z}, norm " +
                           FormatNumber(norm));
    }
    return;
  }
  r.Require("headingDeg", "degrees clockwise from true north");
  HeadingPitchRoll hpr;
  hpr.heading_deg = r.DoubleIn("headingDeg", -360.0, 360.0).value_or(0.0);
  hpr.pitch_deg = r.DoubleIn("pitchDeg", -90.0, 90.0).value_or(0.0);
  hpr.roll_deg = r.DoubleIn("rollDeg", -180.0, 180.0).value_or(0.0);
  r.Get("quaternion");  // known field (null)
  r.Finish();
  if (r.errors()->failed()) return;
  *world_from_cam = WorldFromCamFromHeadingPitchRoll(hpr);
}

void ParseSensor(ObjectReader& parent, SensorPose* sensor) {
  parent.Require("sensor");
  const json* value = parent.Object("sensor");
  if (value == nullptr) return;
  ObjectReader r(*value, parent.Path("sensor"), parent.errors());
  r.Require("latitude", "WGS84 degrees");
  sensor->position.lat = r.DoubleIn("latitude", -90.0, 90.0).value_or(0.0);
  r.Require("longitude", "WGS84 degrees");
  sensor->position.lon = r.DoubleIn("longitude", -180.0, 180.0).value_or(0.0);
  sensor->height_above_ground_m =
      r.DoubleIn("heightAboveGroundM", 0.0, 1000.0).value_or(kDefaultCameraHeightM);
  ParseOrientation(r, &sensor->world_from_cam);
  sensor->horizontal_accuracy_m = r.DoubleIn("horizontalAccuracyM", 0.0, 1e6);
  sensor->heading_accuracy_deg = r.DoubleIn("headingAccuracyDeg", 0.0, 180.0);
  r.Finish();
}

void ParseOptions(ObjectReader& parent, const RequestParseOptions& options,
                  LocalizeRequestData* out) {
  const json* value = parent.Object("options");
  if (value == nullptr) return;
  ObjectReader r(*value, parent.Path("options"), parent.errors());
  out->deadline_ms = r.IntIn("deadlineMs", 1, options.max_deadline_ms);
  out->return_diagnostics = r.Bool("returnDiagnostics").value_or(false);
  if (const json* estimate = r.Get("estimate"); estimate != nullptr && !r.errors()->failed()) {
    // Enum values by name, or by number as proto3 JSON also allows.
    if (*estimate == "POSE" || *estimate == "ESTIMATE_UNSPECIFIED" || *estimate == 0 ||
        *estimate == 1) {
      out->mode = EstimateMode::kPose;
    } else if (*estimate == "ORIENTATION" || *estimate == 2) {
      out->mode = EstimateMode::kOrientation;
    } else {
      r.errors()->Fail(r.Path("estimate"), "UNKNOWN_ENUM_VALUE",
                       r.Path("estimate") + " must be \"POSE\" or \"ORIENTATION\", got " +
                           estimate->dump(-1, ' ', false, json::error_handler_t::replace));
    }
  }
  r.Finish();
}

std::array<int8_t, 256> Base64Table() {
  std::array<int8_t, 256> table;
  table.fill(-1);
  const char* alphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789";
  for (int i = 0; i < 62; ++i)
    table[static_cast<unsigned char>(alphabet[i])] = static_cast<int8_t>(i);
  table['+'] = table['-'] = 62;
  table['/'] = table['_'] = 63;
  return table;
}

double Round(double v, double scale) {
  if (!std::isfinite(v)) return 0.0;
  return std::round(v * scale) / scale;
}

json QuaternionJson(const Eigen::Matrix3d& rotation) {
  const QuaternionWxyz q = QuaternionFromRotation(rotation);
  return {{"w", Round(q.w, 1e9)},
          {"x", Round(q.x, 1e9)},
          {"y", Round(q.y, 1e9)},
          {"z", Round(q.z, 1e9)}};
}

}  // namespace

bool DecodeBase64(std::string_view text, std::string* out) {
  static const std::array<int8_t, 256> kTable = Base64Table();
  size_t n = text.size();
  int padding = 0;
  while (n > 0 && text[n - 1] == '=' && padding < 2) {
    --n;
    ++padding;
  }
  if (n % 4 == 1) return false;
  if (padding > 0 && (n + padding) % 4 != 0) return false;
  out->clear();
  out->reserve(n / 4 * 3 + 2);
  uint32_t accumulator = 0;
  int bits = 0;
  for (size_t i = 0; i < n; ++i) {
    const int8_t v = kTable[static_cast<unsigned char>(text[i])];
    if (v < 0) return false;
    accumulator = (accumulator << 6) | static_cast<uint32_t>(v);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out->push_back(static_cast<char>((accumulator >> bits) & 0xFF));
    }
  }
  return true;
}

std::string EncodeBase64(std::string_view bytes) {
  static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const uint32_t v = (static_cast<uint8_t>(bytes[i]) << 16) |
                       (static_cast<uint8_t>(bytes[i + 1]) << 8) |
                       static_cast<uint8_t>(bytes[i + 2]);
    out.push_back(kAlphabet[(v >> 18) & 63]);
    out.push_back(kAlphabet[(v >> 12) & 63]);
    out.push_back(kAlphabet[(v >> 6) & 63]);
    out.push_back(kAlphabet[v & 63]);
  }
  if (i < bytes.size()) {
    uint32_t v = static_cast<uint8_t>(bytes[i]) << 16;
    if (i + 1 < bytes.size()) v |= static_cast<uint8_t>(bytes[i + 1]) << 8;
    out.push_back(kAlphabet[(v >> 18) & 63]);
    out.push_back(kAlphabet[(v >> 12) & 63]);
    out.push_back(i + 1 < bytes.size() ? kAlphabet[(v >> 6) & 63] : '=');
    out.push_back('=');
  }
  return out;
}

ApiErrorOr<LocalizeRequestData> ParseLocalizeRequest(std::string_view text,
                                                     const RequestParseOptions& options) {
  bool too_deep = false;
  const int max_depth = options.max_json_depth;
  // The callback bounds nesting so a hostile "[[[[..." cannot exhaust anything.
  json::parser_callback_t depth_guard = [&too_deep, max_depth](int depth, json::parse_event_t,
                                                               json&) {
    if (depth > max_depth) too_deep = true;
    return !too_deep;
  };
  json value = json::parse(text.begin(), text.end(), depth_guard, /*allow_exceptions=*/false);
  if (too_deep) {
    return ApiError::InvalidArgument(
        "", "INVALID_JSON",
        "the request nests deeper than " + std::to_string(max_depth) + " levels");
  }
  if (value.is_discarded()) {
    return ApiError::InvalidArgument("", "INVALID_JSON", "the request body is not valid JSON");
  }
  return ParseLocalizeRequestValue(value, options);
}

ApiErrorOr<LocalizeRequestData> ParseLocalizeRequestValue(const json& value,
                                                          const RequestParseOptions& options,
                                                          std::string_view path_prefix) {
  Errors errors;
  LocalizeRequestData out;
  ObjectReader root(value, std::string(path_prefix), &errors);
  if (const json* image = root.Get("image"); image != nullptr && !errors.failed()) {
    if (options.image == ImageField::kForbidden) {
      errors.Fail(root.Path("image"), "CONFLICTING_FIELDS",
                  "in multipart/form-data the image is the part named \"image\", not a field of "
                  "part \"request\"");
    } else if (!image->is_string()) {
      errors.Fail(root.Path("image"), "INVALID_TYPE",
                  root.Path("image") + " must be a base64 string");
    } else if (!DecodeBase64(image->get_ref<const std::string&>(), &out.image)) {
      errors.Fail(root.Path("image"), "INVALID_BASE64",
                  root.Path("image") + " is not valid base64 (standard or URL-safe alphabet)");
    }
  }
  if (!errors.failed() && options.image == ImageField::kRequired && out.image.empty()) {
    errors.Fail(root.Path("image"), "REQUIRED_FIELD_MISSING",
                root.Path("image") + " is required: the JPEG or PNG photo, base64");
  }
  ParseIntrinsics(root, &out.intrinsics);
  ParseSensor(root, &out.sensor);
  ParseOptions(root, options, &out);
  root.Finish();
  if (errors.failed()) return errors.Take();
  return out;
}

ApiErrorOr<PinholeCamera> ResolveIntrinsics(const IntrinsicsSpec& spec, int width, int height) {
  if (width <= 0 || height <= 0) {
    return ApiError::InvalidArgument("image", "UNDECODABLE_IMAGE", "the image has no pixels");
  }
  if (spec.horizontal_fov_deg) {
    return PinholeCamera::FromHorizontalFov(width, height, *spec.horizontal_fov_deg);
  }
  if (!spec.fx) {
    return ApiError::InvalidArgument("intrinsics.fx", "REQUIRED_FIELD_MISSING",
                                     "intrinsics.fx (or intrinsics.horizontalFovDeg) is required");
  }
  PinholeCamera camera;
  camera.width = width;
  camera.height = height;
  camera.fx = *spec.fx;
  camera.fy = spec.fy.value_or(*spec.fx);
  camera.cx = spec.cx.value_or((width - 1) / 2.0);
  camera.cy = spec.cy.value_or((height - 1) / 2.0);
  // The principal point must be on the image (pixel centres at integers, so the image spans
  // [-0.5, W - 0.5]); anything else is intrinsics for another image size.
  if (camera.cx < -0.5 || camera.cx > width - 0.5) {
    return ApiError::InvalidArgument(
        "intrinsics.cx", "FIELD_OUT_OF_RANGE",
        "intrinsics.cx must be in [-0.5, " + FormatNumber(width - 0.5) + "] for an image " +
            std::to_string(width) + " pixels wide, got " + FormatNumber(camera.cx));
  }
  if (camera.cy < -0.5 || camera.cy > height - 0.5) {
    return ApiError::InvalidArgument(
        "intrinsics.cy", "FIELD_OUT_OF_RANGE",
        "intrinsics.cy must be in [-0.5, " + FormatNumber(height - 0.5) + "] for an image " +
            std::to_string(height) + " pixels high, got " + FormatNumber(camera.cy));
  }
  return camera;
}

json PoseToJson(const LatLon& position, double height_above_ground_m,
                const Eigen::Matrix3d& world_from_cam) {
  const HeadingPitchRoll hpr = HeadingPitchRollFromWorldFromCam(world_from_cam);
  // Rounded to what is meaningful (1e-9 deg is 0.1 mm) so the JSON stays readable.
  return {{"latitude", Round(position.lat, 1e9)},
          {"longitude", Round(position.lon, 1e9)},
          {"heightAboveGroundM", Round(height_above_ground_m, 1e6)},
          {"orientation",
           {{"headingDeg", Round(hpr.heading_deg, 1e6)},
            {"pitchDeg", Round(hpr.pitch_deg, 1e6)},
            {"rollDeg", Round(hpr.roll_deg, 1e6)},
            {"quaternion", QuaternionJson(world_from_cam)}}}};
}

std::string WriteLocalizeResponse(const LocalizeResult& result, const SensorPose& sensor,
                                  const ResponseExtras& extras) {
  json body = json::object();
  body["pose"] = PoseToJson(result.position, result.height_above_ground_m, result.world_from_cam);
  body["sensorPose"] =
      PoseToJson(sensor.position, sensor.height_above_ground_m, sensor.world_from_cam);
  body["correction"] = {
      {"horizontalM", Round(GeodesicDistanceM(sensor.position, result.position), 1e4)},
      {"rotationDeg",
       Round(RotationAngleBetweenDeg(sensor.world_from_cam, result.world_from_cam), 1e6)}};
  json quality = {{"status", LocalizeStatusName(result.status)},
                  {"positionCorrection", PositionCorrectionName(result.position_correction)},
                  {"confidence", Round(std::clamp(result.confidence, 0.0, 1.0), 1e6)}};
  // -inf (nothing scored) is not representable in JSON: leave it out, which reads as 0.
  if (std::isfinite(result.log_likelihood)) {
    quality["logLikelihood"] = Round(result.log_likelihood, 1e4);
  }
  if (!result.message.empty()) quality["message"] = result.message;
  // A covariance that is not finite (no caller of Localize() should produce one) leaves the
  // fields out, which reads as 0, rather than claiming an accuracy.
  if (result.position_covariance.allFinite()) {
    const ErrorEllipse ellipse = EllipseFromCovariance(result.position_covariance);
    double heading = Round(ellipse.major_axis_heading_deg, 1e2);
    if (heading >= 180.0) heading -= 180.0;  // 179.996 rounds to 180: the same axis as 0
    quality["horizontalAccuracyM"] = Round(ellipse.semi_major_m, 1e3);
    quality["errorEllipse"] = {{"semiMajorM", Round(ellipse.semi_major_m, 1e3)},
                               {"semiMinorM", Round(ellipse.semi_minor_m, 1e3)},
                               {"majorAxisHeadingDeg", heading}};
  }
  body["quality"] = std::move(quality);
  if (extras.diagnostics) {
    json timings = json::object();
    for (const auto& [stage, ms] : result.timings_ms) {
      if (std::isfinite(ms)) timings[stage] = Round(ms, 1e3);
    }
    for (const auto& [stage, ms] : extras.extra_timings_ms) {
      if (std::isfinite(ms)) timings[stage] = Round(ms, 1e3);
    }
    json counters = json::object();
    for (const auto& [name, v] : result.counters) {
      if (std::isfinite(v)) counters[name] = v;
    }
    json diagnostics = {{"timingsMs", std::move(timings)}, {"counters", std::move(counters)}};
    auto counter = [&result](const char* name) -> int {
      auto it = result.counters.find(name);
      if (it == result.counters.end() || !std::isfinite(it->second)) return 0;
      return static_cast<int>(std::clamp(it->second, -2e9, 2e9));
    };
    diagnostics["lineSegments"] = counter("lineSegments");
    diagnostics["hypotheses"] = counter("hypotheses");
    if (!extras.request_id.empty()) diagnostics["requestId"] = extras.request_id;
    if (extras.image_width > 0) {
      diagnostics["imageWidth"] = extras.image_width;
      diagnostics["imageHeight"] = extras.image_height;
    }
    body["diagnostics"] = std::move(diagnostics);
  }
  return body.dump(-1, ' ', false, json::error_handler_t::replace);
}

}  // namespace citypose::wire
