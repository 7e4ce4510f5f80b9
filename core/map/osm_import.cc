#include "core/map/osm_import.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string_view>
#include <system_error>
#include <unordered_map>
#include <unordered_set>
#include <utility>
#include <vector>

// GCC 12 reports a false -Wstringop-overread inside libosmium's builders at -O3 (DESIGN.md §8);
// it is not ours to fix and would only bury real warnings in this file's build output.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wstringop-overread"
#include <osmium/area/assembler.hpp>
#include <osmium/area/problem_reporter.hpp>
#include <osmium/handler.hpp>
#include <osmium/handler/node_locations_for_ways.hpp>
#include <osmium/index/map/flex_mem.hpp>
#include <osmium/io/any_input.hpp>
#include <osmium/memory/buffer.hpp>
#include <osmium/osm/area.hpp>
#include <osmium/osm/relation.hpp>
#include <osmium/osm/way.hpp>
#include <osmium/relations/relations_manager.hpp>
#include <osmium/visitor.hpp>
#pragma GCC diagnostic pop

namespace citypose {
namespace {

// flex_mem starts sparse and switches to a dense array when the ids are dense: right for
// small-to-medium extracts, without a temp file. Negative ids (JOSM edits) get their own.
using LocationIndex =
    osmium::index::map::FlexMem<osmium::unsigned_object_id_type, osmium::Location>;
using LocationHandler = osmium::handler::NodeLocationsForWays<LocationIndex, LocationIndex>;

bool EndsWith(std::string_view s, std::string_view suffix) {
  return s.size() >= suffix.size() && s.substr(s.size() - suffix.size()) == suffix;
}

std::string Lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

// building=* / building:part=* count unless the value is "no" (the OSM way to say "not").
bool TagSaysYes(const osmium::TagList& tags, const char* key) {
  const char* v = tags.get_value_by_key(key);
  return v != nullptr && std::strcmp(v, "no") != 0;
}

std::optional<std::string_view> Tag(const osmium::TagList& tags, const char* key) {
  const char* v = tags.get_value_by_key(key);
  if (v == nullptr) return std::nullopt;
  return std::string_view(v);
}

HeightTags HeightTagsOf(const osmium::TagList& tags) {
  HeightTags h;
  h.height = Tag(tags, "height");
  h.building_height = Tag(tags, "building:height");
  h.levels = Tag(tags, "building:levels");
  h.roof_levels = Tag(tags, "roof:levels");
  h.min_height = Tag(tags, "min_height");
  h.min_level = Tag(tags, "building:min_level");
  return h;
}

LatLon ToLatLon(const osmium::Location& loc) {
  return {loc.lat_without_check(), loc.lon_without_check()};
}

// Keeps the first problem libosmium's assembler reports for the relation being assembled, so a
// failed assembly can say why.
class FirstProblemReporter : public osmium::area::ProblemReporter {
 public:
  void Reset() { first_.clear(); }
  const std::string& first() const { return first_; }

  void report_intersection(osmium::object_id_type way1_id, osmium::Location, osmium::Location,
                           osmium::object_id_type way2_id, osmium::Location, osmium::Location,
                           osmium::Location) override {
    Note("ways " + std::to_string(way1_id) + " and " + std::to_string(way2_id) + " intersect");
  }
  void report_duplicate_segment(const osmium::NodeRef& nr1, const osmium::NodeRef&) override {
    Note("duplicate segment at node " + std::to_string(nr1.ref()));
  }
  void report_overlapping_segment(const osmium::NodeRef& nr1, const osmium::NodeRef&) override {
    Note("overlapping segments at node " + std::to_string(nr1.ref()));
  }
  void report_ring_not_closed(const osmium::NodeRef& nr, const osmium::Way* way) override {
    std::string s = "ring not closed at node " + std::to_string(nr.ref());
    if (way != nullptr) s += " of way " + std::to_string(way->id());
    Note(std::move(s));
  }
  void report_invalid_location(osmium::object_id_type way_id,
                               osmium::object_id_type node_id) override {
    Note("way " + std::to_string(way_id) + " references missing node " + std::to_string(node_id));
  }
  void report_role_should_be_outer(osmium::object_id_type way_id, osmium::Location,
                                   osmium::Location) override {
    Note("way " + std::to_string(way_id) + " should have role outer");
  }
  void report_role_should_be_inner(osmium::object_id_type way_id, osmium::Location,
                                   osmium::Location) override {
    Note("way " + std::to_string(way_id) + " should have role inner");
  }
  void report_way_in_multiple_rings(const osmium::Way& way) override {
    Note("way " + std::to_string(way.id()) + " is in several rings");
  }

 private:
  void Note(std::string s) {
    if (first_.empty()) first_ = std::move(s);
  }
  std::string first_;
};

// Reports progress through the caller's callback, at most once per percent.
class ProgressReporter {
 public:
  ProgressReporter(ProgressCallback callback, int64_t bytes_total)
      : callback_(std::move(callback)), bytes_total_(bytes_total) {}

  // Phase weights of the whole: pass 1 decompresses the whole file but decodes only relations.
  void Update(ImportPhase phase, int64_t bytes_done) {
    if (!callback_) return;
    double in_phase = bytes_total_ > 0 ? static_cast<double>(bytes_done) / bytes_total_ : 0.0;
    in_phase = std::clamp(in_phase, 0.0, 1.0);
    double fraction = 0.0;
    switch (phase) {
      case ImportPhase::kScanRelations:
        fraction = 0.15 * in_phase;
        break;
      case ImportPhase::kReadData:
        fraction = 0.15 + 0.8 * in_phase;
        break;
      case ImportPhase::kFinish:
        fraction = 0.95 + 0.05 * in_phase;
        break;
    }
    fraction = std::max(fraction, last_fraction_);
    if (phase == last_phase_ && fraction < last_fraction_ + 0.01 && fraction < 1.0) return;
    last_phase_ = phase;
    last_fraction_ = fraction;
    callback_(ImportProgress{phase, fraction, bytes_done, bytes_total_});
  }

 private:
  ProgressCallback callback_;
  int64_t bytes_total_;
  std::optional<ImportPhase> last_phase_;
  double last_fraction_ = 0.0;
};

// Collects type=multipolygon building relations in pass 1 and the member ways in pass 2, then
// assembles each complete relation with libosmium's area assembler.
class BuildingRelationsManager
    : public osmium::relations::RelationsManager<BuildingRelationsManager, false, true, false,
                                                 /*TCheckOrder=*/false> {
 public:
  BuildingRelationsManager(BuildingCollector* collector, const ImportOptions& options)
      : collector_(collector), options_(options) {
    config_.problem_reporter = &problems_;
    // An empty area would tell us nothing that "no area in the buffer" does not.
    config_.create_empty_areas = false;
  }

  static bool IsBuildingMultipolygon(const osmium::Relation& relation) {
    const char* type = relation.tags().get_value_by_key("type");
    return type != nullptr && std::strcmp(type, "multipolygon") == 0 &&
           (TagSaysYes(relation.tags(), "building") ||
            TagSaysYes(relation.tags(), "building:part"));
  }

  bool new_relation(const osmium::Relation& relation) const {
    return IsBuildingMultipolygon(relation) &&
           std::any_of(
               relation.members().cbegin(), relation.members().cend(),
               [](const osmium::RelationMember& m) { return m.type() == osmium::item_type::way; });
  }

  void complete_relation(const osmium::Relation& relation) {
    std::vector<const osmium::Way*> ways;
    ways.reserve(relation.members().size());
    for (const osmium::RelationMember& member : relation.members()) {
      if (member.ref() != 0) ways.push_back(get_member_way(member.ref()));
    }
    problems_.Reset();
    osmium::memory::Buffer buffer{4096, osmium::memory::Buffer::auto_grow::yes};
    try {
      osmium::area::Assembler assembler{config_};
      assembler(relation, ways, buffer);
    } catch (const osmium::invalid_location&) {
      collector_->Skip(
          SkipReason::kMissingNodes, BuildingOrigin::kOsmRelation, relation.id(),
          problems_.first().empty() ? "member way references missing nodes" : problems_.first());
      return;
    }
    bool any = false;
    const bool is_part = options_.import_parts && TagSaysYes(relation.tags(), "building:part");
    const HeightTags tags = HeightTagsOf(relation.tags());
    for (const osmium::Area& area : buffer.select<osmium::Area>()) {
      for (const osmium::OuterRing& outer : area.outer_rings()) {
        any = true;
        std::vector<Ring> rings(1);
        for (const osmium::NodeRef& nr : outer) rings[0].push_back(ToLatLon(nr.location()));
        for (const osmium::InnerRing& inner : area.inner_rings(outer)) {
          Ring& hole = rings.emplace_back();
          for (const osmium::NodeRef& nr : inner) hole.push_back(ToLatLon(nr.location()));
        }
        if (collector_->Add(BuildingOrigin::kOsmRelation, relation.id(), is_part, std::move(rings),
                            tags)) {
          imported_.insert(relation.id());
        }
      }
    }
    if (!any) {
      collector_->Skip(
          SkipReason::kAssemblyFailed, BuildingOrigin::kOsmRelation, relation.id(),
          problems_.first().empty() ? "member ways form no closed ring" : problems_.first());
    }
  }

  bool imported(osmium::object_id_type relation_id) const {
    return imported_.count(relation_id) > 0;
  }

 private:
  BuildingCollector* collector_;
  const ImportOptions& options_;
  std::unordered_set<osmium::object_id_type> imported_;
  FirstProblemReporter problems_;
  osmium::area::Assembler::config_type config_;
};

// A way that is an outer member of a building multipolygon: the relation it belongs to.
struct OuterOf {
  osmium::object_id_type relation_id = 0;
  bool relation_is_part = false;
};
using OuterMembership = std::unordered_map<osmium::object_id_type, OuterOf>;

// A building way imported at `position` that may duplicate relation `outer_of`'s outer ring.
struct DuplicateCandidate {
  size_t position = 0;
  osmium::object_id_type way_id = 0;
  OuterOf outer_of;
};

// Pass 2: turns building ways into Buildings (locations already set by LocationHandler) and
// notices unsorted input.
class WayHandler : public osmium::handler::Handler {
 public:
  WayHandler(BuildingCollector* collector, const ImportOptions& options,
             const OuterMembership* outer_membership)
      : collector_(collector), options_(options), outer_membership_(outer_membership) {}

  bool node_after_way() const { return node_after_way_; }
  const std::vector<DuplicateCandidate>& duplicate_candidates() const { return candidates_; }

  void node(const osmium::Node&) {
    if (seen_way_) node_after_way_ = true;
  }

  void way(const osmium::Way& way) {
    seen_way_ = true;
    const osmium::TagList& tags = way.tags();
    const bool building = TagSaysYes(tags, "building");
    const bool part = TagSaysYes(tags, "building:part");
    if (!building && !part) return;
    ImportReport& r = collector_->report();
    const osmium::WayNodeList& nodes = way.nodes();
    const bool closed =
        !nodes.empty() &&
        (nodes.front().ref() == nodes.back().ref() ||
         (nodes.front().location().valid() && nodes.front().location() == nodes.back().location()));
    if (building) {
      ++r.building_ways;
      if (tags.has_key("height")) ++r.building_ways_with_height;
      if (tags.has_key("building:levels")) ++r.building_ways_with_levels;
      if (!closed) ++r.building_ways_unclosed;
    }
    if (part) {
      ++r.part_ways;
      if (tags.has_key("height")) ++r.part_ways_with_height;
    }
    const bool is_part = part && options_.import_parts;
    if (!is_part && !building) return;
    if (!closed) {
      collector_->Skip(SkipReason::kUnclosedWay, BuildingOrigin::kOsmWay, way.id(),
                       "first node " + std::to_string(nodes.empty() ? 0 : nodes.front().ref()) +
                           ", last node " + std::to_string(nodes.empty() ? 0 : nodes.back().ref()));
      return;
    }
    std::vector<Ring> rings(1);
    rings[0].reserve(nodes.size());
    size_t missing = 0;
    osmium::object_id_type first_missing = 0;
    for (const osmium::NodeRef& nr : nodes) {
      if (!nr.location().valid()) {
        if (missing++ == 0) first_missing = nr.ref();
        continue;
      }
      rings[0].push_back(ToLatLon(nr.location()));
    }
    if (missing > 0) {
      collector_->Skip(SkipReason::kMissingNodes, BuildingOrigin::kOsmWay, way.id(),
                       std::to_string(missing) + " of " + std::to_string(nodes.size()) +
                           " nodes missing, e.g. node " + std::to_string(first_missing));
      return;
    }
    const size_t position = collector_->size();
    if (!collector_->Add(BuildingOrigin::kOsmWay, way.id(), is_part, std::move(rings),
                         HeightTagsOf(tags))) {
      return;
    }
    // Tagged both as a way and as its relation's outer ring: decided once relations are built.
    const auto it = outer_membership_->find(way.id());
    if (it != outer_membership_->end() && it->second.relation_is_part == is_part) {
      candidates_.push_back({position, way.id(), it->second});
    }
  }

 private:
  BuildingCollector* collector_;
  const ImportOptions& options_;
  const OuterMembership* outer_membership_;
  std::vector<DuplicateCandidate> candidates_;
  bool seen_way_ = false;
  bool node_after_way_ = false;
};

// libosmium's reader format string for the file, from its first bytes (so a PBF named .osm
// still reads) and, for compressed files, its name. nullopt when it is not OSM data.
std::optional<std::string> DetectFormat(const std::string& path, std::string* why) {
  std::ifstream in(path, std::ios::binary);
  char head[64] = {};
  in.read(head, sizeof(head));
  const auto n = static_cast<size_t>(in.gcount());
  const std::string_view bytes(head, n);
  const std::string lower = Lower(path);
  const bool gz = n >= 2 && static_cast<unsigned char>(head[0]) == 0x1f &&
                  static_cast<unsigned char>(head[1]) == 0x8b;
  const bool bz2 = bytes.substr(0, 3) == "BZh";
  if (gz || bz2) {
    // The payload's format is only known from the name: x.opl.gz is OPL, anything else XML.
    const bool opl = lower.find(".opl.") != std::string::npos;
    return std::string(opl ? "opl" : "osm") + (gz ? ".gz" : ".bz2");
  }
  // PBF: 4-byte big-endian BlobHeader size, then field 1 (type) = "OSMHeader".
  if (n >= 15 && static_cast<unsigned char>(head[0]) == 0 && head[4] == 0x0a &&
      bytes.substr(6, 9) == "OSMHeader") {
    return "pbf";
  }
  size_t i = bytes.substr(0, 3) == "\xEF\xBB\xBF" ? 3 : 0;
  while (i < n && std::strchr(" \t\r\n", head[i]) != nullptr) ++i;
  if (i < n && head[i] == '<') return "osm";
  if (EndsWith(lower, ".opl")) return "opl";
  *why = "neither OSM XML nor OSM PBF (unrecognised content)";
  return std::nullopt;
}

}  // namespace

bool HasOsmFileExtension(const std::string& path) {
  const std::string lower = Lower(path);
  for (const char* suffix :
       {".osm", ".pbf", ".osm.gz", ".osm.bz2", ".opl", ".opl.gz", ".opl.bz2", ".osm.xml"}) {
    if (EndsWith(lower, suffix)) return true;
  }
  return false;
}

StatusOr<ImportResult> ImportOsmFile(const std::string& path, const ImportOptions& options,
                                     ProgressCallback progress) {
  const auto start = std::chrono::steady_clock::now();
  std::string error;
  if (!options.IsValid(&error)) return InvalidArgumentError("ImportOptions: " + error);

  std::error_code ec;
  const std::filesystem::file_status st = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(st)) return NotFoundError("no such file: " + path);
  if (!std::filesystem::is_regular_file(st)) {
    return InvalidArgumentError("not a regular file: " + path);
  }
  const auto size = static_cast<int64_t>(std::filesystem::file_size(path, ec));
  if (ec) return NotFoundError("cannot read " + path + ": " + ec.message());
  if (size == 0) return InvalidArgumentError("empty file, no OSM data: " + path);
  const std::optional<std::string> format = DetectFormat(path, &error);
  if (!format) return InvalidArgumentError(path + " is not an OSM file: " + error);

  BuildingCollector collector(options);
  ImportReport& report = collector.report();
  report.input_bytes = size;
  ProgressReporter progress_reporter(std::move(progress), size);
  try {
    const osmium::io::File file(path, *format);
    BuildingRelationsManager relations(&collector, options);
    OuterMembership outer_membership;

    // Pass 1: relations only; remembers which ways the building multipolygons need.
    {
      osmium::io::Reader reader(file, osmium::osm_entity_bits::relation, osmium::io::read_meta::no);
      while (osmium::memory::Buffer buffer = reader.read()) {
        for (const osmium::Relation& relation : buffer.select<osmium::Relation>()) {
          const osmium::TagList& tags = relation.tags();
          if (!TagSaysYes(tags, "building") && !TagSaysYes(tags, "building:part")) continue;
          ++report.building_relations;
          if (tags.has_key("height")) ++report.building_relations_with_height;
          if (BuildingRelationsManager::IsBuildingMultipolygon(relation)) {
            ++report.multipolygon_relations;
            const bool relation_is_part = options.import_parts && TagSaysYes(tags, "building:part");
            for (const osmium::RelationMember& m : relation.members()) {
              if (m.type() != osmium::item_type::way) continue;
              const std::string_view role = m.role();
              if (role == "outer" || role.empty()) {
                outer_membership[m.ref()] = {relation.id(), relation_is_part};
              }
            }
            if (!relations.new_relation(relation)) {
              collector.Skip(SkipReason::kAssemblyFailed, BuildingOrigin::kOsmRelation,
                             relation.id(), "multipolygon without way members");
            }
          } else {
            const char* type = tags.get_value_by_key("type");
            collector.Skip(SkipReason::kUnsupportedRelationType, BuildingOrigin::kOsmRelation,
                           relation.id(),
                           std::string("type=") + (type == nullptr ? "(none)" : type) +
                               "; only type=multipolygon relations carry geometry");
          }
          relations.relation(relation);
        }
        progress_reporter.Update(ImportPhase::kScanRelations,
                                 static_cast<int64_t>(reader.offset()));
      }
      reader.close();
      relations.prepare_for_lookup();
    }

    // Pass 2: node locations, building ways, multipolygon member ways (assembled as soon as a
    // relation's last member way arrives).
    {
      LocationIndex positive_ids;
      LocationIndex negative_ids;
      LocationHandler locations(positive_ids, negative_ids);
      locations.ignore_errors();  // a missing node becomes an invalid location, reported below
      WayHandler ways(&collector, options, &outer_membership);
      osmium::io::Reader reader(file, osmium::osm_entity_bits::node | osmium::osm_entity_bits::way,
                                osmium::io::read_meta::no);
      auto& relation_members = relations.handler();
      while (osmium::memory::Buffer buffer = reader.read()) {
        osmium::apply(buffer, locations, ways, relation_members);
        if (ways.node_after_way()) {
          return FailedPreconditionError(
              path + " is not sorted (a node follows a way); run `osmium sort` on it first");
        }
        progress_reporter.Update(ImportPhase::kReadData, static_cast<int64_t>(reader.offset()));
      }
      reader.close();
      for (const DuplicateCandidate& d : ways.duplicate_candidates()) {
        if (!relations.imported(d.outer_of.relation_id)) continue;
        collector.Withdraw(d.position, SkipReason::kDuplicateOfRelation,
                           "also the outer ring of building relation " +
                               std::to_string(d.outer_of.relation_id) +
                               ", which is imported with its holes");
      }
    }

    relations.for_each_incomplete_relation([&](const osmium::relations::RelationHandle& handle) {
      size_t wanted = 0;
      size_t missing = 0;
      osmium::object_id_type first_missing = 0;
      for (const osmium::RelationMember& member : handle->members()) {
        if (member.ref() == 0) continue;
        ++wanted;
        if (relations.get_member_way(member.ref()) == nullptr && missing++ == 0) {
          first_missing = member.ref();
        }
      }
      collector.Skip(SkipReason::kIncompleteRelation, BuildingOrigin::kOsmRelation, handle->id(),
                     std::to_string(missing) + " of " + std::to_string(wanted) +
                         " member ways not in the file, e.g. way " + std::to_string(first_missing));
    });
  } catch (const osmium::xml_error& e) {
    return DataLossError("damaged or non-OSM XML in " + path + ": " + e.what());
  } catch (const osmium::pbf_error& e) {
    return DataLossError("damaged OSM PBF in " + path + ": " + e.what());
  } catch (const osmium::opl_error& e) {
    return DataLossError("damaged OPL in " + path + ": " + e.what());
  } catch (const osmium::format_version_error& e) {
    return InvalidArgumentError("unsupported OSM format version in " + path + ": " + e.what());
  } catch (const osmium::unsupported_file_format_error& e) {
    return InvalidArgumentError("unsupported file format " + path + ": " + e.what());
  } catch (const osmium::io_error& e) {
    // After its subclasses (xml/pbf/opl/format errors), which say more.
    return DataLossError("cannot read OSM file " + path + ": " + e.what());
  } catch (const std::bad_alloc&) {
    return InternalError("out of memory importing " + path);
  } catch (const std::exception& e) {
    return DataLossError("cannot import " + path + ": " + e.what());
  }

  progress_reporter.Update(ImportPhase::kFinish, 0);
  ImportResult result = std::move(collector).Finish();
  result.report.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  progress_reporter.Update(ImportPhase::kFinish, size);
  return result;
}

}  // namespace citypose
