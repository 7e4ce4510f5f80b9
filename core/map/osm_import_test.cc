#include "core/map/osm_import.h"
#include "core/base/temp_dir.h"

#include <gtest/gtest.h>
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <string>
#include <vector>

namespace citypose {
namespace {

namespace fs = std::filesystem;

std::string SharedOsm(const std::string& name) {
  return std::string(CITYPOSE_SHARED_DATA_DIR) + "/osm/" + name;
}

// A per-test scratch directory, removed afterwards.
class TempDir : public testing::TempDir {
 public:
  TempDir() : testing::TempDir("citypose_osm_import") {}
};

// Builds a small sorted OSM XML file with coordinates given in metres about Heidelberg.
class OsmXml {
 public:
  int64_t Node(double east_m, double north_m) {
    constexpr double kLat0 = 49.41;
    constexpr double kLon0 = 8.70;
    constexpr double kMetresPerDegree = 6378137.0 * std::numbers::pi / 180.0;
    const double lat = kLat0 + north_m / kMetresPerDegree;
    const double lon =
        kLon0 + east_m / (kMetresPerDegree * std::cos(kLat0 * std::numbers::pi / 180.0));
    char line[160];
    std::snprintf(line, sizeof(line), "  <node id=\"%lld\" lat=\"%.7f\" lon=\"%.7f\"/>\n",
                  static_cast<long long>(next_node_), lat, lon);
    nodes_ += line;
    return next_node_++;
  }
  // Four corners of an axis-aligned square, counter-clockwise, closed.
  std::vector<int64_t> Square(double x, double y, double size) {
    const int64_t a = Node(x, y);
    const int64_t b = Node(x + size, y);
    const int64_t c = Node(x + size, y + size);
    const int64_t d = Node(x, y + size);
    return {a, b, c, d, a};
  }
  void Way(int64_t id, const std::vector<int64_t>& refs,
           const std::vector<std::pair<std::string, std::string>>& tags) {
    ways_ += "  <way id=\"" + std::to_string(id) + "\">\n";
    for (int64_t r : refs) ways_ += "    <nd ref=\"" + std::to_string(r) + "\"/>\n";
    ways_ += Tags(tags) + "  </way>\n";
  }
  void Relation(int64_t id, const std::vector<std::pair<int64_t, std::string>>& way_members,
                const std::vector<std::pair<std::string, std::string>>& tags) {
    relations_ += "  <relation id=\"" + std::to_string(id) + "\">\n";
    for (const auto& [ref, role] : way_members) {
      relations_ +=
          "    <member type=\"way\" ref=\"" + std::to_string(ref) + "\" role=\"" + role + "\"/>\n";
    }
    relations_ += Tags(tags) + "  </relation>\n";
  }
  std::string Text() const {
    return "<?xml version='1.0' encoding='UTF-8'?>\n<osm version=\"0.6\" generator=\"test\">\n" +
           nodes_ + ways_ + relations_ + "</osm>\n";
  }

 private:
  static std::string Tags(const std::vector<std::pair<std::string, std::string>>& tags) {
    std::string s;
    for (const auto& [k, v] : tags) s += "    <tag k=\"" + k + "\" v=\"" + v + "\"/>\n";
    return s;
  }
  int64_t next_node_ = 1;
  std::string nodes_, ways_, relations_;
};

// One of everything: good and broken ways, parts, multipolygons, relations to skip.
std::string MixedFixture() {
  OsmXml osm;
  const auto outline = osm.Square(0, 0, 20);
  const auto part = osm.Square(5, 5, 5);
  const int64_t u1 = osm.Node(40, 0), u2 = osm.Node(50, 0), u3 = osm.Node(50, 10);
  const int64_t m1 = osm.Node(60, 0), m2 = osm.Node(70, 0);
  // Bowtie: (80,0) (90,10) (90,0) (80,10).
  const int64_t b1 = osm.Node(80, 0), b2 = osm.Node(90, 10), b3 = osm.Node(90, 0),
                b4 = osm.Node(80, 10);
  const int64_t z1 = osm.Node(100, 0), z2 = osm.Node(105, 0), z3 = osm.Node(110, 0);
  const auto not_a_building = osm.Square(120, 0, 10);
  const auto mp_outer1 = osm.Square(200, 0, 30);
  const auto mp_inner1 = osm.Square(210, 10, 10);
  const auto mp_outer2 = osm.Square(300, 0, 10);
  const int64_t o1 = osm.Node(400, 0), o2 = osm.Node(410, 0), o3 = osm.Node(410, 10);
  const auto double_tagged = osm.Square(500, 0, 30);
  const auto double_tagged_hole = osm.Square(510, 10, 10);

  osm.Way(100, outline, {{"building", "yes"}, {"height", "40 ft"}});
  osm.Way(101, part, {{"building:part", "yes"}, {"height", "30"}, {"min_height", "10"}});
  osm.Way(102, {u1, u2, u3}, {{"building", "yes"}});                    // unclosed
  osm.Way(103, {m1, m2, 999999, m1}, {{"building", "house"}});          // missing node
  osm.Way(104, {b1, b2, b3, b4, b1}, {{"building", "yes"}});            // bowtie
  osm.Way(105, {z1, z2, z3, z1}, {{"building", "yes"}});                // zero area
  osm.Way(106, not_a_building, {{"building", "no"}, {"height", "5"}});  // not a building
  osm.Way(107, mp_outer1, {});
  osm.Way(108, mp_inner1, {});
  osm.Way(109, mp_outer2, {});
  osm.Way(110, {o1, o2, o3}, {});  // open ring for a broken multipolygon
  // Tagged twice: as a building way and as the outer ring of building relation 204.
  osm.Way(111, double_tagged, {{"building", "yes"}, {"height", "8"}});
  osm.Way(112, double_tagged_hole, {});

  osm.Relation(200, {{107, "outer"}, {108, "inner"}, {109, "outer"}},
               {{"type", "multipolygon"}, {"building", "yes"}, {"building:levels", "4"}});
  osm.Relation(201, {{100, "outline"}, {101, "part"}}, {{"type", "building"}, {"building", "yes"}});
  osm.Relation(202, {{5000, "outer"}}, {{"type", "multipolygon"}, {"building", "yes"}});
  osm.Relation(203, {{110, "outer"}}, {{"type", "multipolygon"}, {"building", "yes"}});
  osm.Relation(204, {{111, "outer"}, {112, "inner"}},
               {{"type", "multipolygon"}, {"building", "yes"}, {"height", "8"}});
  return osm.Text();
}

const Building* FindBuilding(const ImportResult& r, BuildingOrigin origin, int64_t id,
                             size_t nth = 0) {
  for (const Building& b : r.buildings) {
    if (b.origin == origin && b.source_id == id && nth-- == 0) return &b;
  }
  return nullptr;
}

bool HasExample(const ImportReport& report, SkipReason reason, int64_t id) {
  return std::any_of(report.examples.begin(), report.examples.end(),
                     [&](const SkipExample& e) { return e.reason == reason && e.source_id == id; });
}

// Invariants every import must satisfy, whatever the input.
void ExpectWellFormed(const ImportResult& r) {
  for (size_t i = 0; i < r.buildings.size(); ++i) {
    const Building& b = r.buildings[i];
    ASSERT_EQ(b.index, i);
    ASSERT_FALSE(b.rings.empty());
    for (size_t k = 0; k < b.rings.size(); ++k) {
      ASSERT_GE(b.rings[k].size(), 3u) << "building " << i;
      const double area = SignedRingAreaM2(b.rings[k]);
      if (k == 0) {
        ASSERT_GE(area, kDefaultMinRingAreaM2) << "outer ring must be counter-clockwise";
      } else {
        ASSERT_LE(area, -kDefaultMinRingAreaM2) << "holes must be clockwise";
      }
    }
    ASSERT_GT(b.height_m, b.min_height_m);
    ASSERT_GE(b.min_height_m, 0.0);
    ASSERT_LE(b.height_m, kMaxPlausibleHeightM);
    if (b.is_part) {
      ASSERT_FALSE(b.has_parts);
    }
  }
}

TEST(OsmImportTest, MixedFixtureImportsGoodAndReportsBroken) {
  TempDir dir;
  const std::string path = dir.Write("mixed.osm", MixedFixture());
  StatusOr<ImportResult> r = ImportOsmFile(path, ImportOptions{});
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  const ImportReport& rep = r->report;
  ExpectWellFormed(*r);

  EXPECT_EQ(rep.building_ways, 6);  // 100, 102..105, 111; 106 says building=no
  EXPECT_EQ(rep.building_ways_with_height, 2);
  EXPECT_EQ(rep.building_ways_unclosed, 1);
  EXPECT_EQ(rep.part_ways, 1);
  EXPECT_EQ(rep.building_relations, 5);
  EXPECT_EQ(rep.multipolygon_relations, 4);

  // Way 100, part 101, relation 200's two outers, relation 204 (not also way 111).
  EXPECT_EQ(rep.imported_buildings, 5);
  EXPECT_EQ(rep.imported_parts, 1);
  EXPECT_EQ(rep.outlines_with_parts, 1);
  EXPECT_EQ(rep.skipped_count(SkipReason::kUnclosedWay), 1);
  EXPECT_EQ(rep.skipped_count(SkipReason::kMissingNodes), 1);
  EXPECT_EQ(rep.skipped_count(SkipReason::kSelfIntersection), 1);
  EXPECT_EQ(rep.skipped_count(SkipReason::kZeroArea), 1);
  EXPECT_EQ(rep.skipped_count(SkipReason::kUnsupportedRelationType), 1);
  EXPECT_EQ(rep.skipped_count(SkipReason::kIncompleteRelation), 1);
  EXPECT_EQ(rep.skipped_count(SkipReason::kAssemblyFailed), 1);
  EXPECT_EQ(rep.skipped_count(SkipReason::kDuplicateOfRelation), 1);
  EXPECT_EQ(rep.skipped_total(), 8);
  EXPECT_TRUE(HasExample(rep, SkipReason::kUnclosedWay, 102));
  EXPECT_TRUE(HasExample(rep, SkipReason::kMissingNodes, 103));
  EXPECT_TRUE(HasExample(rep, SkipReason::kSelfIntersection, 104));
  EXPECT_TRUE(HasExample(rep, SkipReason::kZeroArea, 105));
  EXPECT_TRUE(HasExample(rep, SkipReason::kUnsupportedRelationType, 201));
  EXPECT_TRUE(HasExample(rep, SkipReason::kIncompleteRelation, 202));
  EXPECT_TRUE(HasExample(rep, SkipReason::kAssemblyFailed, 203));
  EXPECT_TRUE(HasExample(rep, SkipReason::kDuplicateOfRelation, 111));
  EXPECT_EQ(rep.height_source_count(HeightSource::kHeightTag), 3);
  EXPECT_EQ(rep.height_source_count(HeightSource::kLevels), 2);
  EXPECT_EQ(rep.with_min_height, 1);

  const Building* outline = FindBuilding(*r, BuildingOrigin::kOsmWay, 100);
  ASSERT_NE(outline, nullptr);
  EXPECT_NEAR(outline->height_m, 40 * 0.3048, 1e-9);
  EXPECT_EQ(outline->height_source, HeightSource::kHeightTag);
  EXPECT_TRUE(outline->has_parts);
  EXPECT_FALSE(outline->is_part);
  EXPECT_EQ(outline->rings[0].size(), 4u) << "closing vertex is not repeated";

  const Building* part = FindBuilding(*r, BuildingOrigin::kOsmWay, 101);
  ASSERT_NE(part, nullptr);
  EXPECT_TRUE(part->is_part);
  EXPECT_DOUBLE_EQ(part->height_m, 30.0);
  EXPECT_DOUBLE_EQ(part->min_height_m, 10.0);

  // The multi-outer relation: two Buildings sharing the relation id; the hole stays with the
  // outer ring that contains it.
  const Building* mp_a = FindBuilding(*r, BuildingOrigin::kOsmRelation, 200, 0);
  const Building* mp_b = FindBuilding(*r, BuildingOrigin::kOsmRelation, 200, 1);
  ASSERT_NE(mp_a, nullptr);
  ASSERT_NE(mp_b, nullptr);
  EXPECT_EQ(FindBuilding(*r, BuildingOrigin::kOsmRelation, 200, 2), nullptr);
  EXPECT_EQ(mp_a->rings.size() + mp_b->rings.size(), 3u);
  const Building* with_hole = mp_a->rings.size() == 2 ? mp_a : mp_b;
  ASSERT_EQ(with_hole->rings.size(), 2u);
  EXPECT_NEAR(SignedRingAreaM2(with_hole->rings[0]), 900.0, 1.0);
  EXPECT_NEAR(SignedRingAreaM2(with_hole->rings[1]), -100.0, 0.5);
  EXPECT_DOUBLE_EQ(mp_a->height_m, 12.0);
  EXPECT_EQ(mp_a->height_source, HeightSource::kLevels);

  EXPECT_EQ(FindBuilding(*r, BuildingOrigin::kOsmWay, 111), nullptr);
  const Building* kept = FindBuilding(*r, BuildingOrigin::kOsmRelation, 204);
  ASSERT_NE(kept, nullptr);
  EXPECT_EQ(kept->rings.size(), 2u);

  EXPECT_FALSE(r->bounds.empty());
  EXPECT_NE(rep.Summary().find("self-intersection"), std::string::npos);
}

TEST(OsmImportTest, OptionsChangeHeightsAndParts) {
  TempDir dir;
  const std::string path = dir.Write("mixed.osm", MixedFixture());
  ImportOptions options;
  options.floor_height_m = 2.5;
  options.import_parts = false;
  options.max_examples = 2;
  StatusOr<ImportResult> r = ImportOsmFile(path, options);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->report.imported_parts, 0);
  EXPECT_EQ(r->report.imported_buildings, 4);
  EXPECT_EQ(r->report.examples.size(), 2u);
  const Building* mp = FindBuilding(*r, BuildingOrigin::kOsmRelation, 200);
  ASSERT_NE(mp, nullptr);
  EXPECT_DOUBLE_EQ(mp->height_m, 10.0);
}

TEST(OsmImportTest, RejectsInvalidOptions) {
  TempDir dir;
  const std::string path = dir.Write("mixed.osm", MixedFixture());
  ImportOptions options;
  options.floor_height_m = -1.0;
  std::string error;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_NE(error.find("floor_height_m"), std::string::npos);
  StatusOr<ImportResult> r = ImportOsmFile(path, options);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  options = ImportOptions{};
  options.default_height_m = std::nan("");
  EXPECT_FALSE(options.IsValid(nullptr));
  EXPECT_TRUE(ImportOptions{}.IsValid(nullptr));
}

TEST(OsmImportTest, ReadsGzipCompressedXml) {
  TempDir dir;
  const std::string text = MixedFixture();
  const std::string path = dir.Path("mixed.osm.gz");
  gzFile gz = gzopen(path.c_str(), "wb");
  ASSERT_NE(gz, nullptr);
  ASSERT_EQ(gzwrite(gz, text.data(), static_cast<unsigned>(text.size())),
            static_cast<int>(text.size()));
  gzclose(gz);
  StatusOr<ImportResult> r = ImportOsmFile(path, ImportOptions{});
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->report.imported_buildings, 5);
}

TEST(OsmImportTest, MalformedFilesGiveClearErrors) {
  TempDir dir;
  const std::string good = MixedFixture();
  struct Case {
    std::string name;
    std::string content;
    StatusCode code;
    std::string message_part;
  };
  std::string garbage;
  for (int i = 0; i < 4096; ++i) garbage.push_back(static_cast<char>((i * 7919 + 13) % 251));
  const std::vector<Case> cases = {
      {"empty.osm", "", StatusCode::kInvalidArgument, "empty"},
      {"garbage.osm", garbage, StatusCode::kInvalidArgument, "not an OSM file"},
      {"garbage.osm.pbf", garbage, StatusCode::kInvalidArgument, "not an OSM file"},
      {"text.txt", "hello, world\n", StatusCode::kInvalidArgument, "not an OSM file"},
      {"truncated.osm", good.substr(0, good.size() / 2), StatusCode::kDataLoss, "XML"},
      {"html.osm", "<html><body>not osm</body></html>", StatusCode::kDataLoss, "XML"},
      {"bad.osm.gz", "\x1f\x8b garbage that is no gzip stream", StatusCode::kDataLoss, ""},
  };
  for (const Case& c : cases) {
    const std::string path = dir.Write(c.name, c.content);
    StatusOr<ImportResult> r = ImportOsmFile(path, ImportOptions{});
    ASSERT_FALSE(r.ok()) << c.name << " imported";
    std::printf("%-16s -> %s\n", c.name.c_str(), r.status().ToString().c_str());
    EXPECT_EQ(r.status().code(), c.code) << c.name << ": " << r.status().ToString();
    EXPECT_NE(r.status().message().find(c.message_part), std::string::npos)
        << c.name << ": " << r.status().ToString();
    EXPECT_NE(r.status().message().find(c.name), std::string::npos)
        << "the message names the file: " << r.status().ToString();
  }

  StatusOr<ImportResult> missing = ImportOsmFile(dir.Path("nope.osm.pbf"), ImportOptions{});
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("nope.osm.pbf"), std::string::npos);

  StatusOr<ImportResult> directory = ImportOsmFile(dir.Path(""), ImportOptions{});
  ASSERT_FALSE(directory.ok());
  EXPECT_EQ(directory.status().code(), StatusCode::kInvalidArgument);
}

TEST(OsmImportTest, UnsortedFileIsRefusedWithAHint) {
  TempDir dir;
  const std::string text =
      "<?xml version='1.0' encoding='UTF-8'?>\n<osm version=\"0.6\">\n"
      "  <way id=\"1\"><nd ref=\"1\"/><nd ref=\"2\"/><nd ref=\"3\"/><nd ref=\"1\"/>"
      "<tag k=\"building\" v=\"yes\"/></way>\n"
      "  <node id=\"1\" lat=\"49.41\" lon=\"8.70\"/>\n"
      "  <node id=\"2\" lat=\"49.41\" lon=\"8.701\"/>\n"
      "  <node id=\"3\" lat=\"49.411\" lon=\"8.701\"/>\n"
      "</osm>\n";
  StatusOr<ImportResult> r = ImportOsmFile(dir.Write("unsorted.osm", text), ImportOptions{});
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(r.status().message().find("osmium sort"), std::string::npos);
}

TEST(OsmImportTest, NegativeIdsFromEditorsWork) {
  TempDir dir;
  const std::string text =
      "<?xml version='1.0' encoding='UTF-8'?>\n<osm version=\"0.6\">\n"
      "  <node id=\"-3\" lat=\"49.411\" lon=\"8.701\"/>\n"
      "  <node id=\"-2\" lat=\"49.41\" lon=\"8.701\"/>\n"
      "  <node id=\"-1\" lat=\"49.41\" lon=\"8.70\"/>\n"
      "  <way id=\"-1\"><nd ref=\"-1\"/><nd ref=\"-2\"/><nd ref=\"-3\"/><nd ref=\"-1\"/>"
      "<tag k=\"building\" v=\"yes\"/></way>\n"
      "</osm>\n";
  StatusOr<ImportResult> r = ImportOsmFile(dir.Write("josm.osm", text), ImportOptions{});
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_EQ(r->buildings.size(), 1u);
  EXPECT_EQ(r->buildings[0].source_id, -1);
}

// ---- The shared real extracts: counts as ../shared/data/osm/README.md states them ----------

struct SharedFileExpectation {
  const char* file;
  // Stated in the README (pyosmium counts of the raw input).
  int64_t building_ways;
  int64_t with_height;
  int64_t with_levels;
  int64_t unclosed;
  int64_t part_ways;
  int64_t part_ways_with_height;
  int64_t building_relations;
  int64_t building_relations_with_height;
  LatLonBox building_node_bbox;
  // Measured by this importer and explained in the comments below (regression values).
  int64_t imported;
  int64_t parts;
  int64_t outlines_with_parts;
  std::array<int64_t, kNumHeightSources> height_sources;
  int64_t with_min_height;
  std::map<SkipReason, int64_t> skipped;
};

LatLonBox Box(double min_lon, double min_lat, double max_lon, double max_lat) {
  return LatLonBox{min_lat, min_lon, max_lat, max_lon};
}

// Where the measured numbers come from (checked against the data with osmium-tool):
// * nyc-lower-east-side: 45 ways clipped at the border (unclosed); 32 closed ways whose nodes
//   collapse to 1-2 distinct positions (e.g. way 142 = [648, 648]); 4 self-intersecting and 1
//   sub-0.5 m^2 way; relation 29's only outer is such a collapsed way (assembly fails).
//   19 ways carry both building=* and building:part=*, imported once, as parts.
// * manhattan-corridor: clean. Relation 3365139 (The Jane) is a multipolygon tagged both
//   building and building:part, so parts = 45 ways + 1 relation; 2 ways are both.
// * heidelberg-old-town: relation 1391916 misses inner way 96655646 (the README's one
//   incomplete building relation); relation 2513418 is type=building (a grouping relation of
//   missing indoor-level relations), so 4 multipolygons import.
// * monaco: 25 clipped ways, 19 collapsed, 27 below 0.5 m^2, 2 self-intersecting.
const SharedFileExpectation kSharedFiles[] = {
    {"nyc-lower-east-side.osm.pbf",
     1368,
     1349,
     54,
     45,
     134,
     132,
     15,
     15,
     Box(-73.9947996, 40.7165017, -73.9831006, 40.7243983),
     1415,
     131,
     13,
     {1395, 0, 2, 18},
     62,
     {{SkipReason::kUnclosedWay, 45},
      {SkipReason::kTooFewVertices, 32},
      {SkipReason::kZeroArea, 1},
      {SkipReason::kSelfIntersection, 4},
      {SkipReason::kAssemblyFailed, 1}}},
    {"manhattan-corridor.osm.pbf",
     1520,
     1509,
     58,
     0,
     45,
     45,
     5,
     5,
     Box(-74.011236, 40.7326491, -73.9985975, 40.7564614),
     1568,
     46,
     9,
     {1557, 0, 0, 11},
     3,
     {}},
    {"heidelberg-old-town.osm.pbf",
     1366,
     8,
     185,
     0,
     0,
     0,
     6,
     0,
     Box(8.6969756, 49.4070507, 8.7137486, 49.4132195),
     1370,
     0,
     0,
     {8, 0, 185, 1177},
     0,
     {{SkipReason::kIncompleteRelation, 1}, {SkipReason::kUnsupportedRelationType, 1}}},
    {"monaco.osm.pbf",
     23370,
     0,
     1,
     25,
     0,
     0,
     3,
     0,
     Box(7.3490007, 43.7153942, 7.490996, 43.77),
     23300,
     0,
     0,
     {0, 0, 1, 23299},
     0,
     {{SkipReason::kUnclosedWay, 25},
      {SkipReason::kTooFewVertices, 19},
      {SkipReason::kZeroArea, 27},
      {SkipReason::kSelfIntersection, 2}}},
};

class SharedOsmFileTest : public ::testing::TestWithParam<SharedFileExpectation> {};

TEST_P(SharedOsmFileTest, CountsMatchTheReadme) {
  const SharedFileExpectation& e = GetParam();
  const std::string path = SharedOsm(e.file);
  if (!fs::exists(path)) GTEST_SKIP() << "shared data absent: " << path;
  std::vector<ImportProgress> progress;
  StatusOr<ImportResult> r =
      ImportOsmFile(path, ImportOptions{}, [&](const ImportProgress& p) { progress.push_back(p); });
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  const ImportReport& rep = r->report;
  std::printf("%s: %lld buildings in %.3f s\n", e.file,
              static_cast<long long>(rep.imported_buildings), rep.seconds);
  RecordProperty("import_seconds", std::to_string(rep.seconds));

  EXPECT_EQ(rep.building_ways, e.building_ways);
  EXPECT_EQ(rep.building_ways_with_height, e.with_height);
  EXPECT_EQ(rep.building_ways_with_levels, e.with_levels);
  EXPECT_EQ(rep.building_ways_unclosed, e.unclosed);
  EXPECT_EQ(rep.part_ways, e.part_ways);
  EXPECT_EQ(rep.part_ways_with_height, e.part_ways_with_height);
  EXPECT_EQ(rep.building_relations, e.building_relations);
  EXPECT_EQ(rep.building_relations_with_height, e.building_relations_with_height);

  EXPECT_EQ(rep.imported_buildings, e.imported);
  EXPECT_EQ(static_cast<int64_t>(r->buildings.size()), e.imported);
  EXPECT_EQ(rep.imported_parts, e.parts);
  EXPECT_EQ(rep.outlines_with_parts, e.outlines_with_parts);
  EXPECT_EQ(rep.height_sources, e.height_sources);
  EXPECT_EQ(rep.with_min_height, e.with_min_height);
  for (int i = 0; i < kNumSkipReasons; ++i) {
    const auto reason = static_cast<SkipReason>(i);
    const auto it = e.skipped.find(reason);
    EXPECT_EQ(rep.skipped_count(reason), it == e.skipped.end() ? 0 : it->second)
        << SkipReasonName(reason);
  }
  EXPECT_EQ(rep.holes_dropped, 0);
  EXPECT_LE(rep.examples.size(), 20u);
  ExpectWellFormed(*r);

  // Everything imported lies within the README's bbox of building nodes.
  const LatLonBox& want = e.building_node_bbox;
  EXPECT_GE(r->bounds.min_lat, want.min_lat - 1e-7);
  EXPECT_GE(r->bounds.min_lon, want.min_lon - 1e-7);
  EXPECT_LE(r->bounds.max_lat, want.max_lat + 1e-7);
  EXPECT_LE(r->bounds.max_lon, want.max_lon + 1e-7);

  // Progress: non-decreasing, every phase seen, ends at 1.
  ASSERT_FALSE(progress.empty());
  for (size_t i = 1; i < progress.size(); ++i) {
    EXPECT_GE(progress[i].fraction, progress[i - 1].fraction);
  }
  EXPECT_DOUBLE_EQ(progress.back().fraction, 1.0);
  EXPECT_EQ(progress.back().phase, ImportPhase::kFinish);
  EXPECT_EQ(progress.front().bytes_total, static_cast<int64_t>(fs::file_size(path)));
  EXPECT_TRUE(std::any_of(progress.begin(), progress.end(), [](const ImportProgress& p) {
    return p.phase == ImportPhase::kReadData;
  }));
}

std::string FileParamName(const ::testing::TestParamInfo<SharedFileExpectation>& info) {
  std::string name = info.param.file;
  name = name.substr(0, name.find('.'));
  std::replace(name.begin(), name.end(), '-', '_');
  return name;
}

INSTANTIATE_TEST_SUITE_P(SharedData, SharedOsmFileTest, ::testing::ValuesIn(kSharedFiles),
                         FileParamName);

TEST(SharedOsmFileTest, HeidelbergMultipolygonsKeepRelationIdsAndHoles) {
  const std::string path = SharedOsm("heidelberg-old-town.osm.pbf");
  if (!fs::exists(path)) GTEST_SKIP() << "shared data absent: " << path;
  StatusOr<ImportResult> r = ImportOsmFile(path, ImportOptions{});
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  const auto relations = std::count_if(r->buildings.begin(), r->buildings.end(), [](auto& b) {
    return b.origin == BuildingOrigin::kOsmRelation;
  });
  EXPECT_EQ(relations, 4);
  const Building* rathaus = FindBuilding(*r, BuildingOrigin::kOsmRelation, 1346140);
  ASSERT_NE(rathaus, nullptr);
  EXPECT_EQ(rathaus->rings.size(), 3u);  // one outer, two courtyards
  const Building* library = FindBuilding(*r, BuildingOrigin::kOsmRelation, 162528);
  ASSERT_NE(library, nullptr);
  EXPECT_EQ(library->rings.size(), 2u);
  EXPECT_TRUE(HasExample(r->report, SkipReason::kIncompleteRelation, 1391916));
  EXPECT_TRUE(HasExample(r->report, SkipReason::kUnsupportedRelationType, 2513418));
  EXPECT_EQ(FindBuilding(*r, BuildingOrigin::kOsmRelation, 1391916), nullptr);
}

TEST(SharedOsmFileTest, TruncatedPbfIsDataLoss) {
  const std::string path = SharedOsm("heidelberg-old-town.osm.pbf");
  if (!fs::exists(path)) GTEST_SKIP() << "shared data absent: " << path;
  std::ifstream in(path, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  TempDir dir;
  const std::string truncated = dir.Write("truncated.osm.pbf", bytes.substr(0, bytes.size() / 2));
  StatusOr<ImportResult> r = ImportOsmFile(truncated, ImportOptions{});
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kDataLoss) << r.status().ToString();

  // The same bytes under a misleading name still read: the content decides.
  const std::string renamed = dir.Write("actually-pbf.osm", bytes);
  StatusOr<ImportResult> ok = ImportOsmFile(renamed, ImportOptions{});
  ASSERT_TRUE(ok.ok()) << ok.status().ToString();
  EXPECT_EQ(ok->report.imported_buildings, 1370);
}

}  // namespace
}  // namespace citypose
