#pragma once

// Tests only: writes EXIF blocks by hand (little-endian TIFF, as the EXIF 2.32 standard lays
// them out) so the reader is tested against an independent writer, not against libexif itself.

#include <algorithm>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace citypose::client::testing_exif {

enum Ifd { kIfd0, kIfdExif, kIfdGps };

struct ExifTag {
  Ifd ifd;
  uint16_t tag;
  uint16_t type;  // 1 BYTE, 2 ASCII, 3 SHORT, 4 LONG, 5 RATIONAL
  uint32_t count;
  std::string value;  // little-endian bytes
};

inline void PutU16(std::string* s, uint32_t v) {
  s->push_back(static_cast<char>(v & 0xff));
  s->push_back(static_cast<char>((v >> 8) & 0xff));
}
inline void PutU32(std::string* s, uint32_t v) {
  PutU16(s, v & 0xffff);
  PutU16(s, v >> 16);
}

inline ExifTag Ascii(Ifd ifd, uint16_t tag, const std::string& text) {
  return {ifd, tag, 2, static_cast<uint32_t>(text.size() + 1), text + '\0'};
}
inline ExifTag Short(Ifd ifd, uint16_t tag, uint16_t v) {
  std::string s;
  PutU16(&s, v);
  return {ifd, tag, 3, 1, s};
}
inline ExifTag Byte(Ifd ifd, uint16_t tag, uint8_t v) {
  return {ifd, tag, 1, 1, std::string(1, static_cast<char>(v))};
}
inline ExifTag Rationals(Ifd ifd, uint16_t tag,
                         const std::vector<std::pair<uint32_t, uint32_t>>& values) {
  std::string s;
  for (const auto& [num, den] : values) {
    PutU32(&s, num);
    PutU32(&s, den);
  }
  return {ifd, tag, 5, static_cast<uint32_t>(values.size()), s};
}

// One IFD at `offset` of the TIFF block: entries (sorted by tag), next-IFD 0, then the values
// longer than four bytes.
inline std::string SerializeIfd(std::vector<ExifTag> tags, uint32_t offset) {
  std::sort(tags.begin(), tags.end(),
            [](const ExifTag& a, const ExifTag& b) { return a.tag < b.tag; });
  std::string entries, data;
  const uint32_t data_offset = offset + 2 + 12 * static_cast<uint32_t>(tags.size()) + 4;
  PutU16(&entries, static_cast<uint32_t>(tags.size()));
  for (const ExifTag& t : tags) {
    PutU16(&entries, t.tag);
    PutU16(&entries, t.type);
    PutU32(&entries, t.count);
    if (t.value.size() <= 4) {
      std::string inline_value = t.value;
      inline_value.resize(4, '\0');
      entries += inline_value;
    } else {
      PutU32(&entries, data_offset + static_cast<uint32_t>(data.size()));
      data += t.value;
      if (data.size() % 2 != 0) data.push_back('\0');
    }
  }
  PutU32(&entries, 0);
  return entries + data;
}

// "Exif\0\0" + a TIFF block with IFD0, and the Exif and GPS IFDs that `tags` use.
inline std::string ExifBlock(const std::vector<ExifTag>& tags) {
  std::vector<ExifTag> ifds[3];
  for (const ExifTag& t : tags) ifds[t.ifd].push_back(t);
  auto pointer = [](uint16_t tag, uint32_t value) {
    std::string s;
    PutU32(&s, value);
    return ExifTag{kIfd0, tag, 4, 1, s};
  };
  // Sizes do not depend on the pointers' values, so lay out once with zeros, then for real.
  std::vector<ExifTag> ifd0 = ifds[kIfd0];
  if (!ifds[kIfdExif].empty()) ifd0.push_back(pointer(0x8769, 0));
  if (!ifds[kIfdGps].empty()) ifd0.push_back(pointer(0x8825, 0));
  const uint32_t exif_offset = 8 + static_cast<uint32_t>(SerializeIfd(ifd0, 8).size());
  const uint32_t gps_offset =
      exif_offset + (ifds[kIfdExif].empty()
                         ? 0
                         : static_cast<uint32_t>(SerializeIfd(ifds[kIfdExif], exif_offset).size()));
  for (ExifTag& t : ifd0) {
    if (t.tag == 0x8769) t = pointer(0x8769, exif_offset);
    if (t.tag == 0x8825) t = pointer(0x8825, gps_offset);
  }
  std::string tiff = "II*";
  tiff.push_back('\0');
  PutU32(&tiff, 8);
  tiff += SerializeIfd(ifd0, 8);
  if (!ifds[kIfdExif].empty()) tiff += SerializeIfd(ifds[kIfdExif], exif_offset);
  if (!ifds[kIfdGps].empty()) tiff += SerializeIfd(ifds[kIfdGps], gps_offset);
  return std::string("Exif\0\0", 6) + tiff;
}

// `jpeg` with an APP1 EXIF segment right after its SOI marker.
inline std::string JpegWithExif(const std::string& jpeg, const std::vector<ExifTag>& tags) {
  const std::string block = ExifBlock(tags);
  std::string segment = "\xff\xe1";
  const uint32_t length = static_cast<uint32_t>(block.size() + 2);
  segment.push_back(static_cast<char>(length >> 8));
  segment.push_back(static_cast<char>(length & 0xff));
  return jpeg.substr(0, 2) + segment + block + jpeg.substr(2);
}

}  // namespace citypose::client::testing_exif
