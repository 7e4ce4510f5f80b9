#pragma once

// How a building's extrusion (bottom and top above ground) is derived from its tags. OSM and
// GeoJSON import share this so that both formats give the same model for the same tags.
//
// ---- README "Building heights" (keep this block and README in sync) -------------------------
//
// Top of the extrusion (first rule that yields a usable value wins):
//   1. `height`                                          -> HeightSource::kHeightTag
//   2. `building:height`                                 -> HeightSource::kBuildingHeightTag
//   3. (`building:levels` + `roof:levels`) x floor height -> HeightSource::kLevels
//      floor height = ImportOptions::floor_height_m (default 3.0 m); `roof:levels` counts 0 when
//      absent or unusable; `building:levels` is required and the sum must be > 0.
//   4. ImportOptions::default_height_m (default 9.0 m, i.e. three storeys) -> kDefault
// A height is usable when it parses, is finite, > 0 and <= 1000 m; otherwise the next rule
// applies (a rejected value never aborts the import; the report counts it).
//
// Bottom of the extrusion (raised parts, bridges, overhangs):
//   1. `min_height` (usable: parses, finite, >= 0, <= 1000 m)
//   2. `building:min_level` x floor height (levels >= 0)
//   3. 0
//   If the bottom is not below the top the tags contradict each other; the bottom is then
//   ignored (0), because a full-height block is the safer guess for occlusion.
//
// Length values (`height`, `building:height`, `min_height`):
//   * metres by default: "12", "12.5", "12 m", "12m", "12 metres"/"meters"
//   * feet: "40 ft", "40ft", "40 feet", "40'"; feet and inches: "3'6\"", "3' 6\"", "3'6"
//   * a list "12.5;13" uses its first value
//   * a comma is read as a decimal point only when the value has no '.' and one or two digits
//     follow it ("12,5" = 12.5 m, a common tagging slip); "1,200" is rejected because it may be
//     a thousands separator, and guessing a factor of 1000 wrong is worse than using the default
//   * anything else ("approx 10", "10-12", "1e2", "tall") is unusable
// Level values (`building:levels`, `roof:levels`, `building:min_level`): a plain number (may be
// fractional, "2.5"), first of a ';' list, same comma rule, at most 300.
// ---------------------------------------------------------------------------------------------

#include <optional>
#include <string_view>

#include "core/map/building.h"

namespace citypose {

inline constexpr double kMaxPlausibleHeightM = 1000.0;
inline constexpr double kMaxPlausibleLevels = 300.0;
inline constexpr double kDefaultFloorHeightM = 3.0;
// Three storeys: the median `building:levels` in the Heidelberg old-town extract is 3 and most
// untagged buildings in European and US towns are low-rise. Erring low also matters: an
// over-tall default wall would hide real façades behind it from the estimator.
inline constexpr double kDefaultBuildingHeightM = 9.0;

// The raw tag values a height is derived from; absent tags are nullopt. Views must outlive the
// call.
struct HeightTags {
  std::optional<std::string_view> height;           // `height`
  std::optional<std::string_view> building_height;  // `building:height`
  std::optional<std::string_view> levels;           // `building:levels`
  std::optional<std::string_view> roof_levels;      // `roof:levels`
  std::optional<std::string_view> min_height;       // `min_height`
  std::optional<std::string_view> min_level;        // `building:min_level`
};

struct HeightRuleResult {
  double height_m = kDefaultBuildingHeightM;
  double min_height_m = 0.0;
  HeightSource source = HeightSource::kDefault;
  bool min_height_from_tags = false;  // min_height_m came from `min_height`/`building:min_level`
  int rejected_values = 0;            // tags that were present but unusable (fell through)
};

// Parses an OSM length ("12 m", "40 ft", "3'6\"") to metres. No range check beyond finiteness:
// negative values parse ("-3" -> -3) so that the caller decides. nullopt when unparseable.
std::optional<double> ParseOsmLength(std::string_view text);

// Parses a level count ("3", "2.5", "4;5"). No range check. nullopt when unparseable.
std::optional<double> ParseOsmLevels(std::string_view text);

// Applies the rule above. floor_height_m and default_height_m must be positive and finite
// (ImportOptions::IsValid checks this).
HeightRuleResult ApplyHeightRule(const HeightTags& tags, double floor_height_m,
                                 double default_height_m);

}  // namespace citypose
