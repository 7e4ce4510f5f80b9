#include "core/map/import_result.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <optional>
#include <utility>

namespace citypose {
namespace {

std::string_view OriginWord(BuildingOrigin origin) {
  switch (origin) {
    case BuildingOrigin::kOsmWay:
      return "way";
    case BuildingOrigin::kOsmRelation:
      return "relation";
    case BuildingOrigin::kGeoJson:
      return "feature";
    case BuildingOrigin::kSynthetic:
      return "synthetic";
  }
  return "object";
}

}  // namespace

bool ImportOptions::IsValid(std::string* error) const {
  auto fail = [&](std::string message) {
    if (error != nullptr) *error = std::move(message);
    return false;
  };
  if (!std::isfinite(floor_height_m) || floor_height_m <= 0.0 || floor_height_m > 100.0) {
    return fail("floor_height_m must be in (0, 100]");
  }
  if (!std::isfinite(default_height_m) || default_height_m <= 0.0 ||
      default_height_m > kMaxPlausibleHeightM) {
    return fail("default_height_m must be in (0, 1000]");
  }
  if (!std::isfinite(min_area_m2) || min_area_m2 < 0.0) {
    return fail("min_area_m2 must be finite and >= 0");
  }
  return true;
}

std::string_view SkipReasonName(SkipReason reason) {
  switch (reason) {
    case SkipReason::kUnclosedWay:
      return "unclosed way";
    case SkipReason::kMissingNodes:
      return "missing nodes";
    case SkipReason::kInvalidCoordinate:
      return "invalid coordinate";
    case SkipReason::kTooFewVertices:
      return "too few vertices";
    case SkipReason::kZeroArea:
      return "zero area";
    case SkipReason::kSelfIntersection:
      return "self-intersection";
    case SkipReason::kAssemblyFailed:
      return "multipolygon assembly failed";
    case SkipReason::kIncompleteRelation:
      return "incomplete relation";
    case SkipReason::kUnsupportedRelationType:
      return "unsupported relation type";
    case SkipReason::kUnsupportedGeometry:
      return "unsupported geometry";
    case SkipReason::kMalformedFeature:
      return "malformed feature";
    case SkipReason::kDuplicateOfRelation:
      return "duplicate of relation";
  }
  return "unknown";
}

SkipReason SkipReasonFromRingProblem(RingProblem problem) {
  switch (problem) {
    case RingProblem::kNonFiniteCoordinate:
      return SkipReason::kInvalidCoordinate;
    case RingProblem::kTooFewVertices:
      return SkipReason::kTooFewVertices;
    case RingProblem::kZeroArea:
      return SkipReason::kZeroArea;
    case RingProblem::kSelfIntersection:
      return SkipReason::kSelfIntersection;
    case RingProblem::kOk:
      break;
  }
  return SkipReason::kMalformedFeature;
}

std::string SkipExample::ToString() const {
  std::string s(OriginWord(origin));
  s += ' ';
  s += std::to_string(source_id);
  s += ": ";
  s += SkipReasonName(reason);
  if (!detail.empty()) {
    s += " (";
    s += detail;
    s += ')';
  }
  return s;
}

int64_t ImportReport::skipped_total() const {
  return std::accumulate(skipped.begin(), skipped.end(), int64_t{0});
}

std::string ImportReport::Summary() const {
  std::string s;
  char line[160];
  auto add = [&](const char* label, int64_t value) {
    std::snprintf(line, sizeof(line), "  %-34s %lld\n", label, static_cast<long long>(value));
    s += line;
  };
  s += "input\n";
  if (geojson_features > 0) add("geojson features", geojson_features);
  add("building ways", building_ways);
  add("  with height", building_ways_with_height);
  add("  with building:levels", building_ways_with_levels);
  add("  unclosed", building_ways_unclosed);
  add("building:part ways", part_ways);
  add("building relations", building_relations);
  add("  type=multipolygon", multipolygon_relations);
  s += "imported\n";
  add("buildings (outlines + parts)", imported_buildings);
  add("  parts", imported_parts);
  add("  outlines with parts", outlines_with_parts);
  for (int i = 0; i < kNumHeightSources; ++i) {
    const std::string label =
        "  height from " + std::string(HeightSourceName(static_cast<HeightSource>(i)));
    add(label.c_str(), height_sources[static_cast<size_t>(i)]);
  }
  add("  with min height", with_min_height);
  add("  unusable height/level values", rejected_height_values);
  add("  invalid holes dropped", holes_dropped);
  std::snprintf(line, sizeof(line), "skipped %lld\n", static_cast<long long>(skipped_total()));
  s += line;
  for (int i = 0; i < kNumSkipReasons; ++i) {
    if (skipped[static_cast<size_t>(i)] == 0) continue;
    const std::string label = "  " + std::string(SkipReasonName(static_cast<SkipReason>(i)));
    add(label.c_str(), skipped[static_cast<size_t>(i)]);
  }
  for (const SkipExample& e : examples) s += "  e.g. " + e.ToString() + "\n";
  std::snprintf(line, sizeof(line), "%lld bytes in %.3f s\n", static_cast<long long>(input_bytes),
                seconds);
  s += line;
  return s;
}

std::string_view ImportPhaseName(ImportPhase phase) {
  switch (phase) {
    case ImportPhase::kScanRelations:
      return "relations";
    case ImportPhase::kReadData:
      return "reading";
    case ImportPhase::kFinish:
      return "finishing";
  }
  return "unknown";
}

void BuildingCollector::AddExample(SkipReason reason, BuildingOrigin origin, int64_t source_id,
                                   std::string detail) {
  if (report_.examples.size() < options_.max_examples) {
    report_.examples.push_back({reason, origin, source_id, std::move(detail)});
  }
}

void BuildingCollector::Skip(SkipReason reason, BuildingOrigin origin, int64_t source_id,
                             std::string detail) {
  ++report_.skipped[static_cast<size_t>(reason)];
  AddExample(reason, origin, source_id, std::move(detail));
}

bool BuildingCollector::Add(BuildingOrigin origin, int64_t source_id, bool is_part,
                            std::vector<Ring> rings, const HeightTags& tags) {
  if (rings.empty()) {
    Skip(SkipReason::kTooFewVertices, origin, source_id, "no outer ring");
    return false;
  }
  const RingCheck outer = NormalizeRing(&rings[0], RingRole::kOuter, options_.min_area_m2);
  if (!outer.ok()) {
    Skip(SkipReasonFromRingProblem(outer.problem), origin, source_id, outer.detail);
    return false;
  }
  Building b;
  b.source_id = source_id;
  b.origin = origin;
  b.is_part = is_part;
  b.rings.reserve(rings.size());
  b.rings.push_back(std::move(rings[0]));
  for (size_t i = 1; i < rings.size(); ++i) {
    const RingCheck hole = NormalizeRing(&rings[i], RingRole::kInner, options_.min_area_m2);
    if (!hole.ok()) {
      ++report_.holes_dropped;
      AddExample(SkipReasonFromRingProblem(hole.problem), origin, source_id,
                 "hole " + std::to_string(i) + " dropped, building kept: " + hole.detail);
      continue;
    }
    b.rings.push_back(std::move(rings[i]));
  }
  const HeightRuleResult h =
      ApplyHeightRule(tags, options_.floor_height_m, options_.default_height_m);
  b.height_m = h.height_m;
  b.min_height_m = h.min_height_m;
  b.height_source = h.source;
  report_.rejected_height_values += h.rejected_values;
  buildings_.push_back(std::move(b));
  return true;
}

void BuildingCollector::Withdraw(size_t position, SkipReason reason, std::string detail) {
  if (position >= buildings_.size()) return;
  const Building& b = buildings_[position];
  Skip(reason, b.origin, b.source_id, std::move(detail));
  withdrawn_.push_back(position);
}

ImportResult BuildingCollector::Finish() && {
  ImportResult result;
  if (!withdrawn_.empty()) {
    std::sort(withdrawn_.begin(), withdrawn_.end());
    withdrawn_.erase(std::unique(withdrawn_.begin(), withdrawn_.end()), withdrawn_.end());
    std::vector<Building> kept;
    kept.reserve(buildings_.size() - withdrawn_.size());
    size_t next = 0;
    for (size_t i = 0; i < buildings_.size(); ++i) {
      if (next < withdrawn_.size() && withdrawn_[next] == i) {
        ++next;
        continue;
      }
      kept.push_back(std::move(buildings_[i]));
    }
    buildings_ = std::move(kept);
  }
  // Parts' representative points sorted by longitude: each outline then only tests the parts
  // whose point falls in its longitude range (bbox prefilter) before point-in-polygon.
  std::vector<std::pair<double, double>> part_points;  // (lon, lat)
  for (const Building& b : buildings_) {
    if (!b.is_part) continue;
    if (const std::optional<LatLon> p = RepresentativePoint(b.rings)) {
      part_points.emplace_back(p->lon, p->lat);
    }
  }
  std::sort(part_points.begin(), part_points.end());
  ImportReport& r = report_;
  for (size_t i = 0; i < buildings_.size(); ++i) {
    Building& b = buildings_[i];
    b.index = static_cast<uint32_t>(i);
    const LatLonBox box = BoundsOf(b);
    result.bounds.Extend(box);
    ++r.imported_buildings;
    ++r.height_sources[static_cast<size_t>(b.height_source)];
    if (b.min_height_m > 0.0) ++r.with_min_height;
    if (b.is_part) {
      ++r.imported_parts;
      continue;
    }
    auto it = std::lower_bound(part_points.begin(), part_points.end(),
                               std::make_pair(box.min_lon, -90.0));
    for (; it != part_points.end() && it->first <= box.max_lon; ++it) {
      const LatLon p{it->second, it->first};
      if (box.Contains(p) && PolygonContains(b.rings, p)) {
        b.has_parts = true;
        ++r.outlines_with_parts;
        break;
      }
    }
  }
  result.buildings = std::move(buildings_);
  result.report = std::move(report_);
  return result;
}

}  // namespace citypose
