#pragma once

// What a phone photo says about where and how it was taken: the EXIF GPS position, the camera
// heading, the 35 mm equivalent focal length and, in photos from the Mapillary app, the
// compass and accelerometer readings it writes into ImageDescription as JSON. The client turns
// these into the sensor pose of a LocalizeRequest (sensor_from_photo.h).
//
// Parsing is by libexif (a well-kept parser of untrusted EXIF; Debian's libexif 0.6.24) and
// nlohmann-json; this file only picks fields and checks their formats. Nothing here fails: a
// photo without EXIF, or with a field of the wrong format or out of range, gives an absent
// field, and the field's problem is written to `notes` so the user can see why it was not used.

#include <Eigen/Core>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace citypose::client {

struct PhotoMetadata {
  // WGS84 degrees and metres above sea level (GPSLatitude/Longitude/Altitude with their refs).
  std::optional<double> latitude_deg;
  std::optional<double> longitude_deg;
  std::optional<double> altitude_m;
  // 1-sigma horizontal accuracy, metres: GPSHPositioningError, else the Mapillary app's
  // MAPGPSAccuracyMeters. (GPSDOP is not a distance and is not used.)
  std::optional<double> horizontal_accuracy_m;
  // Azimuth of the optical axis, degrees clockwise from true north: GPSImgDirection with
  // GPSImgDirectionRef "T", else Mapillary's MAPCompassHeading.TrueHeading. A magnetic
  // direction ("M") is not used: converting it needs the declination at the place and date.
  std::optional<double> heading_deg;
  std::string heading_source;                  // which of the two, for --explain
  std::optional<double> heading_accuracy_deg;  // Mapillary's MAPCompassHeading.AccuracyDegrees
  // Gravity in the device's axes (iOS Core Motion: x right, y up along the screen's long side
  // in portrait, z out of the screen), in g: Mapillary's MAPAccelerometerVector.
  std::optional<Eigen::Vector3d> down_in_device;
  std::optional<double> focal_length_35mm;  // FocalLengthIn35mmFilm, mm
  std::optional<double> focal_length_mm;    // FocalLength (needs the sensor size to be used)
  int exif_orientation = 1;                 // 1..8; 1 = the stored pixels are upright
  std::string camera_model;                 // Make and Model, or Mapillary's device model
  bool has_exif = false;
  std::vector<std::string> notes;  // fields present but not used, and why
};

// Reads the metadata of a JPEG (or any file libexif finds EXIF in; PNGs usually have none).
PhotoMetadata ReadPhotoMetadata(std::string_view file_bytes);

}  // namespace citypose::client
