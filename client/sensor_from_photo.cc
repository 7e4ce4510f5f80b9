#include "client/sensor_from_photo.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "core/geo/rotation.h"
#include "proto/localize_codec.h"

namespace citypose::client {
namespace {

using nlohmann::json;

// The codec accepts lowerCamelCase and snake_case names alike (as protobuf does): a field is
// given when either is, and setting one removes the other so the request never holds both.
struct FieldName {
  const char* camel;
  const char* snake;
};

bool Has(const json& object, FieldName name) {
  if (!object.is_object()) return false;
  for (const char* n : {name.camel, name.snake}) {
    const auto it = object.find(n);
    if (it != object.end() && !it->is_null()) return true;
  }
  return false;
}

void Set(json& object, FieldName name, json value) {
  object.erase(name.snake);
  object[name.camel] = std::move(value);
}

json& Child(json& object, FieldName name) {
  for (const char* n : {name.camel, name.snake}) {
    if (object.contains(n) && object[n].is_object()) return object[n];
  }
  Set(object, name, json::object());
  return object[name.camel];
}

constexpr FieldName kSensor{"sensor", "sensor"};
constexpr FieldName kLatitude{"latitude", "latitude"};
constexpr FieldName kLongitude{"longitude", "longitude"};
constexpr FieldName kHeight{"heightAboveGroundM", "height_above_ground_m"};
constexpr FieldName kOrientation{"orientation", "orientation"};
constexpr FieldName kHeading{"headingDeg", "heading_deg"};
constexpr FieldName kPitch{"pitchDeg", "pitch_deg"};
constexpr FieldName kRoll{"rollDeg", "roll_deg"};
constexpr FieldName kQuaternion{"quaternion", "quaternion"};
constexpr FieldName kAccuracy{"horizontalAccuracyM", "horizontal_accuracy_m"};
constexpr FieldName kHeadingAccuracy{"headingAccuracyDeg", "heading_accuracy_deg"};
constexpr FieldName kIntrinsics{"intrinsics", "intrinsics"};
constexpr FieldName kOptions{"options", "options"};
constexpr FieldName kEstimate{"estimate", "estimate"};
constexpr FieldName kDeadline{"deadlineMs", "deadline_ms"};
constexpr FieldName kDiagnostics{"returnDiagnostics", "return_diagnostics"};

enum class Source { kNone, kUser, kFile, kPhoto };

// Sets `name` from the first source that has a value: the user, else (when the request file
// does not already give it) the photo. Records where it came from, and returns it.
Source Fill(json& object, FieldName name, const std::string& path, std::optional<double> user,
            std::optional<double> photo, const std::string& photo_source,
            std::vector<std::string>* provenance) {
  if (user) {
    Set(object, name, *user);
    provenance->push_back(path + ": command line");
    return Source::kUser;
  }
  if (Has(object, name)) {
    provenance->push_back(path + ": request file");
    return Source::kFile;
  }
  if (photo) {
    Set(object, name, *photo);
    provenance->push_back(path + ": " + photo_source);
    return Source::kPhoto;
  }
  return Source::kNone;
}

// A quaternion orientation from the request file as heading/pitch/roll, so that single angles
// given on the command line can replace their part of it.
bool QuaternionToAngles(json& orientation) {
  const json& q = orientation.at("quaternion");
  if (!q.is_object()) return false;
  QuaternionWxyz wxyz;
  for (auto [key, out] :
       {std::pair{"w", &wxyz.w}, {"x", &wxyz.x}, {"y", &wxyz.y}, {"z", &wxyz.z}}) {
    if (!q.contains(key) || !q[key].is_number()) return false;
    *out = q[key].get<double>();
  }
  Eigen::Matrix3d world_from_cam;
  if (!RotationFromQuaternion(wxyz, &world_from_cam)) return false;
  const HeadingPitchRoll hpr = HeadingPitchRollFromWorldFromCam(world_from_cam);
  orientation =
      json{{"headingDeg", hpr.heading_deg}, {"pitchDeg", hpr.pitch_deg}, {"rollDeg", hpr.roll_deg}};
  return true;
}

}  // namespace

std::optional<Eigen::Vector3d> DownInCamFromDevice(const Eigen::Vector3d& down_in_device) {
  if (!down_in_device.allFinite()) return std::nullopt;
  const Eigen::Vector2d in_screen = down_in_device.head<2>();
  // Within 20 degrees of the optical axis the screen-plane part says nothing about which side
  // of the phone was down.
  if (in_screen.norm() < std::sin(20.0 * M_PI / 180.0) * down_in_device.norm()) return std::nullopt;
  Eigen::Vector3d image_down = Eigen::Vector3d::Zero();
  if (std::abs(in_screen.x()) >= std::abs(in_screen.y())) {
    image_down.x() = in_screen.x() > 0 ? 1.0 : -1.0;
  } else {
    image_down.y() = in_screen.y() > 0 ? 1.0 : -1.0;
  }
  const Eigen::Vector3d optical_axis(0.0, 0.0, -1.0);  // the back camera looks out of the back
  const Eigen::Vector3d image_right = image_down.cross(optical_axis);  // x = y cross z
  return Eigen::Vector3d(down_in_device.dot(image_right), down_in_device.dot(image_down),
                         down_in_device.dot(optical_axis));
}

double FocalPixelsFrom35mm(double focal_length_35mm, int width, int height) {
  return focal_length_35mm / 36.0 * static_cast<double>(std::max(width, height));
}

StatusOr<PhotoRequest> BuildLocalizeRequest(const PhotoMetadata& photo, int width, int height,
                                            const json* base, const RequestOverrides& overrides) {
  PhotoRequest out;
  json request = json::object();
  if (base != nullptr) {
    if (!base->is_object()) return InvalidArgumentError("the request file is not a JSON object");
    // A DESIGN.md §4 scene file carries its request under "request".
    request =
        base->contains("request") && (*base)["request"].is_object() ? (*base)["request"] : *base;
    request.erase("image");
  }
  std::vector<std::string>& provenance = out.provenance;

  json& sensor = Child(request, kSensor);
  const Source latitude = Fill(sensor, kLatitude, "sensor.latitude", overrides.latitude_deg,
                               photo.latitude_deg, "EXIF GPSLatitude", &provenance);
  const Source longitude = Fill(sensor, kLongitude, "sensor.longitude", overrides.longitude_deg,
                                photo.longitude_deg, "EXIF GPSLongitude", &provenance);
  // An accuracy describes one fix: the photo's only goes with the photo's position.
  const bool position_from_photo = latitude == Source::kPhoto && longitude == Source::kPhoto;
  if (!Has(sensor, kLatitude) || !Has(sensor, kLongitude)) {
    return InvalidArgumentError(
        "the photo has no GPS position (EXIF GPSLatitude/GPSLongitude): give --lat and --lon, "
        "or --request with a sensor position");
  }
  Fill(sensor, kHeight, "sensor.heightAboveGroundM", overrides.height_above_ground_m, std::nullopt,
       "", &provenance);

  json& orientation = Child(sensor, kOrientation);
  bool heading_from_photo = false;
  const bool angles_given = overrides.heading_deg || overrides.pitch_deg || overrides.roll_deg;
  if (Has(orientation, kQuaternion)) {
    if (angles_given && !QuaternionToAngles(orientation)) {
      return InvalidArgumentError(
          "the request file's sensor.orientation.quaternion is not a valid {w, x, y, z}");
    }
    if (!angles_given) provenance.push_back("sensor.orientation: request file (quaternion)");
  }
  if (!Has(orientation, kQuaternion)) {
    // Gravity gives pitch and roll; the compass the heading.
    std::optional<double> pitch, roll;
    if (photo.down_in_device) {
      if (photo.exif_orientation != 1) {
        // Only the upright-stored photos of the Mapillary app carry the reading; other
        // orientations would need the camera-to-device mounting, which EXIF does not give.
        provenance.push_back("note: accelerometer not used for EXIF orientation " +
                             std::to_string(photo.exif_orientation));
      } else if (const std::optional<Eigen::Vector3d> down =
                     DownInCamFromDevice(*photo.down_in_device)) {
        double p = 0, r = 0;
        if (PitchRollFromDownInCam(*down, &p, &r)) {
          pitch = p;
          roll = r;
        }
      } else {
        provenance.push_back("note: accelerometer not used: the phone was held flat");
      }
    }
    heading_from_photo =
        Fill(orientation, kHeading, "sensor.orientation.headingDeg", overrides.heading_deg,
             photo.heading_deg, photo.heading_source, &provenance) == Source::kPhoto;
    Fill(orientation, kPitch, "sensor.orientation.pitchDeg", overrides.pitch_deg, pitch,
         "accelerometer (MAPAccelerometerVector)", &provenance);
    Fill(orientation, kRoll, "sensor.orientation.rollDeg", overrides.roll_deg, roll,
         "accelerometer (MAPAccelerometerVector)", &provenance);
    if (!Has(orientation, kHeading)) {
      return InvalidArgumentError(
          "the photo has no camera heading (EXIF GPSImgDirection with ref T, or the Mapillary "
          "app's compass): give --heading (degrees clockwise from true north)");
    }
    for (FieldName angle : {kPitch, kRoll}) {
      if (!Has(orientation, angle)) {
        Set(orientation, angle, 0.0);
        provenance.push_back(std::string("sensor.orientation.") + angle.camel +
                             ": 0 (no accelerometer reading; the server corrects it from the "
                             "photo's vertical lines if it is within a few degrees)");
      }
    }
  }
  Fill(sensor, kAccuracy, "sensor.horizontalAccuracyM", overrides.horizontal_accuracy_m,
       position_from_photo ? photo.horizontal_accuracy_m : std::nullopt,
       "GPS accuracy (EXIF GPSHPositioningError or MAPGPSAccuracyMeters)", &provenance);
  Fill(sensor, kHeadingAccuracy, "sensor.headingAccuracyDeg", overrides.heading_accuracy_deg,
       heading_from_photo ? photo.heading_accuracy_deg : std::nullopt,
       "Mapillary MAPCompassHeading.AccuracyDegrees", &provenance);

  if (overrides.fx) {
    Set(request, kIntrinsics, json{{"fx", *overrides.fx}, {"fy", *overrides.fx}});
    provenance.push_back("intrinsics: command line (fx)");
  } else if (overrides.horizontal_fov_deg) {
    Set(request, kIntrinsics, json{{"horizontalFovDeg", *overrides.horizontal_fov_deg}});
    provenance.push_back("intrinsics: command line (horizontal field of view)");
  } else if (Has(request, kIntrinsics)) {
    provenance.push_back("intrinsics: request file");
  } else if (photo.focal_length_35mm) {
    const double f = FocalPixelsFrom35mm(*photo.focal_length_35mm, width, height);
    Set(request, kIntrinsics, json{{"fx", f}, {"fy", f}});
    provenance.push_back("intrinsics: EXIF FocalLengthIn35mmFilm " +
                         std::to_string(static_cast<int>(*photo.focal_length_35mm)) +
                         " mm over the long side");
  } else {
    return InvalidArgumentError(
        "the photo does not say its focal length (EXIF FocalLengthIn35mmFilm): give --fx "
        "(pixels) or --hfov (degrees)");
  }

  if (overrides.estimate || overrides.deadline_ms || overrides.return_diagnostics) {
    json& options = Child(request, kOptions);
    if (overrides.estimate) Set(options, kEstimate, *overrides.estimate);
    if (overrides.deadline_ms) Set(options, kDeadline, *overrides.deadline_ms);
    if (overrides.return_diagnostics) Set(options, kDiagnostics, true);
  }
  for (const std::string& note : photo.notes) provenance.push_back("note: " + note);

  // What the server would say about it, said here.
  const wire::ApiErrorOr<wire::LocalizeRequestData> parsed =
      wire::ParseLocalizeRequestValue(request, {.image = wire::ImageField::kForbidden});
  if (!parsed.ok()) return InvalidArgumentError(parsed.error().message);
  const wire::ApiErrorOr<PinholeCamera> camera =
      wire::ResolveIntrinsics(parsed->intrinsics, width, height);
  if (!camera.ok()) return InvalidArgumentError(camera.error().message);
  out.request = std::move(request);
  out.camera = *camera;
  return out;
}

void UseIntrinsics(const PinholeCamera& camera, PhotoRequest* request) {
  Set(request->request, kIntrinsics,
      json{{"fx", camera.fx}, {"fy", camera.fy}, {"cx", camera.cx}, {"cy", camera.cy}});
  request->camera = camera;
}

}  // namespace citypose::client
