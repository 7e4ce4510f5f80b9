#include "core/synth/osm_scene_loader.h"

#include <exception>
#include <optional>
#include <osmium/handler.hpp>
#include <osmium/handler/node_locations_for_ways.hpp>
#include <osmium/index/map/flex_mem.hpp>
#include <osmium/io/any_input.hpp>
#include <osmium/visitor.hpp>
#include <string_view>
#include <utility>
#include <vector>

#include "core/map/osm_import.h"

namespace citypose {
namespace {

struct RawStreet {
  std::vector<LatLon> points;
  double half_width_m = 4.0;
  bool carriageway = true;
};

// Half width and kind of a highway class; nullopt for ways people do not stand on with a
// phone (motorways are kept: the map may have no other streets near some façades).
std::optional<std::pair<double, bool>> HighwayWidth(std::string_view h) {
  if (h == "motorway" || h == "trunk" || h == "primary") return std::pair{7.0, true};
  if (h == "secondary") return std::pair{6.0, true};
  if (h == "tertiary") return std::pair{5.0, true};
  if (h == "residential" || h == "unclassified" || h == "living_street" || h == "primary_link" ||
      h == "secondary_link" || h == "tertiary_link") {
    return std::pair{4.0, true};
  }
  if (h == "service") return std::pair{3.0, true};
  if (h == "pedestrian") return std::pair{4.0, false};
  if (h == "footway" || h == "path" || h == "cycleway" || h == "steps") {
    return std::pair{1.2, false};
  }
  return std::nullopt;
}

class StreetCollector : public osmium::handler::Handler {
 public:
  void way(const osmium::Way& way) {
    const osmium::TagList& tags = way.tags();
    const char* highway = tags.get_value_by_key("highway");
    if (highway == nullptr) return;
    // Underground or mapped as an area: not a centre line anyone stands on.
    if (tags.has_tag("tunnel", "yes") || tags.has_tag("area", "yes")) return;
    const auto width = HighwayWidth(highway);
    if (!width) return;
    RawStreet s;
    s.half_width_m = width->first;
    s.carriageway = width->second;
    for (const osmium::NodeRef& n : way.nodes()) {
      if (n.location().valid()) s.points.push_back({n.location().lat(), n.location().lon()});
    }
    if (s.points.size() >= 2) streets.push_back(std::move(s));
  }

  void node(const osmium::Node& node) {
    if (node.tags().has_tag("natural", "tree") && node.location().valid()) {
      trees.push_back({node.location().lat(), node.location().lon()});
    }
  }

  std::vector<RawStreet> streets;
  std::vector<LatLon> trees;
};

uint32_t HashId(int64_t id, uint32_t salt) {
  uint64_t x = static_cast<uint64_t>(id) * 0x9E3779B97F4A7C15ull + salt;
  x ^= x >> 31;
  x *= 0xBF58476D1CE4E5B9ull;
  x ^= x >> 29;
  return static_cast<uint32_t>(x);
}

}  // namespace

SceneModel SceneModelFromBuildings(const LocalEnuFrame& frame,
                                   const std::vector<Building>& buildings) {
  SceneModel model;
  for (const Building& b : buildings) {
    if (b.has_parts || b.rings.empty()) continue;
    ExtrudedBuilding e;
    for (const Ring& ring : b.rings) {
      std::vector<Eigen::Vector2d> r;
      r.reserve(ring.size());
      for (const LatLon& p : ring) r.push_back(frame.EnuFromWgs84(p).head<2>());
      e.rings.push_back(std::move(r));
    }
    e.height_m = b.height_m;
    e.min_height_m = b.min_height_m;
    // Stable per OSM object (not per import order), so a building keeps its look when the
    // extract changes around it.
    e.appearance_seed =
        HashId(b.source_id, static_cast<uint32_t>(b.origin) * 2 + (b.is_part ? 1 : 0));
    model.buildings.push_back(std::move(e));
  }
  return model;
}

StatusOr<OsmScene> LoadOsmScene(const std::string& path, const OsmSceneOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) return InvalidArgumentError("OsmSceneOptions: " + error);
  StatusOr<ImportResult> imported = ImportOsmFile(path, options.import);
  if (!imported.ok()) return imported.status();
  if (imported->buildings.empty() || imported->bounds.empty()) {
    return FailedPreconditionError("no buildings in " + path);
  }
  StreetCollector collector;
  try {
    const osmium::io::File file(path);
    using Index = osmium::index::map::FlexMem<osmium::unsigned_object_id_type, osmium::Location>;
    Index index;
    osmium::handler::NodeLocationsForWays<Index> locations{index};
    locations.ignore_errors();
    osmium::io::Reader reader{file, osmium::osm_entity_bits::node | osmium::osm_entity_bits::way};
    osmium::apply(reader, locations, collector);
    reader.close();
  } catch (const std::exception& e) {
    return DataLossError("cannot read OSM file " + path + ": " + e.what());
  }

  const LatLonBox& box = imported->bounds;
  OsmScene scene;
  scene.frame = LocalEnuFrame(0.5 * (box.min_lat + box.max_lat), 0.5 * (box.min_lon + box.max_lon));
  scene.model = SceneModelFromBuildings(scene.frame, imported->buildings);
  scene.import_report = std::move(imported->report);
  for (const RawStreet& s : collector.streets) {
    StreetPolyline street;
    for (const LatLon& p : s.points) street.points.push_back(scene.frame.EnuFromWgs84(p).head<2>());
    street.half_width_m = s.half_width_m;
    street.carriageway = s.carriageway;
    scene.model.streets.push_back(std::move(street));
  }
  scene.highways_read = static_cast<int>(collector.streets.size());
  uint32_t tree_id = 1;
  for (const LatLon& t : collector.trees) {
    TreeObject tree;
    tree.position = scene.frame.EnuFromWgs84(t).head<2>();
    tree.seed = HashId(tree_id++, 11u);
    const double r = static_cast<double>(tree.seed % 1000) / 1000.0;
    tree.crown_radius_m = 1.8 + 1.2 * r;
    tree.crown_half_height_m = 2.0 + 1.0 * r;
    tree.trunk_height_m = 2.0 + 1.0 * r;
    scene.model.trees.push_back(tree);
  }
  scene.trees_read = static_cast<int>(collector.trees.size());
  return scene;
}

}  // namespace citypose
