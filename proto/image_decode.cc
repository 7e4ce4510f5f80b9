#include "proto/image_decode.h"

#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

namespace citypose::wire {
namespace {

uint32_t BigEndian32(const unsigned char* p) {
  return (uint32_t{p[0]} << 24) | (uint32_t{p[1]} << 16) | (uint32_t{p[2]} << 8) | uint32_t{p[3]};
}
uint16_t BigEndian16(const unsigned char* p) {
  return static_cast<uint16_t>((p[0] << 8) | p[1]);
}

ApiError Undecodable(const std::string& why) {
  return ApiError::InvalidArgument("image", "UNDECODABLE_IMAGE",
                                   "image could not be decoded: " + why);
}

ApiErrorOr<ImageHeader> ReadPngHeader(const unsigned char* p, size_t n) {
  // Signature (8) + IHDR length (4) + "IHDR" (4) + width (4) + height (4).
  if (n < 24) return Undecodable("truncated PNG header");
  if (BigEndian32(p + 8) != 13 || std::string_view(reinterpret_cast<const char*>(p + 12), 4) != "IHDR") {
    return Undecodable("PNG does not start with an IHDR chunk");
  }
  const uint32_t width = BigEndian32(p + 16);
  const uint32_t height = BigEndian32(p + 20);
  // PNG limits both to 2^31 - 1; anything bigger than an int is refused by the budget anyway.
  if (width == 0 || height == 0 || width > 0x7FFFFFFFu || height > 0x7FFFFFFFu) {
    return Undecodable("PNG size is zero or out of range");
  }
  return ImageHeader{ImageFormat::kPng, static_cast<int>(width), static_cast<int>(height)};
}

bool IsStartOfFrame(unsigned char marker) {
  // SOF0-SOF15 except DHT (C4), JPG (C8) and DAC (CC).
  return marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC;
}

ApiErrorOr<ImageHeader> ReadJpegHeader(const unsigned char* p, size_t n) {
  size_t i = 2;  // after SOI
  while (true) {
    // Markers are 0xFF followed by a code; any number of 0xFF fill bytes may precede the code.
    if (i >= n) return Undecodable("JPEG ends before its frame header (SOF)");
    if (p[i] != 0xFF) return Undecodable("JPEG marker expected at byte " + std::to_string(i));
    while (i < n && p[i] == 0xFF) ++i;
    if (i >= n) return Undecodable("JPEG ends before its frame header (SOF)");
    const unsigned char marker = p[i++];
    // Standalone markers carry no length.
    if (marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) continue;
    if (marker == 0xD9 || marker == 0xDA) return Undecodable("JPEG has no frame header (SOF)");
    if (i + 2 > n) return Undecodable("truncated JPEG segment");
    const uint16_t length = BigEndian16(p + i);
    if (length < 2) return Undecodable("JPEG segment with an invalid length");
    if (IsStartOfFrame(marker)) {
      // length (2), precision (1), height (2), width (2).
      if (i + 7 > n || length < 7) return Undecodable("truncated JPEG frame header");
      const int height = BigEndian16(p + i + 3);
      const int width = BigEndian16(p + i + 5);
      // Height 0 means "defined by a later DNL marker": legal but never produced by cameras,
      // and it would defeat the budget check, so it is refused.
      if (width == 0 || height == 0) return Undecodable("JPEG frame size is zero");
      return ImageHeader{ImageFormat::kJpeg, width, height};
    }
    i += length;
  }
}

// libjpeg decodes a truncated file "successfully" (grey below the cut, a warning on stderr),
// which would hand the estimator half a photo. Entropy-coded data never contains FF D9 (a
// literal FF is stuffed as FF 00), so a complete file has an EOI marker after its first
// start-of-scan; thumbnails in APP segments come before that scan and are skipped by length.
bool JpegHasEndOfImage(const unsigned char* p, size_t n) {
  size_t i = 2;
  while (i + 4 <= n) {
    if (p[i] != 0xFF) return false;
    while (i < n && p[i] == 0xFF) ++i;
    if (i >= n) return false;
    const unsigned char marker = p[i++];
    if (marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) continue;
    if (marker == 0xD9) return true;
    if (i + 2 > n) return false;
    const uint16_t length = BigEndian16(p + i);
    if (marker == 0xDA) {
      for (size_t j = i + length; j + 1 < n; ++j) {
        if (p[j] == 0xFF && p[j + 1] == 0xD9) return true;
      }
      return false;
    }
    i += length;
  }
  return false;
}

}  // namespace

ApiErrorOr<ImageHeader> ReadImageHeader(std::string_view bytes) {
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data());
  const size_t n = bytes.size();
  if (n == 0) return Undecodable("the image is empty");
  static constexpr unsigned char kPngSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  if (n >= 8 && std::equal(kPngSignature, kPngSignature + 8, p)) return ReadPngHeader(p, n);
  if (n >= 3 && p[0] == 0xFF && p[1] == 0xD8 && p[2] == 0xFF) return ReadJpegHeader(p, n);
  return Undecodable("only JPEG and PNG are accepted");
}

ApiErrorOr<ImageHeader> CheckImageBudget(std::string_view bytes, const DecodeOptions& options) {
  ApiErrorOr<ImageHeader> header = ReadImageHeader(bytes);
  if (!header.ok()) return header;
  const int64_t pixels = int64_t{header->width} * int64_t{header->height};
  if (header->width > options.max_side || header->height > options.max_side ||
      pixels > options.max_pixels) {
    return ApiError::InvalidArgument(
        "image", "IMAGE_TOO_LARGE",
        "image is " + std::to_string(header->width) + " x " + std::to_string(header->height) +
            " pixels; the limit is " + std::to_string(options.max_pixels) + " pixels and " +
            std::to_string(options.max_side) + " per side");
  }
  return header;
}

ApiErrorOr<cv::Mat> DecodeImage(std::string_view bytes, const DecodeOptions& options,
                                ImageHeader* header_out) {
  ApiErrorOr<ImageHeader> header = CheckImageBudget(bytes, options);
  if (!header.ok()) return header.error();
  // imdecode wants a Mat; this one wraps the caller's bytes without copying.
  if (bytes.size() > 0x7FFFFFFFu) return Undecodable("the image is larger than 2 GB");
  if (header->format == ImageFormat::kJpeg &&
      !JpegHasEndOfImage(reinterpret_cast<const unsigned char*>(bytes.data()), bytes.size())) {
    return Undecodable("truncated JPEG (no end-of-image marker)");
  }
  const cv::Mat encoded(1, static_cast<int>(bytes.size()), CV_8UC1,
                        const_cast<char*>(bytes.data()));
  cv::Mat image;
  try {
    // OpenCV reports corrupt data by returning an empty Mat and, for some codecs, by throwing.
    image = cv::imdecode(encoded, cv::IMREAD_COLOR | cv::IMREAD_IGNORE_ORIENTATION);
  } catch (const cv::Exception& e) {
    return Undecodable(std::string("decoder error: ") + e.what());
  }
  if (image.empty()) return Undecodable("corrupt or truncated image data");
  if (image.cols != header->width || image.rows != header->height) {
    return Undecodable("decoded size differs from the header");
  }
  if (header_out != nullptr) *header_out = *header;
  return image;
}

}  // namespace citypose::wire
