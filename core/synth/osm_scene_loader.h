#pragma once

// Reads what scene synthesis needs from an OSM file (.osm, .osm.pbf, anything libosmium reads):
// the buildings through core/map's importer (ImportOsmFile: the same footprints, heights and
// building:part handling the estimator's map gets, so a scene and the map it is evaluated
// against agree), plus what only synthesis needs: highway centre lines (where cameras stand)
// and mapped trees. Everything is converted to one local ENU frame centred on the buildings.

#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/geo/local_frame.h"
#include "core/map/building.h"
#include "core/map/import_result.h"
#include "core/synth/scene_model.h"

namespace citypose {

struct OsmSceneOptions {
  ImportOptions import;  // building import (heights, parts), as for the estimator's map
  bool IsValid(std::string* error) const { return import.IsValid(error); }
};

struct OsmScene {
  LocalEnuFrame frame{0.0, 0.0};  // ENU origin: centre of the buildings' bounding box
  SceneModel model;
  ImportReport import_report;
  int highways_read = 0;
  int trees_read = 0;
};

StatusOr<OsmScene> LoadOsmScene(const std::string& path, const OsmSceneOptions& options = {});

// Imported Buildings (WGS84) to extruded polygons in `frame`. Outlines with parts are dropped
// (Simple 3D Buildings: the parts are the shape). Streets and trees are not part of a Building
// list; callers add them (e.g. from LoadOsmScene).
SceneModel SceneModelFromBuildings(const LocalEnuFrame& frame,
                                   const std::vector<Building>& buildings);

}  // namespace citypose
