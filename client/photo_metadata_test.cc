#include "client/photo_metadata.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "client/exif_test_writer.h"

namespace citypose::client {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing_exif::ExifTag;
using testing_exif::JpegWithExif;

const fs::path kPhotos = fs::path(CITYPOSE_SHARED_DATA_DIR) / "photos";

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string PlainJpeg() {
  std::vector<uint8_t> bytes;
  cv::imencode(".jpg", cv::Mat(48, 64, CV_8UC3, cv::Scalar(90, 120, 150)), bytes);
  return std::string(bytes.begin(), bytes.end());
}

bool AnyNoteHas(const PhotoMetadata& m, const std::string& text) {
  for (const std::string& n : m.notes) {
    if (n.find(text) != std::string::npos) return true;
  }
  return false;
}

// A phone's photo as the EXIF standard writes it (not the Mapillary app's JSON).
std::vector<ExifTag> PhoneGpsTags() {
  using namespace testing_exif;
  return {
      Ascii(kIfdGps, 0x0001, "N"),
      Rationals(kIfdGps, 0x0002, {{40, 1}, {43, 1}, {132, 10}}),  // 40 43' 13.2"
      Ascii(kIfdGps, 0x0003, "W"),
      Rationals(kIfdGps, 0x0004, {{73, 1}, {59, 1}, {204, 10}}),  // 73 59' 20.4"
      Byte(kIfdGps, 0x0005, 1),                                   // below sea level
      Rationals(kIfdGps, 0x0006, {{25, 10}}),
      Ascii(kIfdGps, 0x0010, "T"),
      Rationals(kIfdGps, 0x0011, {{2630, 20}}),   // 131.5 degrees
      Rationals(kIfdGps, 0x001f, {{45, 10}}),     // GPSHPositioningError 4.5 m
      Short(kIfdExif, 0xa405, 26),                // FocalLengthIn35mmFilm
      Rationals(kIfdExif, 0x920a, {{425, 100}}),  // FocalLength 4.25 mm
      Short(kIfd0, 0x0112, 6),                    // Orientation: stored sideways
      Ascii(kIfd0, 0x010f, "Acme"),
      Ascii(kIfd0, 0x0110, "Phone 3"),
  };
}

class ReadPhotoMetadataByteOrder : public ::testing::TestWithParam<bool> {};

// Both TIFF byte orders: many cameras write big-endian ("MM") EXIF.
TEST_P(ReadPhotoMetadataByteOrder, ReadsTheStandardGpsDirectionFocalAndOrientationTags) {
  const PhotoMetadata m =
      ReadPhotoMetadata(JpegWithExif(PlainJpeg(), PhoneGpsTags(), /*big_endian=*/GetParam()));
  EXPECT_TRUE(m.has_exif);
  ASSERT_TRUE(m.latitude_deg && m.longitude_deg);
  EXPECT_NEAR(*m.latitude_deg, 40.0 + 43.0 / 60 + 13.2 / 3600, 1e-12);
  EXPECT_NEAR(*m.longitude_deg, -(73.0 + 59.0 / 60 + 20.4 / 3600), 1e-12);
  ASSERT_TRUE(m.altitude_m);
  EXPECT_DOUBLE_EQ(*m.altitude_m, -2.5);
  ASSERT_TRUE(m.heading_deg);
  EXPECT_DOUBLE_EQ(*m.heading_deg, 131.5);
  EXPECT_FALSE(m.heading_accuracy_deg);
  ASSERT_TRUE(m.horizontal_accuracy_m);
  EXPECT_DOUBLE_EQ(*m.horizontal_accuracy_m, 4.5);
  ASSERT_TRUE(m.focal_length_35mm);
  EXPECT_DOUBLE_EQ(*m.focal_length_35mm, 26.0);
  ASSERT_TRUE(m.focal_length_mm);
  EXPECT_DOUBLE_EQ(*m.focal_length_mm, 4.25);
  EXPECT_EQ(m.exif_orientation, 6);
  EXPECT_EQ(m.camera_model, "Acme Phone 3");
  EXPECT_FALSE(m.down_in_device);
  EXPECT_TRUE(m.notes.empty()) << m.notes.front();
}

INSTANTIATE_TEST_SUITE_P(LittleAndBigEndian, ReadPhotoMetadataByteOrder, ::testing::Bool());

TEST(ReadPhotoMetadata, MissingOrUnknownReferencesAreNotGuessed) {
  using namespace testing_exif;
  // No hemisphere for the longitude: a western photo must not land in the east.
  PhotoMetadata m = ReadPhotoMetadata(JpegWithExif(
      PlainJpeg(),
      {Ascii(kIfdGps, 0x0001, "N"), Rationals(kIfdGps, 0x0002, {{40, 1}, {43, 1}, {132, 10}}),
       Rationals(kIfdGps, 0x0004, {{73, 1}, {59, 1}, {204, 10}}),
       Rationals(kIfdGps, 0x0011, {{90, 1}})}));  // no direction ref
  EXPECT_FALSE(m.latitude_deg);
  EXPECT_FALSE(m.longitude_deg);
  EXPECT_FALSE(m.heading_deg);
  EXPECT_TRUE(AnyNoteHas(m, "GPSLongitudeRef is missing"));
  EXPECT_TRUE(AnyNoteHas(m, "GPSImgDirectionRef is missing or not T"));
  m = ReadPhotoMetadata(JpegWithExif(
      PlainJpeg(),
      {Ascii(kIfdGps, 0x0001, "Q"), Rationals(kIfdGps, 0x0002, {{1, 1}, {0, 1}, {0, 1}}),
       Ascii(kIfdGps, 0x0003, "E"), Rationals(kIfdGps, 0x0004, {{1, 1}, {0, 1}, {0, 1}})}));
  EXPECT_FALSE(m.latitude_deg);
  EXPECT_TRUE(AnyNoteHas(m, "GPSLatitudeRef is missing or not N or S"));
}

TEST(ReadPhotoMetadata, CoreLocationsInvalidHeadingsAreNotUsed) {
  using namespace testing_exif;
  for (const char* description :
       {R"({"MAPCompassHeading":{"TrueHeading":-1,"AccuracyDegrees":10}})",
        R"({"MAPCompassHeading":{"TrueHeading":120,"AccuracyDegrees":-1}})",
        R"({"MAPCompassHeading":{"TrueHeading":361}})"}) {
    SCOPED_TRACE(description);
    const PhotoMetadata m =
        ReadPhotoMetadata(JpegWithExif(PlainJpeg(), {Ascii(kIfd0, 0x010e, description)}));
    EXPECT_FALSE(m.heading_deg);
    EXPECT_FALSE(m.heading_accuracy_deg);
    EXPECT_TRUE(AnyNoteHas(m, "TrueHeading is missing, out of [0, 360] or marked invalid"));
  }
}

TEST(ReadPhotoMetadata, RefusesMagneticDirectionsAndMalformedFieldsWithANote) {
  using namespace testing_exif;
  const PhotoMetadata m = ReadPhotoMetadata(JpegWithExif(
      PlainJpeg(),
      {
          Ascii(kIfdGps, 0x0001, "N"),
          Short(kIfdGps, 0x0002, 40),  // latitude as a SHORT: wrong format
          Ascii(kIfdGps, 0x0003, "W"), Rationals(kIfdGps, 0x0004, {{73, 1}, {59, 1}, {204, 10}}),
          Ascii(kIfdGps, 0x0010, "M"), Rationals(kIfdGps, 0x0011, {{100, 1}}),
          Rationals(kIfdExif, 0x920a, {{4, 0}}),  // zero denominator
          Short(kIfd0, 0x0112, 9),                // no such orientation
      }));
  EXPECT_FALSE(m.latitude_deg);
  EXPECT_FALSE(m.longitude_deg);  // one coordinate alone is not a position
  EXPECT_FALSE(m.heading_deg);
  EXPECT_FALSE(m.focal_length_mm);
  EXPECT_EQ(m.exif_orientation, 1);
  EXPECT_EQ(std::count_if(m.notes.begin(), m.notes.end(),
                          [](const std::string& n) {
                            return n.find("GPSLatitude has an unexpected format") !=
                                   std::string::npos;
                          }),
            1);  // one note for one bad entry, not one per degree/minute/second
  EXPECT_TRUE(AnyNoteHas(m, "only one of GPSLatitude and GPSLongitude"));
  EXPECT_TRUE(AnyNoteHas(m, "magnetic"));
  EXPECT_TRUE(AnyNoteHas(m, "FocalLength has a zero denominator"));
  EXPECT_TRUE(AnyNoteHas(m, "Orientation is not in 1..8"));
}

TEST(ReadPhotoMetadata, OutOfRangeCoordinatesAreNotUsed) {
  using namespace testing_exif;
  const PhotoMetadata m = ReadPhotoMetadata(JpegWithExif(
      PlainJpeg(),
      {Ascii(kIfdGps, 0x0001, "N"), Rationals(kIfdGps, 0x0002, {{95, 1}, {0, 1}, {0, 1}}),
       Ascii(kIfdGps, 0x0003, "E"), Rationals(kIfdGps, 0x0004, {{10, 1}, {0, 1}, {0, 1}})}));
  EXPECT_FALSE(m.latitude_deg);
  EXPECT_TRUE(AnyNoteHas(m, "GPSLatitude is out of range"));
}

TEST(ReadPhotoMetadata, ReadsTheMapillaryAppsJsonAndChecksIt) {
  using namespace testing_exif;
  const std::string description =
      R"({"MAPCompassHeading":{"TrueHeading":359.5,"AccuracyDegrees":12},)"
      R"("MAPAccelerometerVector":{"x":0.99,"y":"0.03","z":0.05},)"
      R"("MAPGPSAccuracyMeters":"6.000000","MAPDeviceModel":"iPhone4,1"})";
  const PhotoMetadata m =
      ReadPhotoMetadata(JpegWithExif(PlainJpeg(), {Ascii(kIfd0, 0x010e, description)}));
  ASSERT_TRUE(m.heading_deg && m.heading_accuracy_deg && m.horizontal_accuracy_m);
  EXPECT_DOUBLE_EQ(*m.heading_deg, 359.5);
  EXPECT_DOUBLE_EQ(*m.heading_accuracy_deg, 12.0);
  EXPECT_DOUBLE_EQ(*m.horizontal_accuracy_m, 6.0);
  ASSERT_TRUE(m.down_in_device);
  EXPECT_TRUE(m.down_in_device->isApprox(Eigen::Vector3d(0.99, 0.03, 0.05)));
  EXPECT_EQ(m.camera_model, "iPhone4,1");

  // A phone in motion does not measure gravity; a damaged description is not JSON.
  const PhotoMetadata moving = ReadPhotoMetadata(JpegWithExif(
      PlainJpeg(), {Ascii(kIfd0, 0x010e, R"({"MAPAccelerometerVector":{"x":2.9,"y":0,"z":0}})")}));
  EXPECT_FALSE(moving.down_in_device);
  EXPECT_TRUE(AnyNoteHas(moving, "not near 1 g"));
  const PhotoMetadata damaged = ReadPhotoMetadata(
      JpegWithExif(PlainJpeg(), {Ascii(kIfd0, 0x010e, R"({"MAPCompassHeading":{"TrueH)")}));
  EXPECT_FALSE(damaged.heading_deg);
  EXPECT_TRUE(AnyNoteHas(damaged, "does not parse"));
}

TEST(ReadPhotoMetadata, PhotosWithoutExifAndGarbageGiveNothingAndNeverCrash) {
  EXPECT_FALSE(ReadPhotoMetadata(PlainJpeg()).has_exif);
  std::vector<uint8_t> png;
  cv::imencode(".png", cv::Mat(8, 8, CV_8UC3, cv::Scalar::all(7)), png);
  EXPECT_FALSE(ReadPhotoMetadata(std::string(png.begin(), png.end())).has_exif);
  EXPECT_FALSE(ReadPhotoMetadata("").has_exif);
  EXPECT_FALSE(ReadPhotoMetadata("not an image at all").has_exif);
  // Every truncation of a photo with EXIF: whatever is read must be in range.
  const std::string full = JpegWithExif(PlainJpeg(), PhoneGpsTags());
  for (size_t n = 0; n < 400 && n < full.size(); ++n) {
    const PhotoMetadata m = ReadPhotoMetadata(std::string_view(full).substr(0, n));
    EXPECT_LE(std::abs(m.latitude_deg.value_or(0.0)), 90.0);
    EXPECT_LT(m.heading_deg.value_or(0.0), 360.0);
  }
}

// The OpenSfM sample photos of ../shared/data/photos (iPhone 4S, Mapillary app), against the
// values its README lists (read there with exiftool 12.57).
TEST(ReadPhotoMetadata, RealMapillaryPhotosMatchTheirReadme) {
  if (!fs::exists(kPhotos / "lund" / "05.jpg")) {
    GTEST_SKIP() << "no " << kPhotos << " (the shared data is not beside the checkout)";
  }
  struct Expected {
    const char* file;
    double lat, lon, alt, heading, heading_accuracy, gps_accuracy;
  };
  for (const Expected& e : {Expected{"berlin/01.jpg", 52.5189167, 13.4002944, 27, 54.74463, 10, 5},
                            Expected{"berlin/03.jpg", 52.5190472, 13.4004472, 39, 61.76562, 10, 5},
                            Expected{"lund/01.jpg", 55.6981667, 13.1953889, 37, 179.2156, 21, 10},
                            Expected{"lund/05.jpg", 55.6983028, 13.1950972, 40, 183.8932, 20, 5}}) {
    SCOPED_TRACE(e.file);
    const PhotoMetadata m = ReadPhotoMetadata(ReadFile(kPhotos / e.file));
    ASSERT_TRUE(m.latitude_deg && m.longitude_deg && m.altitude_m && m.heading_deg);
    EXPECT_NEAR(*m.latitude_deg, e.lat, 1e-7);
    EXPECT_NEAR(*m.longitude_deg, e.lon, 1e-7);
    EXPECT_NEAR(*m.altitude_m, e.alt, 1e-9);
    EXPECT_NEAR(*m.heading_deg, e.heading, 1e-9);
    ASSERT_TRUE(m.heading_accuracy_deg && m.horizontal_accuracy_m && m.focal_length_35mm);
    EXPECT_EQ(*m.heading_accuracy_deg, e.heading_accuracy);
    EXPECT_EQ(*m.horizontal_accuracy_m, e.gps_accuracy);
    EXPECT_EQ(*m.focal_length_35mm, 35.0);
    EXPECT_NEAR(*m.focal_length_mm, 4.3, 1e-9);
    EXPECT_EQ(m.exif_orientation, 1);
    EXPECT_EQ(m.camera_model, "iPhone4,1");
    ASSERT_TRUE(m.down_in_device);
    EXPECT_NEAR(m.down_in_device->norm(), 1.0, 0.1);
  }
}

}  // namespace
}  // namespace citypose::client
