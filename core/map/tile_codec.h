#pragma once

// The compact binary form of one Tile, as stored in a map pack (map_pack.h).
//
// Layout (format 1; all integers little-endian base-128 varints, "zz" = zigzag-signed):
//   u8 format (1) | z, x, y | building count |
//   per building: zz index delta | zz source_id delta | u8 flags | zz height cm | zz min_height cm
//   |
//                 ring count | per ring: vertex count | per vertex: zz dlat, zz dlon
// Coordinates are quantised to 1e-7 degrees (OSM's own resolution, so OSM data round-trips
// exactly; anything else moves by at most 5e-8 degrees, under 6 mm) and delta-coded from the
// previous vertex, the first from the tile's north-west corner, so a vertex costs 2-4 bytes.
// Heights are whole centimetres (error <= 5 mm). Flags: bits 0-1 origin, 2-3 height source,
// bit 4 is_part, bit 5 has_parts, bits 6-7 must be zero.
//
// The decoder trusts nothing: every read is bounds-checked, counts are checked against the bytes
// left before anything is allocated (so a corrupt count cannot make it allocate more than a
// small multiple of the buffer), varints longer than 10 bytes, out-of-range coordinates,
// unknown flags and trailing bytes are all DataLoss. It never reads past `bytes`.

#include <string>
#include <string_view>

#include "core/base/status.h"
#include "core/map/tile_source.h"

namespace citypose {

inline constexpr uint8_t kTileCodecFormat = 1;

// Replaces *out with the encoding of `tile`. InvalidArgument for what cannot be encoded:
// non-finite or out-of-range coordinates, heights beyond +-1e6 m, an invalid tile id.
Status EncodeTile(const Tile& tile, std::string* out);

// The tile encoded in `bytes`; DataLoss (saying what and at which byte) when it is damaged.
StatusOr<Tile> DecodeTile(std::string_view bytes);

}  // namespace citypose
