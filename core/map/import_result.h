#pragma once

// What every building importer (OSM here in core, GeoJSON in proto/) takes and returns, and the
// shared collector that validates footprints, applies the height rule and fills the report, so
// that all formats agree on rules and on what the report's numbers mean.

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "core/map/building.h"
#include "core/map/footprint.h"
#include "core/map/height_rules.h"

namespace citypose {

struct ImportOptions {
  double floor_height_m = kDefaultFloorHeightM;       // per `building:levels` level
  double default_height_m = kDefaultBuildingHeightM;  // no usable height or levels tag
  double min_area_m2 = kDefaultMinRingAreaM2;         // smaller rings count as zero-area
  bool import_parts = true;                           // import `building:part` polygons
  size_t max_examples = 20;                           // ImportReport::examples kept

  // False (and *error says which field, if error != nullptr) when a value is out of range.
  bool IsValid(std::string* error) const;
};

// Why a footprint (a way, a relation, one outer ring of a relation, or a GeoJSON polygon) was
// not imported. Skips are reported, never fatal.
enum class SkipReason : uint8_t {
  kUnclosedWay = 0,          // way's first and last node differ (clipped at the extract border)
  kMissingNodes,             // way references nodes absent from the file
  kInvalidCoordinate,        // NaN/Inf or outside WGS84 range
  kTooFewVertices,           // < 3 distinct vertices
  kZeroArea,                 // area below ImportOptions::min_area_m2
  kSelfIntersection,         // ring edges cross or touch
  kAssemblyFailed,           // multipolygon members do not form closed rings
  kIncompleteRelation,       // multipolygon member ways absent from the file
  kUnsupportedRelationType,  // building tags on a relation that is not type=multipolygon
  kUnsupportedGeometry,      // GeoJSON geometry that is not Polygon/MultiPolygon
  kMalformedFeature,         // GeoJSON feature whose structure is wrong (missing coordinates)
  kDuplicateOfRelation,      // building way that is also the outer ring of an imported building
                             // multipolygon (tagged twice); the relation, with holes, is kept
};
inline constexpr int kNumSkipReasons = 12;
std::string_view SkipReasonName(SkipReason reason);
SkipReason SkipReasonFromRingProblem(RingProblem problem);

struct SkipExample {
  SkipReason reason = SkipReason::kMalformedFeature;
  BuildingOrigin origin = BuildingOrigin::kOsmWay;
  int64_t source_id = 0;
  std::string detail;
  // "way 123: self-intersection (edges 2 and 5 cross or touch)"
  std::string ToString() const;
};

struct ImportReport {
  // What the input holds (counted before any geometry check, so they compare with what
  // `osmium`/pyosmium report for the same file).
  int64_t building_ways = 0;              // ways with building=* (value != "no")
  int64_t building_ways_with_height = 0;  // ... of them with a `height` tag (any value)
  int64_t building_ways_with_levels = 0;  // ... with a `building:levels` tag
  int64_t building_ways_unclosed = 0;     // ... whose ends differ
  int64_t part_ways = 0;                  // ways with building:part=* (value != "no")
  int64_t part_ways_with_height = 0;
  int64_t building_relations = 0;  // relations (any type) with building=* or building:part=*
  int64_t building_relations_with_height = 0;
  int64_t multipolygon_relations = 0;  // ... of them type=multipolygon (imported as areas)
  int64_t geojson_features = 0;        // GeoJSON features read

  // What came out.
  int64_t imported_buildings = 0;   // Buildings produced, outlines and parts
  int64_t imported_parts = 0;       // ... of them is_part
  int64_t outlines_with_parts = 0;  // outlines with has_parts set
  std::array<int64_t, kNumHeightSources> height_sources{};  // indexed by HeightSource
  int64_t with_min_height = 0;         // buildings with min_height_m > 0 (from tags)
  int64_t rejected_height_values = 0;  // height/level tags present but unusable
  int64_t holes_dropped = 0;           // invalid inner rings removed from kept buildings

  std::array<int64_t, kNumSkipReasons> skipped{};  // indexed by SkipReason
  std::vector<SkipExample> examples;               // the first ImportOptions::max_examples

  int64_t input_bytes = 0;
  double seconds = 0.0;  // wall time of the import

  int64_t skipped_total() const;
  int64_t height_source_count(HeightSource s) const {
    return height_sources[static_cast<size_t>(s)];
  }
  int64_t skipped_count(SkipReason r) const { return skipped[static_cast<size_t>(r)]; }
  // Multi-line human summary for CLIs and logs.
  std::string Summary() const;
};

struct ImportResult {
  std::vector<Building> buildings;  // Building::index == position
  ImportReport report;
  LatLonBox bounds;  // of all imported buildings
};

enum class ImportPhase : uint8_t {
  kScanRelations = 0,  // OSM pass 1: which ways multipolygons need
  kReadData,           // OSM pass 2 / GeoJSON parse: nodes, ways, features
  kFinish,             // parts containment, indexing
};
std::string_view ImportPhaseName(ImportPhase phase);

struct ImportProgress {
  ImportPhase phase = ImportPhase::kReadData;
  double fraction = 0.0;    // of the whole import, 0..1, non-decreasing
  int64_t bytes_done = 0;   // input bytes consumed in this phase (0 when unknown)
  int64_t bytes_total = 0;  // input size (0 when unknown)
};
// Called from the importing thread, at most about once per percent.
using ProgressCallback = std::function<void(const ImportProgress&)>;

// Validates, derives heights and collects buildings for one import. Not thread-safe.
class BuildingCollector {
 public:
  explicit BuildingCollector(const ImportOptions& options) : options_(options) {}

  // rings[0] is the outer ring, the rest holes, as read (closing vertex may repeat, any
  // orientation). An invalid outer ring skips the footprint with its reason; an invalid hole is
  // dropped (counted in holes_dropped) and the building kept. Returns true when imported.
  bool Add(BuildingOrigin origin, int64_t source_id, bool is_part, std::vector<Ring> rings,
           const HeightTags& tags);

  void Skip(SkipReason reason, BuildingOrigin origin, int64_t source_id, std::string detail);

  ImportReport& report() { return report_; }

  // Assigns Building::index densely, computes has_parts (an outline containing the
  // representative point of at least one part) and the bounds. Call once.
  ImportResult Finish() &&;

  // Number of buildings added so far; Add() appends at position size().
  size_t size() const { return buildings_.size(); }
  // Withdraws the building added at `position` (counted as skipped for `reason`); Finish()
  // leaves it out. For duplicates that only show up once later input has been read.
  void Withdraw(size_t position, SkipReason reason, std::string detail);

 private:
  void AddExample(SkipReason reason, BuildingOrigin origin, int64_t source_id, std::string detail);

  ImportOptions options_;
  ImportReport report_;
  std::vector<Building> buildings_;
  std::vector<size_t> withdrawn_;
};

}  // namespace citypose
