#include "client/photo_metadata.h"

#include <libexif/exif-data.h>

#include <cmath>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>

namespace citypose::client {
namespace {

struct ExifDataDeleter {
  void operator()(ExifData* data) const { exif_data_unref(data); }
};

class ExifReader {
 public:
  ExifReader(ExifData* data, std::vector<std::string>* notes)
      : data_(data), order_(exif_data_get_byte_order(data)), notes_(notes) {}

  // The entry of `tag` in `ifd` when it has `format` and at least `components` values that
  // its data really holds; otherwise nullptr (a note when the entry exists but is malformed).
  const ExifEntry* Entry(ExifIfd ifd, ExifTag tag, ExifFormat format, unsigned components,
                         const char* name) const {
    const ExifEntry* e = exif_content_get_entry(data_->ifd[ifd], tag);
    if (e == nullptr) return nullptr;
    const unsigned size = exif_format_get_size(format);
    if (e->format != format || e->components < components || e->data == nullptr ||
        e->size < components * size) {
      notes_->push_back(std::string("EXIF ") + name + " has an unexpected format; not used");
      return nullptr;
    }
    return e;
  }

  // The first `count` rationals of the entry, read and checked once (one note for a bad entry).
  std::optional<std::vector<double>> Rationals(ExifIfd ifd, ExifTag tag, const char* name,
                                               unsigned count) const {
    const ExifEntry* e = Entry(ifd, tag, EXIF_FORMAT_RATIONAL, count, name);
    if (e == nullptr) return std::nullopt;
    std::vector<double> values;
    for (unsigned i = 0; i < count; ++i) {
      const ExifRational r = exif_get_rational(e->data + 8 * i, order_);
      if (r.denominator == 0) {
        notes_->push_back(std::string("EXIF ") + name + " has a zero denominator; not used");
        return std::nullopt;
      }
      values.push_back(static_cast<double>(r.numerator) / static_cast<double>(r.denominator));
    }
    return values;
  }

  std::optional<double> Rational(ExifIfd ifd, ExifTag tag, const char* name) const {
    const std::optional<std::vector<double>> v = Rationals(ifd, tag, name, 1);
    if (!v) return std::nullopt;
    return v->front();
  }

  std::optional<int> Short(ExifIfd ifd, ExifTag tag, const char* name) const {
    const ExifEntry* e = Entry(ifd, tag, EXIF_FORMAT_SHORT, 1, name);
    if (e == nullptr) return std::nullopt;
    return static_cast<int>(exif_get_short(e->data, order_));
  }

  std::optional<uint8_t> Byte(ExifIfd ifd, ExifTag tag, const char* name) const {
    const ExifEntry* e = Entry(ifd, tag, EXIF_FORMAT_BYTE, 1, name);
    if (e == nullptr) return std::nullopt;
    return e->data[0];
  }

  // ASCII values are NUL-terminated in the file, but a damaged one may not be.
  std::optional<std::string> Ascii(ExifIfd ifd, ExifTag tag, const char* name) const {
    const ExifEntry* e = Entry(ifd, tag, EXIF_FORMAT_ASCII, 1, name);
    if (e == nullptr) return std::nullopt;
    const char* text = reinterpret_cast<const char*>(e->data);
    std::string value(text, std::min<size_t>(e->size, e->components));
    if (const size_t nul = value.find('\0'); nul != std::string::npos) value.resize(nul);
    return value;
  }

  // Degrees from a GPS degrees/minutes/seconds triple and its hemisphere reference, which
  // must be there: without it a southern or western photo would land a hemisphere away.
  std::optional<double> GpsAngle(ExifTag value_tag, ExifTag ref_tag, const char* name,
                                 const char* ref_name, const char* refs, double limit) const {
    const std::optional<std::vector<double>> dms = Rationals(EXIF_IFD_GPS, value_tag, name, 3);
    if (!dms) return std::nullopt;
    double deg = (*dms)[0] + (*dms)[1] / 60.0 + (*dms)[2] / 3600.0;
    const std::optional<std::string> ref = Ascii(EXIF_IFD_GPS, ref_tag, ref_name);
    if (!ref || ref->size() != 1 || (ref->front() != refs[0] && ref->front() != refs[1])) {
      notes_->push_back(std::string("EXIF ") + ref_name + " is missing or not " + refs[0] + " or " +
                        refs[1] + "; " + name + " not used");
      return std::nullopt;
    }
    if (ref->front() == refs[1]) deg = -deg;
    if (!(std::abs(deg) <= limit)) {
      notes_->push_back(std::string("EXIF ") + name + " is out of range; not used");
      return std::nullopt;
    }
    return deg;
  }

 private:
  ExifData* data_;
  ExifByteOrder order_;
  std::vector<std::string>* notes_;
};

std::optional<double> FiniteNumber(const nlohmann::json& object, const char* key) {
  if (!object.is_object()) return std::nullopt;
  const auto it = object.find(key);
  if (it == object.end()) return std::nullopt;
  double v = std::numeric_limits<double>::quiet_NaN();
  if (it->is_number()) {
    v = it->get<double>();
  } else if (it->is_string()) {  // the app writes some numbers as strings
    try {
      size_t used = 0;
      const std::string& text = it->get_ref<const std::string&>();
      v = std::stod(text, &used);
      if (used != text.size()) return std::nullopt;
    } catch (const std::exception&) {
      return std::nullopt;
    }
  }
  if (!std::isfinite(v)) return std::nullopt;
  return v;
}

// The Mapillary app's JSON in ImageDescription: compass, accelerometer, GPS accuracy.
void ReadMapillaryDescription(const std::string& description, PhotoMetadata* out) {
  if (description.empty() || description.front() != '{') return;
  const nlohmann::json j = nlohmann::json::parse(description, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) {
    out->notes.push_back("ImageDescription looks like JSON but does not parse; not used");
    return;
  }
  if (!j.contains("MAPCompassHeading") && !j.contains("MAPAccelerometerVector")) return;
  if (!out->heading_deg) {
    if (const auto compass = j.find("MAPCompassHeading"); compass != j.end()) {
      // Core Location's conventions: a negative heading is "not determined", a negative
      // accuracy an invalid heading.
      const std::optional<double> heading = FiniteNumber(*compass, "TrueHeading");
      const std::optional<double> accuracy = FiniteNumber(*compass, "AccuracyDegrees");
      if (heading && *heading >= 0.0 && *heading <= 360.0 && !(accuracy && *accuracy < 0.0)) {
        out->heading_deg = std::fmod(*heading, 360.0);
        out->heading_source = "Mapillary MAPCompassHeading.TrueHeading";
        if (accuracy && *accuracy > 0.0 && *accuracy <= 180.0) out->heading_accuracy_deg = accuracy;
      } else {
        out->notes.push_back(
            "MAPCompassHeading.TrueHeading is missing, out of [0, 360] or marked invalid by a "
            "negative AccuracyDegrees; not used");
      }
    }
  }
  if (const auto accel = j.find("MAPAccelerometerVector"); accel != j.end()) {
    const std::optional<double> x = FiniteNumber(*accel, "x");
    const std::optional<double> y = FiniteNumber(*accel, "y");
    const std::optional<double> z = FiniteNumber(*accel, "z");
    const Eigen::Vector3d v(x.value_or(0.0), y.value_or(0.0), z.value_or(0.0));
    // At rest the reading is 1 g; far from it the phone was moving and the vector is not gravity.
    if (x && y && z && v.norm() > 0.5 && v.norm() < 1.5) {
      out->down_in_device = v;
    } else {
      out->notes.push_back("MAPAccelerometerVector missing or not near 1 g; not used");
    }
  }
  if (!out->horizontal_accuracy_m) {
    const std::optional<double> accuracy = FiniteNumber(j, "MAPGPSAccuracyMeters");
    if (accuracy && *accuracy > 0.0 && *accuracy < 1e5) out->horizontal_accuracy_m = accuracy;
  }
  if (out->camera_model.empty()) {
    if (const auto model = j.find("MAPDeviceModel"); model != j.end() && model->is_string()) {
      out->camera_model = model->get<std::string>();
    }
  }
}

}  // namespace

PhotoMetadata ReadPhotoMetadata(std::string_view file_bytes) {
  PhotoMetadata out;
  if (file_bytes.empty() || file_bytes.size() > std::numeric_limits<unsigned>::max()) return out;
  std::unique_ptr<ExifData, ExifDataDeleter> data(exif_data_new());
  if (data == nullptr) return out;
  // Read what the file holds: no default entries added, no tags dropped as unknown (newer ones
  // such as GPSHPositioningError).
  exif_data_unset_option(data.get(), EXIF_DATA_OPTION_FOLLOW_SPECIFICATION);
  exif_data_unset_option(data.get(), EXIF_DATA_OPTION_IGNORE_UNKNOWN_TAGS);
  exif_data_load_data(data.get(), reinterpret_cast<const unsigned char*>(file_bytes.data()),
                      static_cast<unsigned>(file_bytes.size()));
  bool any = false;
  for (int ifd = 0; ifd < EXIF_IFD_COUNT; ++ifd) {
    any = any || (data->ifd[ifd] != nullptr && data->ifd[ifd]->count > 0);
  }
  if (!any) return out;
  out.has_exif = true;
  const ExifReader exif(data.get(), &out.notes);

  out.latitude_deg = exif.GpsAngle(static_cast<ExifTag>(EXIF_TAG_GPS_LATITUDE),
                                   static_cast<ExifTag>(EXIF_TAG_GPS_LATITUDE_REF), "GPSLatitude",
                                   "GPSLatitudeRef", "NS", 90.0);
  out.longitude_deg = exif.GpsAngle(static_cast<ExifTag>(EXIF_TAG_GPS_LONGITUDE),
                                    static_cast<ExifTag>(EXIF_TAG_GPS_LONGITUDE_REF),
                                    "GPSLongitude", "GPSLongitudeRef", "EW", 180.0);
  if (out.latitude_deg.has_value() != out.longitude_deg.has_value()) {
    out.notes.push_back("EXIF has only one of GPSLatitude and GPSLongitude; neither used");
    out.latitude_deg.reset();
    out.longitude_deg.reset();
  }
  if (std::optional<double> alt =
          exif.Rational(EXIF_IFD_GPS, static_cast<ExifTag>(EXIF_TAG_GPS_ALTITUDE), "GPSAltitude")) {
    const std::optional<uint8_t> below =
        exif.Byte(EXIF_IFD_GPS, static_cast<ExifTag>(EXIF_TAG_GPS_ALTITUDE_REF), "GPSAltitudeRef");
    out.altitude_m = below.value_or(0) == 1 ? -*alt : *alt;
  }
  out.horizontal_accuracy_m = exif.Rational(
      EXIF_IFD_GPS, static_cast<ExifTag>(EXIF_TAG_GPS_H_POSITIONING_ERROR), "GPSHPositioningError");
  if (out.horizontal_accuracy_m && !(*out.horizontal_accuracy_m > 0.0)) {
    out.horizontal_accuracy_m.reset();
  }
  if (std::optional<double> direction = exif.Rational(
          EXIF_IFD_GPS, static_cast<ExifTag>(EXIF_TAG_GPS_IMG_DIRECTION), "GPSImgDirection")) {
    const std::optional<std::string> ref = exif.Ascii(
        EXIF_IFD_GPS, static_cast<ExifTag>(EXIF_TAG_GPS_IMG_DIRECTION_REF), "GPSImgDirectionRef");
    if (!ref || *ref != "T") {
      out.notes.push_back(
          ref && *ref == "M"
              ? "EXIF GPSImgDirection is magnetic (ref M): needs the local declination; not used"
              : "EXIF GPSImgDirectionRef is missing or not T (true north); GPSImgDirection not "
                "used");
    } else if (*direction >= 0.0 && *direction <= 360.0) {
      out.heading_deg = std::fmod(*direction, 360.0);
      out.heading_source = "EXIF GPSImgDirection";
    } else {
      out.notes.push_back("EXIF GPSImgDirection is out of [0, 360]; not used");
    }
  }
  out.focal_length_mm = exif.Rational(EXIF_IFD_EXIF, EXIF_TAG_FOCAL_LENGTH, "FocalLength");
  if (std::optional<int> f35 =
          exif.Short(EXIF_IFD_EXIF, EXIF_TAG_FOCAL_LENGTH_IN_35MM_FILM, "FocalLengthIn35mmFilm");
      f35 && *f35 > 0) {
    out.focal_length_35mm = *f35;
  }
  if (std::optional<int> orientation =
          exif.Short(EXIF_IFD_0, EXIF_TAG_ORIENTATION, "Orientation")) {
    if (*orientation >= 1 && *orientation <= 8) {
      out.exif_orientation = *orientation;
    } else {
      out.notes.push_back("EXIF Orientation is not in 1..8; taken as 1");
    }
  }
  const std::string make = exif.Ascii(EXIF_IFD_0, EXIF_TAG_MAKE, "Make").value_or("");
  const std::string model = exif.Ascii(EXIF_IFD_0, EXIF_TAG_MODEL, "Model").value_or("");
  out.camera_model = make.empty() || model.rfind(make, 0) == 0 ? model : make + " " + model;
  if (std::optional<std::string> description =
          exif.Ascii(EXIF_IFD_0, EXIF_TAG_IMAGE_DESCRIPTION, "ImageDescription")) {
    ReadMapillaryDescription(*description, &out);
  }
  return out;
}

}  // namespace citypose::client
