#pragma once

// Which slippy tiles a building or a query disc touches.
//
// Geometry is done in "tile space" at zoom z: fx = (lon + 180) / 360 * 2^z and fy = the Web
// Mercator y scaled the same way, so tile (x, y) is exactly the square [x, x+1] x [y, y+1].
// Footprint edges are taken as straight in that (lon, Mercator-y) space; over a building's few
// metres the difference from a geodesic is far below the 1e-7 degree resolution of OSM.
//
// Tiles are closed squares: a footprint that only touches a tile's border (or one corner) is in
// that tile too. That is the conservative choice for queries (a building is never missed because
// it sits exactly on a boundary) and costs at most a duplicate, which queries remove by
// Building::index anyway.
//
// Not supported: footprints that cross the antimeridian (lon is not wrapped) and latitudes
// beyond the Mercator limit (clamped, like TileContaining).

#include <cstdint>
#include <map>
#include <vector>

#include "core/base/status.h"
#include "core/map/building.h"
#include "core/map/tile_id.h"

namespace citypose {

// Every tile at zoom z that the polygon (outer ring minus holes, even-odd) intersects, sorted.
// A tile is kept when an edge of any ring meets the closed tile square, or, when no edge does,
// when the tile lies inside the polygon (tested at its centre). Empty when there are no vertices.
std::vector<TileId> TilesTouchedBy(const std::vector<Ring>& rings, int z);
inline std::vector<TileId> TilesTouchedBy(const Building& building, int z) {
  return TilesTouchedBy(building.rings, z);
}

// Every tile at zoom z that the disc of radius_m metres (geodesic) about `center` touches, sorted.
// A negative or NaN radius is treated as 0 (the tile containing the centre); an invalid centre
// gives no tiles. Cost grows with (radius / tile size)^2: callers pass neighbourhood radii
// (hundreds of metres), not continents. Distances are decided with a 1 cm + 1e-6 relative
// margin, so a tile within that margin of the disc is included (never missed).
std::vector<TileId> TilesWithinRadius(const LatLon& center, double radius_m, int z);

// Checks what both the in-memory source and the map pack writer require of a map's buildings:
// indices are a permutation of 0..N-1 (tiles refer to buildings by them), every vertex is a valid
// finite WGS84 coordinate, heights are finite. InvalidArgument names the first offending building.
Status ValidateMapBuildings(const std::vector<Building>& buildings);

// For each non-empty tile, the positions (into `buildings`) of the buildings touching it, in
// ascending Building::index order. The map is ordered like TileId, i.e. sorted.
std::map<TileId, std::vector<uint32_t>> AssignBuildingsToTiles(
    const std::vector<Building>& buildings, int z);

}  // namespace citypose
