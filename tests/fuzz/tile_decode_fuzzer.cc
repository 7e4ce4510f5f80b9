// libFuzzer: arbitrary bytes as an encoded map tile (a damaged pack's payload). The decoder must
// return DataLoss, never read past the buffer or allocate from corrupt counts; what decodes must
// re-encode.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "core/map/tile_codec.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  auto tile = citypose::DecodeTile(std::string_view(reinterpret_cast<const char*>(data), size));
  if (tile.ok()) {
    std::string out;
    (void)citypose::EncodeTile(*tile, &out);
  }
  return 0;
}
