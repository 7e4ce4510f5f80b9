#pragma once

// Reads what scene synthesis needs from an OSM file (.osm, .osm.pbf, anything libosmium reads):
// building footprints with heights, highway centre lines (where cameras stand) and mapped trees,
// all converted to a local ENU frame centred on the buildings.
//
// The building part is a stop-gap until core/map/osm_import.h lands: it applies the same OSM
// conventions (Simple 3D Buildings: an outline that contains building:part polygons is replaced
// by its parts; height > building:height > levels x storey height > default) but without the
// importer's validation report. Highways and trees are synthesis-only and stay here.

#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/geo/local_frame.h"
#include "core/map/building.h"
#include "core/synth/scene_model.h"

namespace citypose {

struct OsmSceneOptions {
  // Defaults follow core/map/height_rules.h so a scene and the estimator's map agree.
  double storey_height_m = 3.0;    // for building:levels / roof:levels
  double default_height_m = 9.0;   // no usable height information
  double min_height_m = 0.0;       // heights <= this are treated as missing
  bool IsValid(std::string* error) const;
};

struct OsmScene {
  LocalEnuFrame frame{0.0, 0.0};  // ENU origin: centre of the buildings' bounding box
  SceneModel model;
  int buildings_read = 0;     // areas tagged building / building:part
  int outlines_replaced = 0;  // outlines dropped because parts describe them
  int highways_read = 0;
};

StatusOr<OsmScene> LoadOsmScene(const std::string& path, const OsmSceneOptions& options = {});

// The adapter from the map stack: imported Buildings (WGS84) to extruded polygons in `frame`.
// Outlines with parts are dropped (the parts are the shape). Streets and trees are not part of
// a Building list; callers add them (e.g. from LoadOsmScene).
SceneModel SceneModelFromBuildings(const LocalEnuFrame& frame,
                                   const std::vector<Building>& buildings);

}  // namespace citypose
