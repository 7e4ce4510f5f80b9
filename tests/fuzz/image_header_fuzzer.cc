// libFuzzer: arbitrary bytes as an uploaded image. The header check must never allocate from
// what a header claims, and decoding within the budget must refuse or decode cleanly.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "proto/image_decode.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  citypose::wire::DecodeOptions options;
  options.max_pixels = 1 << 20;  // keep each run small; the budget check itself is what is fuzzed
  (void)citypose::wire::ReadImageHeader(bytes);
  citypose::wire::ImageHeader header;
  (void)citypose::wire::DecodeImage(bytes, options, &header);
  return 0;
}
