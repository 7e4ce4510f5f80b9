#include "proto/geojson_buildings.h"

#include <charconv>
#include <chrono>
#include <cmath>
#include <deque>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <optional>
#include <utility>
#include <vector>

namespace citypose {
namespace {

using nlohmann::json;

// Property values as the height rule wants them: strings as they are, numbers in their
// shortest round-trip text so "12.5" and 12.5 go through the same parser.
class PropertyText {
 public:
  explicit PropertyText(const json* properties) : properties_(properties) {}

  std::optional<std::string_view> Get(const char* key) {
    if (properties_ == nullptr || !properties_->is_object()) return std::nullopt;
    const auto it = properties_->find(key);
    if (it == properties_->end() || it->is_null()) return std::nullopt;
    std::string& slot = storage_.emplace_back();
    if (it->is_string()) {
      slot = it->get<std::string>();
    } else if (it->is_number()) {
      char buf[64];
      const double v = it->get<double>();
      const auto [end, ec] = std::to_chars(buf, buf + sizeof(buf), v);
      slot.assign(buf, ec == std::errc() ? end : buf);
    }
    // Booleans, arrays, objects: present but unusable (slot stays empty, which never parses).
    return std::string_view(slot);
  }

 private:
  const json* properties_;
  // A deque: growing it never moves earlier strings, so the returned views stay valid.
  std::deque<std::string> storage_;
};

bool SaysYes(const json* properties, const char* key) {
  if (properties == nullptr || !properties->is_object()) return false;
  const auto it = properties->find(key);
  if (it == properties->end() || it->is_null()) return false;
  if (it->is_string()) return it->get<std::string>() != "no";
  if (it->is_boolean()) return it->get<bool>();
  return true;
}

// Parses one GeoJSON linear ring ([[lon, lat], ...]); false with *why on bad structure.
bool ParseRing(const json& j, Ring* ring, std::string* why) {
  if (!j.is_array()) {
    *why = "ring is not an array";
    return false;
  }
  ring->reserve(j.size());
  for (const json& pos : j) {
    if (!pos.is_array() || pos.size() < 2 || !pos[0].is_number() || !pos[1].is_number()) {
      *why = "position is not [longitude, latitude]";
      return false;
    }
    ring->push_back(LatLon{pos[1].get<double>(), pos[0].get<double>()});
  }
  return true;
}

// A Polygon's coordinates ([outer, hole, ...]) into rings.
bool ParsePolygon(const json& j, std::vector<Ring>* rings, std::string* why) {
  if (!j.is_array() || j.empty()) {
    *why = "polygon coordinates are not a non-empty array of rings";
    return false;
  }
  for (const json& ring : j) {
    if (!ParseRing(ring, &rings->emplace_back(), why)) return false;
  }
  return true;
}

int64_t FeatureId(const json& feature, int64_t index) {
  const auto it = feature.find("id");
  if (it == feature.end()) return index;
  if (it->is_number_integer()) return it->get<int64_t>();
  if (it->is_string()) {
    const std::string s = it->get<std::string>();
    int64_t id = 0;
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), id);
    if (ec == std::errc() && end == s.data() + s.size()) return id;
  }
  return index;
}

void ImportFeature(const json& feature, int64_t index, const ImportOptions& options,
                   BuildingCollector* collector) {
  ++collector->report().geojson_features;
  if (!feature.is_object()) {
    collector->Skip(SkipReason::kMalformedFeature, BuildingOrigin::kGeoJson, index,
                    "feature is not an object");
    return;
  }
  const int64_t id = FeatureId(feature, index);
  const auto geometry_it = feature.find("geometry");
  if (geometry_it == feature.end() || geometry_it->is_null()) {
    collector->Skip(SkipReason::kUnsupportedGeometry, BuildingOrigin::kGeoJson, id,
                    "feature has no geometry");
    return;
  }
  const json& geometry = *geometry_it;
  const auto props_it = feature.find("properties");
  const json* properties = props_it == feature.end() ? nullptr : &*props_it;
  const std::string type =
      geometry.is_object() && geometry.contains("type") && geometry["type"].is_string()
          ? geometry["type"].get<std::string>()
          : std::string();
  const auto coords_it = geometry.is_object() ? geometry.find("coordinates") : geometry.end();
  if (type != "Polygon" && type != "MultiPolygon") {
    collector->Skip(type.empty() ? SkipReason::kMalformedFeature : SkipReason::kUnsupportedGeometry,
                    BuildingOrigin::kGeoJson, id,
                    type.empty() ? "geometry has no type" : "geometry type " + type);
    return;
  }
  if (coords_it == geometry.end()) {
    collector->Skip(SkipReason::kMalformedFeature, BuildingOrigin::kGeoJson, id,
                    type + " without coordinates");
    return;
  }
  std::vector<std::vector<Ring>> polygons;
  std::string why;
  if (type == "Polygon") {
    if (!ParsePolygon(*coords_it, &polygons.emplace_back(), &why)) {
      collector->Skip(SkipReason::kMalformedFeature, BuildingOrigin::kGeoJson, id, why);
      return;
    }
  } else {
    if (!coords_it->is_array()) {
      collector->Skip(SkipReason::kMalformedFeature, BuildingOrigin::kGeoJson, id,
                      "MultiPolygon coordinates are not an array");
      return;
    }
    for (const json& polygon : *coords_it) {
      if (!ParsePolygon(polygon, &polygons.emplace_back(), &why)) {
        collector->Skip(SkipReason::kMalformedFeature, BuildingOrigin::kGeoJson, id, why);
        return;
      }
    }
  }

  PropertyText text(properties);
  HeightTags tags;
  tags.height = text.Get("height");
  tags.building_height = text.Get("building:height");
  tags.levels = text.Get("building:levels");
  tags.roof_levels = text.Get("roof:levels");
  tags.min_height = text.Get("min_height");
  tags.min_level = text.Get("building:min_level");
  // The properties citypose-server's GET /v1/buildings writes (heightM, minHeightM, part), so
  // its answer is a map too: citypose-client draws its overlays from it.
  if (!tags.height) tags.height = text.Get("heightM");
  if (!tags.min_height) tags.min_height = text.Get("minHeightM");
  const bool is_part = options.import_parts && (SaysYes(properties, "building:part") ||
                                                SaysYes(properties, "part"));
  for (std::vector<Ring>& rings : polygons) {
    collector->Add(BuildingOrigin::kGeoJson, id, is_part, std::move(rings), tags);
  }
}

}  // namespace

StatusOr<ImportResult> ImportGeoJsonBuildings(std::string_view text, const ImportOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  std::string error;
  if (!options.IsValid(&error)) return InvalidArgumentError("ImportOptions: " + error);
  json doc;
  try {
    doc = json::parse(text.begin(), text.end());
  } catch (const json::exception& e) {
    return InvalidArgumentError(std::string("not valid JSON: ") + e.what());
  }
  BuildingCollector collector(options);
  collector.report().input_bytes = static_cast<int64_t>(text.size());
  try {
    const std::string type = doc.is_object() && doc.contains("type") && doc["type"].is_string()
                                 ? doc["type"].get<std::string>()
                                 : std::string();
    if (type == "FeatureCollection") {
      const auto it = doc.find("features");
      if (it == doc.end() || !it->is_array()) {
        return InvalidArgumentError("GeoJSON FeatureCollection without a \"features\" array");
      }
      int64_t index = 0;
      for (const json& feature : *it) ImportFeature(feature, index++, options, &collector);
    } else if (type == "Feature") {
      ImportFeature(doc, 0, options, &collector);
    } else if (type == "Polygon" || type == "MultiPolygon") {
      ImportFeature(json{{"type", "Feature"}, {"geometry", doc}}, 0, options, &collector);
    } else {
      return InvalidArgumentError(
          "GeoJSON must be a FeatureCollection, Feature, Polygon or MultiPolygon" +
          (type.empty() ? std::string(" (no \"type\")") : " (got type \"" + type + "\")"));
    }
  } catch (const json::exception& e) {
    // Only reachable through a bug in the checks above; never let it cross the API.
    return InternalError(std::string("GeoJSON import: ") + e.what());
  }
  ImportResult result = std::move(collector).Finish();
  result.report.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

StatusOr<ImportResult> ImportGeoJsonBuildingsFile(const std::string& path,
                                                  const ImportOptions& options,
                                                  ProgressCallback progress) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return NotFoundError("no such file: " + path);
  if (!std::filesystem::is_regular_file(path, ec)) {
    return InvalidArgumentError("not a regular file: " + path);
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return NotFoundError("cannot open " + path);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) return DataLossError("read error on " + path);
  if (text.empty()) return InvalidArgumentError("empty file, no GeoJSON: " + path);
  const auto total = static_cast<int64_t>(text.size());
  if (progress) progress(ImportProgress{ImportPhase::kReadData, 0.0, 0, total});
  StatusOr<ImportResult> result = ImportGeoJsonBuildings(text, options);
  if (!result.ok()) {
    return Status(result.status().code(), path + ": " + result.status().message());
  }
  if (progress) progress(ImportProgress{ImportPhase::kFinish, 1.0, total, total});
  return result;
}

}  // namespace citypose
