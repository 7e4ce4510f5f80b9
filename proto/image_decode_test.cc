#include "proto/image_decode.h"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

namespace citypose::wire {
namespace {

std::string Encode(const cv::Mat& image, const std::string& ext) {
  std::vector<uchar> buffer;
  EXPECT_TRUE(cv::imencode(ext, image, buffer));
  return std::string(buffer.begin(), buffer.end());
}

cv::Mat TestImage(int width, int height) {
  cv::Mat image(height, width, CV_8UC3, cv::Scalar(40, 80, 120));
  cv::rectangle(image, {width / 4, height / 4}, {width / 2, height / 2}, {250, 250, 250}, -1);
  return image;
}

void PutBigEndian32(std::string* s, size_t at, uint32_t v) {
  (*s)[at] = static_cast<char>(v >> 24);
  (*s)[at + 1] = static_cast<char>(v >> 16);
  (*s)[at + 2] = static_cast<char>(v >> 8);
  (*s)[at + 3] = static_cast<char>(v);
}

TEST(ImageDecodeTest, ReadsPngAndJpegHeaders) {
  auto png = ReadImageHeader(Encode(TestImage(64, 48), ".png"));
  ASSERT_TRUE(png.ok()) << png.error().message;
  EXPECT_EQ(png->format, ImageFormat::kPng);
  EXPECT_EQ(png->width, 64);
  EXPECT_EQ(png->height, 48);

  auto jpeg = ReadImageHeader(Encode(TestImage(640, 480), ".jpg"));
  ASSERT_TRUE(jpeg.ok()) << jpeg.error().message;
  EXPECT_EQ(jpeg->format, ImageFormat::kJpeg);
  EXPECT_EQ(jpeg->width, 640);
  EXPECT_EQ(jpeg->height, 480);

  // Progressive JPEG has a SOF2 frame header.
  std::vector<uchar> buffer;
  ASSERT_TRUE(cv::imencode(".jpg", TestImage(33, 17), buffer, {cv::IMWRITE_JPEG_PROGRESSIVE, 1}));
  auto progressive = ReadImageHeader(std::string(buffer.begin(), buffer.end()));
  ASSERT_TRUE(progressive.ok()) << progressive.error().message;
  EXPECT_EQ(progressive->width, 33);
  EXPECT_EQ(progressive->height, 17);
}

TEST(ImageDecodeTest, DecodesToBgr) {
  for (const char* ext : {".png", ".jpg"}) {
    ImageHeader header;
    auto image = DecodeImage(Encode(TestImage(80, 60), ext), {}, &header);
    ASSERT_TRUE(image.ok()) << ext << ": " << image.error().message;
    EXPECT_EQ(image->cols, 80);
    EXPECT_EQ(image->rows, 60);
    EXPECT_EQ(image->type(), CV_8UC3);
    EXPECT_EQ(header.width, 80);
  }
  // Grey PNGs come out as BGR too: the estimator gets one pixel format.
  cv::Mat grey(10, 12, CV_8UC1, cv::Scalar(7));
  auto image = DecodeImage(Encode(grey, ".png"), {});
  ASSERT_TRUE(image.ok());
  EXPECT_EQ(image->type(), CV_8UC3);
}

TEST(ImageDecodeTest, RefusesAHugePngFromItsHeaderWithoutDecoding) {
  // A real small PNG whose IHDR claims 60000 x 60000: if the decoder ran, it would try to
  // allocate 10.8 GB. The CRC is now wrong too, which does not matter: nothing reads past IHDR.
  std::string png = Encode(TestImage(8, 8), ".png");
  PutBigEndian32(&png, 16, 60000);
  PutBigEndian32(&png, 20, 60000);
  auto header = ReadImageHeader(png);
  ASSERT_TRUE(header.ok());
  EXPECT_EQ(header->width, 60000);
  auto image = DecodeImage(png, {});
  ASSERT_FALSE(image.ok());
  EXPECT_EQ(image.error().http_code, 400);
  EXPECT_EQ(image.error().details.at(0).field, "image");
  EXPECT_EQ(image.error().details.at(0).reason, "IMAGE_TOO_LARGE");
}

TEST(ImageDecodeTest, RefusesAHugeJpegFromItsFrameHeader) {
  std::string jpeg = Encode(TestImage(16, 16), ".jpg");
  // Find SOF0 and rewrite its size to 60000 x 60000.
  const size_t sof = jpeg.find("\xFF\xC0");
  ASSERT_NE(sof, std::string::npos);
  jpeg[sof + 5] = static_cast<char>(0xEA);
  jpeg[sof + 6] = static_cast<char>(0x60);
  jpeg[sof + 7] = static_cast<char>(0xEA);
  jpeg[sof + 8] = static_cast<char>(0x60);
  DecodeOptions options;
  options.max_pixels = 1'000'000;
  options.max_side = 100'000;
  auto image = DecodeImage(jpeg, options);
  ASSERT_FALSE(image.ok());
  EXPECT_EQ(image.error().details.at(0).reason, "IMAGE_TOO_LARGE");
  // The per-side limit alone catches a 40000 x 1 strip.
  auto small = CheckImageBudget(Encode(TestImage(200, 1), ".png"), {.max_pixels = 1000000, .max_side = 100});
  ASSERT_FALSE(small.ok());
  EXPECT_EQ(small.error().details.at(0).reason, "IMAGE_TOO_LARGE");
}

TEST(ImageDecodeTest, UndecodableInputsAre400) {
  const std::string png = Encode(TestImage(64, 64), ".png");
  const std::string jpeg = Encode(TestImage(64, 64), ".jpg");
  const std::vector<std::string> bad = {
      "",
      "hello world",
      "GIF89a\x01\x00\x01\x00",
      png.substr(0, 20),   // truncated before IHDR ends
      png.substr(0, 60),   // header fine, data truncated
      jpeg.substr(0, 4),   // SOI only
      jpeg.substr(0, jpeg.size() / 3),
      jpeg.substr(0, jpeg.size() - 2),  // everything but the EOI marker
      std::string("\xFF\xD8\xFF\xD9", 4),  // SOI EOI, no frame
  };
  for (const std::string& bytes : bad) {
    auto image = DecodeImage(bytes, {});
    ASSERT_FALSE(image.ok()) << "size " << bytes.size();
    EXPECT_EQ(image.error().http_code, 400);
    EXPECT_EQ(image.error().details.at(0).field, "image");
    EXPECT_EQ(image.error().details.at(0).reason, "UNDECODABLE_IMAGE");
  }
}

}  // namespace
}  // namespace citypose::wire
