// libFuzzer: arbitrary bytes as a LocalizeRequest JSON body. The codec must answer every input
// with a value or an ApiError, never crash, hang or leak (ASan/UBSan are on in fuzz builds).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "proto/localize_codec.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  citypose::wire::RequestParseOptions options;
  for (auto image : {citypose::wire::ImageField::kRequired, citypose::wire::ImageField::kOptional}) {
    options.image = image;
    auto parsed = citypose::wire::ParseLocalizeRequest(text, options);
    if (parsed.ok()) {
      // What parsed must also resolve (or refuse) its intrinsics for any image size.
      (void)citypose::wire::ResolveIntrinsics(parsed->intrinsics, 1024, 768);
    }
  }
  return 0;
}
