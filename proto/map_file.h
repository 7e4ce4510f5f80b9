#pragma once

// One entry point for every map format the tools and the server load: OSM (.osm, .osm.pbf,
// .osm.gz, .osm.bz2, .opl) through core/map/osm_import, GeoJSON (.geojson, .json) through
// proto/geojson_buildings. The extension decides; an unknown extension is decided by content
// (a leading '{' means GeoJSON, anything else goes to the OSM reader, which recognises XML and
// PBF by their first bytes and refuses the rest with a clear error).

#include <string>

#include "core/base/status.h"
#include "core/map/import_result.h"

namespace citypose {

enum class MapFileFormat : uint8_t { kOsm, kGeoJson };

// The format ImportMapFile would use; kNotFound when the file does not exist.
StatusOr<MapFileFormat> DetectMapFileFormat(const std::string& path);

StatusOr<ImportResult> ImportMapFile(const std::string& path, const ImportOptions& options,
                                     ProgressCallback progress = nullptr);

}  // namespace citypose
