#pragma once

// Tests only: writes EXIF blocks by hand (TIFF in either byte order, as the EXIF 2.32 standard
// lays them out) so the reader is tested against an independent writer, not against libexif.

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
  std::string bytes;              // BYTE and ASCII values
  std::vector<uint32_t> numbers;  // SHORT, LONG, RATIONAL (numerator, denominator, ...)
};

inline ExifTag Ascii(Ifd ifd, uint16_t tag, const std::string& text) {
  return {ifd, tag, 2, static_cast<uint32_t>(text.size() + 1), text + '\0', {}};
}
inline ExifTag Short(Ifd ifd, uint16_t tag, uint16_t v) { return {ifd, tag, 3, 1, "", {v}}; }
inline ExifTag Byte(Ifd ifd, uint16_t tag, uint8_t v) {
  return {ifd, tag, 1, 1, std::string(1, static_cast<char>(v)), {}};
}
inline ExifTag Rationals(Ifd ifd, uint16_t tag,
                         const std::vector<std::pair<uint32_t, uint32_t>>& values) {
  ExifTag t{ifd, tag, 5, static_cast<uint32_t>(values.size()), "", {}};
  for (const auto& [num, den] : values) {
    t.numbers.push_back(num);
    t.numbers.push_back(den);
  }
  return t;
}

class TiffWriter {
 public:
  explicit TiffWriter(bool big_endian) : big_endian_(big_endian) {}

  void U16(std::string* s, uint32_t v) const {
    const char lo = static_cast<char>(v & 0xff), hi = static_cast<char>((v >> 8) & 0xff);
    s->push_back(big_endian_ ? hi : lo);
    s->push_back(big_endian_ ? lo : hi);
  }
  void U32(std::string* s, uint32_t v) const {
    U16(s, big_endian_ ? v >> 16 : v & 0xffff);
    U16(s, big_endian_ ? v & 0xffff : v >> 16);
  }

  std::string Value(const ExifTag& t) const {
    if (t.type == 1 || t.type == 2) return t.bytes;
    std::string s;
    for (uint32_t n : t.numbers) t.type == 3 ? U16(&s, n) : U32(&s, n);
    return s;
  }

  // One IFD at `offset` of the TIFF block: entries (sorted by tag), next-IFD 0, then the values
  // longer than four bytes.
  std::string Ifd(std::vector<ExifTag> tags, uint32_t offset) const {
    std::sort(tags.begin(), tags.end(),
              [](const ExifTag& a, const ExifTag& b) { return a.tag < b.tag; });
    std::string entries, data;
    const uint32_t data_offset = offset + 2 + 12 * static_cast<uint32_t>(tags.size()) + 4;
    U16(&entries, static_cast<uint32_t>(tags.size()));
    for (const ExifTag& t : tags) {
      U16(&entries, t.tag);
      U16(&entries, t.type);
      U32(&entries, t.count);
      const std::string value = Value(t);
      if (value.size() <= 4) {
        std::string inline_value = value;  // left-justified in the 4-byte field
        inline_value.resize(4, '\0');
        entries += inline_value;
      } else {
        U32(&entries, data_offset + static_cast<uint32_t>(data.size()));
        data += value;
        if (data.size() % 2 != 0) data.push_back('\0');
      }
    }
    U32(&entries, 0);
    return entries + data;
  }

 private:
  bool big_endian_;
};

// "Exif\0\0" + a TIFF block ("II" or "MM") with IFD0, and the Exif and GPS IFDs `tags` use.
inline std::string ExifBlock(const std::vector<ExifTag>& tags, bool big_endian = false) {
  const TiffWriter w(big_endian);
  std::vector<ExifTag> ifds[3];
  for (const ExifTag& t : tags) ifds[t.ifd].push_back(t);
  auto pointer = [](uint16_t tag, uint32_t value) {
    return ExifTag{kIfd0, tag, 4, 1, "", {value}};
  };
  // Sizes do not depend on the pointers' values, so lay out once with zeros, then for real.
  std::vector<ExifTag> ifd0 = ifds[kIfd0];
  if (!ifds[kIfdExif].empty()) ifd0.push_back(pointer(0x8769, 0));
  if (!ifds[kIfdGps].empty()) ifd0.push_back(pointer(0x8825, 0));
  const uint32_t exif_offset = 8 + static_cast<uint32_t>(w.Ifd(ifd0, 8).size());
  const uint32_t gps_offset =
      exif_offset + (ifds[kIfdExif].empty()
                         ? 0
                         : static_cast<uint32_t>(w.Ifd(ifds[kIfdExif], exif_offset).size()));
  for (ExifTag& t : ifd0) {
    if (t.tag == 0x8769) t = pointer(0x8769, exif_offset);
    if (t.tag == 0x8825) t = pointer(0x8825, gps_offset);
  }
  std::string tiff = big_endian ? "MM" : "II";
  w.U16(&tiff, 42);
  w.U32(&tiff, 8);
  tiff += w.Ifd(ifd0, 8);
  if (!ifds[kIfdExif].empty()) tiff += w.Ifd(ifds[kIfdExif], exif_offset);
  if (!ifds[kIfdGps].empty()) tiff += w.Ifd(ifds[kIfdGps], gps_offset);
  return std::string("Exif\0\0", 6) + tiff;
}

// `jpeg` with an APP1 EXIF segment right after its SOI marker.
inline std::string JpegWithExif(const std::string& jpeg, const std::vector<ExifTag>& tags,
                                bool big_endian = false) {
  const std::string block = ExifBlock(tags, big_endian);
  std::string segment = "\xff\xe1";
  const uint32_t length = static_cast<uint32_t>(block.size() + 2);
  segment.push_back(static_cast<char>(length >> 8));
  segment.push_back(static_cast<char>(length & 0xff));
  return jpeg.substr(0, 2) + segment + block + jpeg.substr(2);
}

}  // namespace citypose::client::testing_exif
