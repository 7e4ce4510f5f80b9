#pragma once

// Uploaded photos: JPEG and PNG only. The size is read from the file header (JPEG SOF, PNG
// IHDR) and checked against a pixel budget BEFORE anything is decoded, so a 60000 x 60000 PNG
// (a few kilobytes on the wire, 10 GB decoded) is refused without allocating.

#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <string_view>

#include "proto/api_error.h"

namespace citypose::wire {

enum class ImageFormat { kJpeg, kPng };

struct ImageHeader {
  ImageFormat format = ImageFormat::kJpeg;
  int width = 0;
  int height = 0;
};

// Reads the format and size from the first bytes. Errors (400, field "image"): reason
// UNDECODABLE_IMAGE for anything that is not a JPEG or PNG with a readable header.
ApiErrorOr<ImageHeader> ReadImageHeader(std::string_view bytes);

struct DecodeOptions {
  int64_t max_pixels = 50'000'000;  // width * height above this: IMAGE_TOO_LARGE
  int max_side = 30'000;            // either side above this: IMAGE_TOO_LARGE
};

// Header check, then an 8-bit 3-channel BGR decode with OpenCV (EXIF orientation is NOT applied:
// the intrinsics refer to the stored pixel grid). Errors (400, field "image"): IMAGE_TOO_LARGE,
// UNDECODABLE_IMAGE (also when the decoded size disagrees with the header).
ApiErrorOr<cv::Mat> DecodeImage(std::string_view bytes, const DecodeOptions& options,
                                ImageHeader* header = nullptr);

// Only the budget part of DecodeImage, for callers that want to refuse early (the server does
// this on the I/O thread before queueing the request).
ApiErrorOr<ImageHeader> CheckImageBudget(std::string_view bytes, const DecodeOptions& options);

}  // namespace citypose::wire
