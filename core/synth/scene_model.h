#pragma once

// The renderer's own view of a city: extruded polygons, street centre lines and trees in local
// ENU metres (DESIGN.md §2: x east, y north, z up, ground at z = 0). It is deliberately smaller
// than core/map's LocalMap so scene synthesis does not wait on (or constrain) the map stack:
// anything that yields rings and heights in ENU can feed it.

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

namespace citypose {

// One extruded polygon. rings[0] is the outer boundary, rings[1..] are holes (courtyards);
// the closing vertex is not repeated. Orientation does not matter: SceneGeometry fixes it.
struct ExtrudedBuilding {
  std::vector<std::vector<Eigen::Vector2d>> rings;
  double min_height_m = 0.0;  // bottom of the extrusion (raised building:part, bridges)
  double height_m = 10.0;     // top of the extrusion
  // Picks the building's façade style (colour, windows, shop fronts): stable per building so
  // every view of it agrees.
  uint32_t appearance_seed = 0;
};

// A street centre line (OSM highway way). Vehicles use it as asphalt of half_width_m either
// side; footways are paved walkways.
struct StreetPolyline {
  std::vector<Eigen::Vector2d> points;
  double half_width_m = 4.0;
  bool carriageway = true;  // false: footway/path/pedestrian (paving, no cars)
};

struct TreeObject {
  Eigen::Vector2d position = Eigen::Vector2d::Zero();
  double trunk_height_m = 2.5;  // where the crown starts
  double trunk_radius_m = 0.18;
  double crown_radius_m = 2.5;       // horizontal semi-axis of the crown ellipsoid
  double crown_half_height_m = 2.8;  // vertical semi-axis
  uint32_t seed = 0;
};

enum class ClutterKind : uint8_t { kPerson = 0, kCar = 1, kPole = 2 };

// People, cars and street-light poles: simple shapes in front of façades, labelled "other"
// (class 0). Poles add the vertical lines that are not façade edges, as in real streets.
struct ClutterObject {
  ClutterKind kind = ClutterKind::kPerson;
  Eigen::Vector2d position = Eigen::Vector2d::Zero();
  double heading_rad = 0.0;  // long axis (cars) or lamp arm (poles), counter-clockwise from east
  double length_m = 0.5;
  double width_m = 0.5;
  double height_m = 1.75;
  uint32_t seed = 0;
};

struct SceneModel {
  std::vector<ExtrudedBuilding> buildings;
  std::vector<StreetPolyline> streets;
  std::vector<TreeObject> trees;  // mapped trees (OSM natural=tree); scenes add their own
};

}  // namespace citypose
