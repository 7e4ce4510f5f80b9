// libFuzzer: arbitrary multipart/form-data bodies (first byte picks a boundary length).
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "server/multipart.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const size_t boundary_length = 1 + data[0] % 70;
  if (size < 1 + boundary_length) return 0;
  const std::string boundary(reinterpret_cast<const char*>(data + 1), boundary_length);
  const std::string_view body(reinterpret_cast<const char*>(data + 1 + boundary_length),
                              size - 1 - boundary_length);
  (void)citypose::server::ParseMultipart(body, boundary);
  (void)citypose::server::MultipartBoundary(body.substr(0, 200));
  (void)citypose::server::MediaType(body.substr(0, 200));
  return 0;
}
