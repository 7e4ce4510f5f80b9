// libFuzzer: arbitrary bytes as a photo given to citypose-client. Reading its EXIF (libexif and
// the Mapillary JSON) and building the request from it must never crash, and whatever is read
// must be in range or absent.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "client/photo_metadata.h"
#include "client/sensor_from_photo.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace citypose::client;
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  const PhotoMetadata m = ReadPhotoMetadata(bytes);
  if (m.latitude_deg && !(std::abs(*m.latitude_deg) <= 90.0)) std::abort();
  if (m.longitude_deg && !(std::abs(*m.longitude_deg) <= 180.0)) std::abort();
  if (m.heading_deg && !(*m.heading_deg >= 0.0 && *m.heading_deg < 360.0)) std::abort();
  if (m.exif_orientation < 1 || m.exif_orientation > 8) std::abort();
  (void)BuildLocalizeRequest(m, 1024, 768, nullptr, {});
  return 0;
}
