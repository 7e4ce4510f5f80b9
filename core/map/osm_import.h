#pragma once

// Building import from OpenStreetMap files (.osm XML, .osm.pbf, .osm.gz, .osm.bz2, .opl) with
// libosmium. What becomes a Building:
//  * a closed way with building=* or building:part=* (value != "no"): one Building,
//    origin kOsmWay, source_id = way id;
//  * a type=multipolygon relation with building=* or building:part=*: assembled by libosmium's
//    area assembler (two passes over the file); each outer ring with its holes becomes one
//    Building, origin kOsmRelation, source_id = relation id (so a multi-outer relation gives
//    several Buildings with the same id).
// building:part=* (value != "no") makes a part (is_part), even when building=* is also set.
// type=building relations only group outline and parts, which are imported as their own ways;
// they are counted and reported as kUnsupportedRelationType. Broken geometry is reported in
// ImportReport and skipped, never fatal. Heights follow height_rules.h.
// The file must be sorted nodes, ways, relations (what every OSM tool writes); `osmium sort`
// fixes one that is not.

#include <string>

#include "core/base/status.h"
#include "core/map/import_result.h"

namespace citypose {

// Errors: kNotFound (no such file), kInvalidArgument (bad options, empty file, not an OSM
// file), kDataLoss (truncated or corrupt OSM data), kFailedPrecondition (unsorted file).
StatusOr<ImportResult> ImportOsmFile(const std::string& path, const ImportOptions& options,
                                     ProgressCallback progress = nullptr);

// True when the file name ends in an OSM suffix this importer reads (.osm, .osm.pbf, .pbf,
// .osm.gz, .osm.bz2, .opl; case-insensitive); map_file uses it to choose the importer.
bool HasOsmFileExtension(const std::string& path);

}  // namespace citypose
