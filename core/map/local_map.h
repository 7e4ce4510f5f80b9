#pragma once

// A neighbourhood of the 2.5D city model in a local ENU frame, ready for the estimator: façades
// (wall segments with outward normals and heights) for yaw and scoring, building corners for
// translation, and the FacadeIndex for exact 2D ray casts. Built per request, in well under a
// millisecond for a 150 m neighbourhood (bench/map_bench.cc).

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/geo/local_frame.h"
#include "core/map/building.h"
#include "core/map/facade_index.h"

namespace citypose {

struct LocalMapOptions {
  // Edges shorter than this are merged into their neighbour (the two vertices become their
  // midpoint): OSM outlines carry sub-metre jogs that are not visible walls and would only add
  // spurious normals and corners.
  double min_edge_length_m = 0.3;
  // A vertex where the outline turns by less than this is removed, so a straight block front
  // with intermediate nodes (where neighbours' outlines attach) is one façade. 0 keeps them.
  double collinear_tolerance_deg = 1.0;
  // A corner is convex (a silhouette candidate) when the outline turns towards the material by
  // at least this much.
  double min_convex_turn_deg = 10.0;
  // A corner lying within this distance of another building's outline is marked shared (row
  // houses: the corner where two fronts meet is no silhouette of the block).
  double shared_corner_tolerance_m = 0.05;
  // Keep only buildings whose footprint comes within this distance of the frame's origin.
  double radius_m = std::numeric_limits<double>::infinity();
  // Skip outlines with has_parts: the building:part polygons describe the 3D shape.
  bool skip_outlines_with_parts = true;
  FacadeIndexOptions index;

  bool IsValid(std::string* why) const;
};

// A building corner: a vertical edge of the extruded model.
struct Corner {
  Eigen::Vector2d position = Eigen::Vector2d::Zero();  // ENU metres
  uint32_t facade_in = 0;   // the façade ending at this corner (index into LocalMap::facades)
  uint32_t facade_out = 0;  // the façade starting at it
  uint32_t building = 0;    // slot in LocalMap::buildings
  double height_m = 0.0;
  double min_height_m = 0.0;
  // Signed turn from facade_in's direction to facade_out's, radians in (-pi, pi]; positive turns
  // towards the material (left), i.e. the corner juts out into free space (outer rings and
  // courtyards alike, since the material is always left of a façade).
  double turn_rad = 0.0;
  bool convex = false;  // turn_rad >= min_convex_turn_deg
  // On another building's outline (see LocalMapOptions). Only checked for convex corners
  // (false for the others): it exists to drop silhouette candidates.
  bool shared = false;

  // Where the translation step should look for vertical silhouette edges.
  bool IsSilhouetteCandidate() const { return convex && !shared; }
};

struct LocalBuilding {
  uint32_t index = 0;  // Building::index in its map
  int64_t source_id = 0;
  BuildingOrigin origin = BuildingOrigin::kOsmWay;
  bool is_part = false;
  double height_m = 0.0;
  double min_height_m = 0.0;
  // ENU footprint after edge merging: rings[0] outer (CCW), rings[1..] holes (CW); the closing
  // vertex is not repeated. Façade k of ring r runs from rings[r][k] to rings[r][k + 1 mod n].
  std::vector<std::vector<Eigen::Vector2d>> rings;
  uint32_t first_facade = 0;  // this building's façades are facades[first_facade, + num_facades)
  uint32_t num_facades = 0;
  uint32_t first_corner = 0;  // corners[first_corner, + num_corners), one per ring vertex
  uint32_t num_corners = 0;
  Eigen::Vector2d min_corner = Eigen::Vector2d::Zero();  // bounding box
  Eigen::Vector2d max_corner = Eigen::Vector2d::Zero();
  double distance_m = 0.0;  // from the frame origin to the footprint (0 when inside)
};

struct LocalMapStats {
  size_t input_buildings = 0;
  size_t skipped_outlines_with_parts = 0;
  size_t skipped_outside_radius = 0;
  size_t skipped_degenerate = 0;  // nothing left after merging tiny edges
  size_t removed_vertices = 0;    // merged tiny edges and collinear vertices
  size_t fixed_orientation = 0;   // rings whose winding contradicted building.h and were reversed
};

struct LocalMap {
  explicit LocalMap(const LocalEnuFrame& f) : frame(f) {}

  LocalEnuFrame frame;  // ENU about the query point; ground is z = 0
  std::vector<LocalBuilding> buildings;
  std::vector<Facade> facades;
  std::vector<Corner> corners;
  FacadeIndex index;  // over `facades` (ids in hits are indices into it)
  LocalMapStats stats;

  const LocalBuilding& BuildingOf(const Facade& f) const { return buildings[f.building]; }
};

// Converts `buildings` (WGS84) into `frame`. Null pointers are ignored; the order of
// LocalMap::buildings follows the input. Ring windings are normalised (outer CCW, holes CW) if
// the input disagrees. InvalidArgument for invalid options or non-finite coordinates.
StatusOr<LocalMap> BuildLocalMap(const LocalEnuFrame& frame,
                                 const std::vector<const Building*>& buildings,
                                 const LocalMapOptions& options = {});

// Distance from `point` to a footprint (outer ring minus holes); 0 inside.
double DistanceToFootprint(const Eigen::Vector2d& point,
                           const std::vector<std::vector<Eigen::Vector2d>>& rings);

// Twice the signed area of a ring: > 0 counter-clockwise.
double SignedArea2(const std::vector<Eigen::Vector2d>& ring);

}  // namespace citypose
