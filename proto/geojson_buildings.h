#pragma once

// Building import from GeoJSON (RFC 7946): a FeatureCollection, a single Feature, or a bare
// Polygon/MultiPolygon geometry. Each Polygon, and each polygon of a MultiPolygon, becomes one
// Building (origin kGeoJson, source_id = the feature's integer id, or its index in the
// collection when it has none). Heights come from the feature's properties with the same keys
// and rules as OSM tags (core/map/height_rules.h): `height`, `building:height`,
// `building:levels` (+ `roof:levels`), `min_height`, `building:min_level`; numbers are metres
// (levels for the level keys), strings may carry units ("40 ft"). `building:part` (!= "no")
// marks a part. Coordinates are [longitude, latitude(, altitude ignored)]. Lives outside core
// because core knows no JSON.

#include <string>
#include <string_view>

#include "core/base/status.h"
#include "core/map/import_result.h"

namespace citypose {

// Errors: kInvalidArgument for bad options, text that is not JSON, or JSON that is not a
// FeatureCollection/Feature/Polygon/MultiPolygon. A bad feature inside a collection is skipped
// and reported (ImportReport), never fatal.
StatusOr<ImportResult> ImportGeoJsonBuildings(std::string_view text, const ImportOptions& options);

// As above from a file; kNotFound when it does not exist.
StatusOr<ImportResult> ImportGeoJsonBuildingsFile(const std::string& path,
                                                  const ImportOptions& options,
                                                  ProgressCallback progress = nullptr);

}  // namespace citypose
