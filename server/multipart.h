#pragma once

// A small, strict multipart/form-data parser (RFC 7578 over RFC 2046) for the localize upload:
// part "request" (JSON) and part "image" (the file). It works on the complete body, which the
// server has already bounded by --max-body-bytes, and returns views into it (no copies of the
// image). Anything malformed is an error: a missing close delimiter (truncated upload), a part
// without a name, too many parts, oversized part headers.

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/base/status.h"

namespace citypose::server {

struct MultipartPart {
  std::string name;          // Content-Disposition: form-data; name="..."
  std::string filename;      // its filename parameter, empty when absent
  std::string content_type;  // the part's Content-Type, empty when absent
  std::string_view body;     // a view into the parsed body
};

struct MultipartLimits {
  size_t max_parts = 16;
  size_t max_part_header_bytes = 8192;
};

// The boundary parameter of a "multipart/form-data; boundary=..." Content-Type value (quoted or
// not), or nullopt when the type is not multipart/form-data or the boundary is missing or not
// 1-70 characters.
std::optional<std::string> MultipartBoundary(std::string_view content_type);

// InvalidArgument with a message saying what is wrong.
StatusOr<std::vector<MultipartPart>> ParseMultipart(std::string_view body,
                                                    std::string_view boundary,
                                                    const MultipartLimits& limits = {});

// The media type of a Content-Type value, lower-cased, without parameters:
// "Application/JSON; charset=utf-8" -> "application/json".
std::string MediaType(std::string_view content_type);

}  // namespace citypose::server
