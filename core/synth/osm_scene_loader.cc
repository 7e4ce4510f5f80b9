#include "core/synth/osm_scene_loader.h"

#include <osmium/area/assembler.hpp>
#include <osmium/area/multipolygon_manager.hpp>
#include <osmium/handler.hpp>
#include <osmium/handler/node_locations_for_ways.hpp>
#include <osmium/index/map/flex_mem.hpp>
#include <osmium/io/any_input.hpp>
#include <osmium/tags/tags_filter.hpp>
#include <osmium/visitor.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <optional>
#include <string_view>
#include <utility>
#include <vector>

#include "core/synth/scene_geometry.h"

namespace citypose {
namespace {

using LatLonRing = std::vector<LatLon>;

struct RawBuilding {
  std::vector<LatLonRing> rings;
  double height_m = 0.0;
  double min_height_m = 0.0;
  bool is_part = false;
  int64_t id = 0;
};

struct RawStreet {
  LatLonRing points;
  double half_width_m = 4.0;
  bool carriageway = true;
};

// "12", "12.5 m", "40 ft", "40'": metres, or nullopt when unparsable or not positive.
std::optional<double> ParseLength(const char* text) {
  if (text == nullptr) return std::nullopt;
  char* end = nullptr;
  const double v = std::strtod(text, &end);
  if (end == text || !std::isfinite(v) || v < 0) return std::nullopt;
  std::string_view rest(end);
  while (!rest.empty() && rest.front() == ' ') rest.remove_prefix(1);
  if (rest.starts_with("ft") || rest.starts_with("'")) return v * 0.3048;
  return v;
}

std::optional<double> ParseNumber(const char* text) {
  if (text == nullptr) return std::nullopt;
  char* end = nullptr;
  const double v = std::strtod(text, &end);
  if (end == text || !std::isfinite(v) || v < 0) return std::nullopt;
  return v;
}

// Half width and kind of a highway class; nullopt for ways that are not walkable streets.
std::optional<std::pair<double, bool>> HighwayWidth(std::string_view h) {
  if (h == "motorway" || h == "trunk" || h == "primary") return std::pair{7.0, true};
  if (h == "secondary") return std::pair{6.0, true};
  if (h == "tertiary") return std::pair{5.0, true};
  if (h == "residential" || h == "unclassified" || h == "living_street" ||
      h == "primary_link" || h == "secondary_link" || h == "tertiary_link") {
    return std::pair{4.0, true};
  }
  if (h == "service") return std::pair{3.0, true};
  if (h == "pedestrian") return std::pair{4.0, false};
  if (h == "footway" || h == "path" || h == "cycleway" || h == "steps") {
    return std::pair{1.2, false};
  }
  return std::nullopt;
}

class Collector : public osmium::handler::Handler {
 public:
  explicit Collector(const OsmSceneOptions& options) : options_(options) {}

  void area(const osmium::Area& area) {
    const osmium::TagList& tags = area.tags();
    const char* building = tags.get_value_by_key("building");
    const char* part = tags.get_value_by_key("building:part");
    const bool is_building = building != nullptr && std::strcmp(building, "no") != 0;
    const bool is_part = part != nullptr && std::strcmp(part, "no") != 0;
    if (!is_building && !is_part) return;
    RawBuilding b;
    b.is_part = is_part && !is_building;
    b.id = area.orig_id();
    std::optional<double> h = ParseLength(tags.get_value_by_key("height"));
    if (!h) h = ParseLength(tags.get_value_by_key("building:height"));
    if (!h) {
      const std::optional<double> levels = ParseNumber(tags.get_value_by_key("building:levels"));
      const std::optional<double> roof = ParseNumber(tags.get_value_by_key("roof:levels"));
      if (levels) h = (*levels + roof.value_or(0.0)) * options_.storey_height_m;
    }
    if (!h || !(*h > options_.min_height_m) || *h > 1000) h = options_.default_height_m;
    b.height_m = *h;
    std::optional<double> min_h = ParseLength(tags.get_value_by_key("min_height"));
    if (!min_h) {
      const std::optional<double> min_level =
          ParseNumber(tags.get_value_by_key("building:min_level"));
      if (min_level) min_h = *min_level * options_.storey_height_m;
    }
    // Contradicting tags (bottom not below top): a full-height block is the safer guess for
    // occlusion, as in core/map/height_rules.h.
    b.min_height_m = min_h.value_or(0.0);
    if (!(b.min_height_m < b.height_m)) b.min_height_m = 0.0;
    // One RawBuilding per outer ring: a multipolygon with two outers is two extrusions.
    for (const osmium::OuterRing& outer : area.outer_rings()) {
      RawBuilding piece = b;
      piece.rings.push_back(ToRing(outer));
      for (const osmium::InnerRing& inner : area.inner_rings(outer)) {
        piece.rings.push_back(ToRing(inner));
      }
      buildings.push_back(std::move(piece));
    }
  }

  void way(const osmium::Way& way) {
    const osmium::TagList& tags = way.tags();
    const char* highway = tags.get_value_by_key("highway");
    if (highway == nullptr) return;
    if (tags.has_tag("tunnel", "yes") || tags.has_tag("area", "yes")) return;
    const auto width = HighwayWidth(highway);
    if (!width) return;
    RawStreet s;
    s.half_width_m = width->first;
    s.carriageway = width->second;
    for (const osmium::NodeRef& n : way.nodes()) {
      if (!n.location().valid()) continue;
      s.points.push_back({n.location().lat(), n.location().lon()});
    }
    if (s.points.size() >= 2) streets.push_back(std::move(s));
  }

  void node(const osmium::Node& node) {
    if (!node.tags().has_tag("natural", "tree") || !node.location().valid()) return;
    trees.push_back({node.location().lat(), node.location().lon()});
  }

  std::vector<RawBuilding> buildings;
  std::vector<RawStreet> streets;
  std::vector<LatLon> trees;

 private:
  template <typename RingT>
  static LatLonRing ToRing(const RingT& ring) {
    LatLonRing out;
    for (const osmium::NodeRef& n : ring) {
      if (n.location().valid()) out.push_back({n.location().lat(), n.location().lon()});
    }
    if (out.size() > 1) out.pop_back();  // osmium rings repeat the first node
    return out;
  }

  const OsmSceneOptions& options_;
};

uint32_t HashId(int64_t id, uint32_t salt) {
  uint64_t x = static_cast<uint64_t>(id) * 0x9E3779B97F4A7C15ull + salt;
  x ^= x >> 31;
  x *= 0xBF58476D1CE4E5B9ull;
  x ^= x >> 29;
  return static_cast<uint32_t>(x);
}

}  // namespace

bool OsmSceneOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* m) {
    if (error != nullptr) *error = m;
    return false;
  };
  if (!(storey_height_m > 0.5 && storey_height_m < 10)) return fail("storey height out of range");
  if (!(default_height_m > 0.5 && default_height_m < 500)) return fail("default height out of range");
  if (!(min_height_m >= 0 && min_height_m < default_height_m)) return fail("bad min height");
  return true;
}

StatusOr<OsmScene> LoadOsmScene(const std::string& path, const OsmSceneOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) return InvalidArgumentError("OsmSceneOptions: " + error);
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return NotFoundError("no such map file: " + path);

  Collector collector(options);
  try {
    const osmium::io::File file(path);
    osmium::area::Assembler::config_type assembler_config;
    osmium::TagsFilter filter{false};
    filter.add_rule(true, "building");
    filter.add_rule(true, "building:part");
    osmium::area::MultipolygonManager<osmium::area::Assembler> manager{assembler_config, filter};
    osmium::relations::read_relations(file, manager);

    using Index = osmium::index::map::FlexMem<osmium::unsigned_object_id_type, osmium::Location>;
    Index index;
    osmium::handler::NodeLocationsForWays<Index> locations{index};
    locations.ignore_errors();
    osmium::io::Reader reader{file, osmium::osm_entity_bits::node | osmium::osm_entity_bits::way |
                                        osmium::osm_entity_bits::relation};
    osmium::apply(reader, locations, collector,
                  manager.handler([&collector](osmium::memory::Buffer&& buffer) {
                    osmium::apply(buffer, collector);
                  }));
    reader.close();
  } catch (const std::exception& e) {
    return DataLossError("cannot read OSM file " + path + ": " + e.what());
  }
  if (collector.buildings.empty()) return FailedPreconditionError("no buildings in " + path);

  LatLonBox box;
  for (const RawBuilding& b : collector.buildings) {
    for (const LatLon& p : b.rings[0]) box.Extend(p);
  }
  OsmScene scene;
  scene.frame = LocalEnuFrame(0.5 * (box.min_lat + box.max_lat), 0.5 * (box.min_lon + box.max_lon));
  auto to_enu = [&scene](const LatLonRing& ring) {
    std::vector<Eigen::Vector2d> out;
    out.reserve(ring.size());
    for (const LatLon& p : ring) out.push_back(scene.frame.EnuFromWgs84(p).head<2>());
    return out;
  };

  std::vector<ExtrudedBuilding> outlines;
  std::vector<ExtrudedBuilding> parts;
  std::vector<int64_t> outline_ids;
  for (const RawBuilding& raw : collector.buildings) {
    ExtrudedBuilding b;
    for (const LatLonRing& ring : raw.rings) b.rings.push_back(to_enu(ring));
    b.height_m = raw.height_m;
    b.min_height_m = raw.min_height_m;
    b.appearance_seed = HashId(raw.id, raw.is_part ? 7u : 3u);
    if (raw.is_part) {
      parts.push_back(std::move(b));
    } else {
      outlines.push_back(std::move(b));
    }
  }
  scene.buildings_read = static_cast<int>(collector.buildings.size());
  // Simple 3D Buildings: when parts lie inside an outline, the parts are the shape. A part's
  // ring centroid inside the outline's footprint decides.
  std::vector<Eigen::Vector2d> part_centres;
  for (const ExtrudedBuilding& p : parts) {
    Eigen::Vector2d c = Eigen::Vector2d::Zero();
    for (const Eigen::Vector2d& q : p.rings[0]) c += q;
    part_centres.push_back(c / static_cast<double>(p.rings[0].size()));
  }
  for (ExtrudedBuilding& o : outlines) {
    bool has_parts = false;
    Eigen::Vector2d lo = o.rings[0][0], hi = o.rings[0][0];
    for (const Eigen::Vector2d& q : o.rings[0]) {
      lo = lo.cwiseMin(q);
      hi = hi.cwiseMax(q);
    }
    for (const Eigen::Vector2d& c : part_centres) {
      if (c.x() < lo.x() || c.y() < lo.y() || c.x() > hi.x() || c.y() > hi.y()) continue;
      if (PointInRings(o.rings, c)) {
        has_parts = true;
        break;
      }
    }
    if (has_parts) {
      ++scene.outlines_replaced;
    } else {
      scene.model.buildings.push_back(std::move(o));
    }
  }
  for (ExtrudedBuilding& p : parts) scene.model.buildings.push_back(std::move(p));

  for (const RawStreet& s : collector.streets) {
    StreetPolyline street;
    street.points = to_enu(s.points);
    street.half_width_m = s.half_width_m;
    street.carriageway = s.carriageway;
    scene.model.streets.push_back(std::move(street));
  }
  scene.highways_read = static_cast<int>(collector.streets.size());
  uint32_t tree_seed = 1;
  for (const LatLon& t : collector.trees) {
    TreeObject tree;
    tree.position = scene.frame.EnuFromWgs84(t).head<2>();
    tree.seed = HashId(tree_seed++, 11u);
    const double r = static_cast<double>(tree.seed % 1000) / 1000.0;
    tree.crown_radius_m = 2.0 + 1.5 * r;
    tree.crown_half_height_m = 2.4 + 1.2 * r;
    tree.trunk_height_m = 2.2 + 1.0 * r;
    scene.model.trees.push_back(tree);
  }
  return scene;
}

SceneModel SceneModelFromBuildings(const LocalEnuFrame& frame,
                                   const std::vector<Building>& buildings) {
  SceneModel model;
  for (const Building& b : buildings) {
    if (b.has_parts || b.rings.empty()) continue;  // the parts describe the shape
    ExtrudedBuilding e;
    for (const Ring& ring : b.rings) {
      std::vector<Eigen::Vector2d> r;
      r.reserve(ring.size());
      for (const LatLon& p : ring) r.push_back(frame.EnuFromWgs84(p).head<2>());
      e.rings.push_back(std::move(r));
    }
    e.height_m = b.height_m;
    e.min_height_m = b.min_height_m;
    e.appearance_seed = HashId(b.source_id, b.is_part ? 7u : 3u);
    model.buildings.push_back(std::move(e));
  }
  return model;
}

}  // namespace citypose
