#include "proto/geojson_buildings.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>

#include "core/map/osm_import.h"
#include "proto/map_file.h"
#include "core/base/temp_dir.h"

namespace citypose {
namespace {

namespace fs = std::filesystem;

// A per-test scratch directory, removed afterwards.
class TempDir : public testing::TempDir {
 public:
  TempDir() : testing::TempDir("citypose_geojson") {}
};

// "[lon, lat]" of a point given in metres about a Berlin origin.
std::string Pos(double east_m, double north_m) {
  constexpr double kLat0 = 52.52;
  constexpr double kLon0 = 13.40;
  constexpr double kMetresPerDegree = 6378137.0 * std::numbers::pi / 180.0;
  const double lat = kLat0 + north_m / kMetresPerDegree;
  const double lon =
      kLon0 + east_m / (kMetresPerDegree * std::cos(kLat0 * std::numbers::pi / 180.0));
  char buf[96];
  std::snprintf(buf, sizeof(buf), "[%.8f, %.8f]", lon, lat);
  return buf;
}

// "[[lon, lat], ...]" of points given in metres, as written (closing point included if given).
std::string RingText(std::initializer_list<std::pair<double, double>> points) {
  std::string s = "[";
  for (const auto& [x, y] : points) {
    if (s.size() > 1) s.append(",");
    s.append(Pos(x, y));
  }
  return s.append("]");
}

// A closed square ring (clockwise on purpose: the importer must orient it).
std::string Square(double x, double y, double size) {
  return RingText({{x, y}, {x, y + size}, {x + size, y + size}, {x + size, y}, {x, y}});
}

// Built with append() only: GCC 12 warns falsely (-Wrestrict) on "literal" + std::string.
std::string Feature(const std::string& geometry, const std::string& properties,
                    const std::string& id = "") {
  std::string s = "{\"type\":\"Feature\",";
  if (!id.empty()) s.append("\"id\":").append(id).append(",");
  s.append("\"geometry\":").append(geometry).append(",\"properties\":").append(properties);
  return s.append("}");
}

std::string Polygon(const std::string& rings) {
  std::string s = "{\"type\":\"Polygon\",\"coordinates\":[";
  return s.append(rings).append("]}");
}

std::string Collection(const std::vector<std::string>& features) {
  std::string s = "{\"type\":\"FeatureCollection\",\"features\":[";
  for (size_t i = 0; i < features.size(); ++i) {
    if (i > 0) s.append(",");
    s.append(features[i]);
  }
  return s.append("]}");
}

const Building* Find(const ImportResult& r, int64_t id, size_t nth = 0) {
  for (const Building& b : r.buildings) {
    if (b.source_id == id && nth-- == 0) return &b;
  }
  return nullptr;
}

std::string MixedCollection() {
  const std::string bowtie = RingText({{300, 0}, {310, 10}, {310, 0}, {300, 10}, {300, 0}});
  return Collection({
      // 0: plain polygon, numeric height.
      Feature(Polygon(Square(0, 0, 20)), R"({"building":"yes","height":12.5})"),
      // 1: string height with units, explicit integer id.
      Feature(Polygon(Square(40, 0, 10)), R"({"height":"40 ft"})", "777"),
      // 2: MultiPolygon, levels: two Buildings with the same id.
      Feature(std::string("{\"type\":\"MultiPolygon\",\"coordinates\":[[")
                  .append(Square(60, 0, 10))
                  .append("],[")
                  .append(Square(80, 0, 10))
                  .append("]]}"),
              R"({"building:levels":"4","roof:levels":1})"),
      // 3: polygon with a courtyard.
      Feature(Polygon(Square(100, 0, 30).append(",").append(Square(110, 10, 10))),
              R"({"building:height":"18,5","min_height":"3"})"),
      // 4: a part inside feature 0 (has_parts).
      Feature(Polygon(Square(5, 5, 5)), R"({"building:part":"yes","height":20})"),
      // 5: no height at all: default.
      Feature(Polygon(Square(200, 0, 10)), "{}"),
      // 6..: broken ones, each skipped with a reason.
      Feature(Polygon(bowtie), "{}"),
      Feature(R"({"type":"Point","coordinates":[13.4,52.52]})", "{}"),
      Feature("null", "{}"),
      Feature(R"({"type":"Polygon","coordinates":[[["a","b"]]]})", "{}"),
      Feature(R"({"type":"Polygon"})", "{}"),
      Feature(Polygon(RingText({{400, 0}, {401, 0}, {400, 0}})), "{}"),
      Feature(Polygon(RingText({{500, 0}, {505, 0}, {510, 0}, {500, 0}})), "{}"),
      Feature(R"({"type":"Polygon","coordinates":[[[13.4,95],[13.5,95],[13.5,96],[13.4,95]]]})",
              "{}"),
      "42",
  });
}

TEST(GeoJsonBuildingsTest, ImportsPolygonsAndMultiPolygonsWithOsmHeightRules) {
  StatusOr<ImportResult> r = ImportGeoJsonBuildings(MixedCollection(), ImportOptions{});
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  const ImportReport& rep = r->report;
  EXPECT_EQ(rep.geojson_features, 15);
  EXPECT_EQ(rep.imported_buildings, 7);
  EXPECT_EQ(rep.imported_parts, 1);
  EXPECT_EQ(rep.outlines_with_parts, 1);
  EXPECT_EQ(rep.skipped_count(SkipReason::kSelfIntersection), 1);
  EXPECT_EQ(rep.skipped_count(SkipReason::kUnsupportedGeometry), 2);  // Point, null
  EXPECT_EQ(rep.skipped_count(SkipReason::kMalformedFeature), 3);     // bad coords, none, "42"
  EXPECT_EQ(rep.skipped_count(SkipReason::kTooFewVertices), 1);
  EXPECT_EQ(rep.skipped_count(SkipReason::kZeroArea), 1);
  EXPECT_EQ(rep.skipped_count(SkipReason::kInvalidCoordinate), 1);
  EXPECT_EQ(rep.height_source_count(HeightSource::kHeightTag), 3);
  EXPECT_EQ(rep.height_source_count(HeightSource::kBuildingHeightTag), 1);
  EXPECT_EQ(rep.height_source_count(HeightSource::kLevels), 2);
  EXPECT_EQ(rep.height_source_count(HeightSource::kDefault), 1);

  for (size_t i = 0; i < r->buildings.size(); ++i) {
    const Building& b = r->buildings[i];
    EXPECT_EQ(b.index, i);
    EXPECT_EQ(b.origin, BuildingOrigin::kGeoJson);
    EXPECT_GT(SignedRingAreaM2(b.rings[0]), 0.0) << "outer rings come out counter-clockwise";
    for (size_t k = 1; k < b.rings.size(); ++k) EXPECT_LT(SignedRingAreaM2(b.rings[k]), 0.0);
  }
  const Building* plain = Find(*r, 0);
  ASSERT_NE(plain, nullptr);
  EXPECT_DOUBLE_EQ(plain->height_m, 12.5);
  EXPECT_TRUE(plain->has_parts);
  EXPECT_EQ(plain->rings[0].size(), 4u);
  EXPECT_NEAR(SignedRingAreaM2(plain->rings[0]), 400.0, 0.5);

  const Building* feet = Find(*r, 777);
  ASSERT_NE(feet, nullptr);
  EXPECT_NEAR(feet->height_m, 12.192, 1e-9);

  ASSERT_NE(Find(*r, 2, 1), nullptr);
  EXPECT_EQ(Find(*r, 2, 2), nullptr);
  EXPECT_DOUBLE_EQ(Find(*r, 2)->height_m, 15.0);

  const Building* courtyard = Find(*r, 3);
  ASSERT_NE(courtyard, nullptr);
  EXPECT_EQ(courtyard->rings.size(), 2u);
  EXPECT_DOUBLE_EQ(courtyard->height_m, 18.5);
  EXPECT_DOUBLE_EQ(courtyard->min_height_m, 3.0);
  EXPECT_EQ(courtyard->height_source, HeightSource::kBuildingHeightTag);

  EXPECT_TRUE(Find(*r, 4)->is_part);
  EXPECT_DOUBLE_EQ(Find(*r, 5)->height_m, kDefaultBuildingHeightM);
}

TEST(GeoJsonBuildingsTest, ReadsTheServersOwnBuildingsAnswer) {
  // A feature as GET /v1/buildings writes it (server/service.cc BuildingFeature).
  const std::string answer = R"({"type": "FeatureCollection", "features": [
    {"type": "Feature", "id": 175, "properties": {"heightM": 24.0, "minHeightM": 3.5,
      "heightSource": "levels", "part": false, "hasParts": false, "osmType": "way"},
     "geometry": {"type": "Polygon", "coordinates": [[[8.0, 47.0], [8.0003, 47.0],
       [8.0003, 47.0002], [8.0, 47.0002], [8.0, 47.0]]]}},
    {"type": "Feature", "id": 176, "properties": {"heightM": 9.0, "minHeightM": 0.0,
      "part": true},
     "geometry": {"type": "Polygon", "coordinates": [[[8.001, 47.0], [8.0013, 47.0],
       [8.0013, 47.0002], [8.001, 47.0002], [8.001, 47.0]]]}}]})";
  StatusOr<ImportResult> r = ImportGeoJsonBuildings(answer, ImportOptions{});
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_NE(Find(*r, 175), nullptr);
  EXPECT_DOUBLE_EQ(Find(*r, 175)->height_m, 24.0);
  EXPECT_DOUBLE_EQ(Find(*r, 175)->min_height_m, 3.5);
  EXPECT_FALSE(Find(*r, 175)->is_part);
  ASSERT_NE(Find(*r, 176), nullptr);
  EXPECT_TRUE(Find(*r, 176)->is_part);
  EXPECT_DOUBLE_EQ(Find(*r, 176)->height_m, 9.0);
}

TEST(GeoJsonBuildingsTest, AcceptsASingleFeatureOrBareGeometry) {
  StatusOr<ImportResult> one = ImportGeoJsonBuildings(
      Feature(Polygon(Square(0, 0, 10)), R"({"height":"7"})", "\"12\""), ImportOptions{});
  ASSERT_TRUE(one.ok()) << one.status().ToString();
  ASSERT_EQ(one->buildings.size(), 1u);
  EXPECT_EQ(one->buildings[0].source_id, 12);  // numeric string id
  EXPECT_DOUBLE_EQ(one->buildings[0].height_m, 7.0);

  StatusOr<ImportResult> bare = ImportGeoJsonBuildings(Polygon(Square(0, 0, 10)), ImportOptions{});
  ASSERT_TRUE(bare.ok()) << bare.status().ToString();
  EXPECT_EQ(bare->buildings.size(), 1u);

  StatusOr<ImportResult> empty = ImportGeoJsonBuildings(Collection({}), ImportOptions{});
  ASSERT_TRUE(empty.ok());
  EXPECT_TRUE(empty->buildings.empty());
}

TEST(GeoJsonBuildingsTest, BadDocumentsGiveClearErrors) {
  struct Case {
    const char* text;
    const char* message_part;
  };
  const Case cases[] = {
      {"", "not valid JSON"},
      {"{\"type\": \"FeatureCollection\", \"features\": [", "not valid JSON"},
      {"\x89PNG garbage", "not valid JSON"},
      {"[1, 2, 3]", "FeatureCollection"},
      {R"({"type":"FeatureCollection"})", "features"},
      {R"({"type":"FeatureCollection","features":{}})", "features"},
      {R"({"type":"Point","coordinates":[1,2]})", "Point"},
      {R"({"features":[]})", "no \"type\""},
  };
  for (const Case& c : cases) {
    StatusOr<ImportResult> r = ImportGeoJsonBuildings(c.text, ImportOptions{});
    ASSERT_FALSE(r.ok()) << c.text;
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument) << c.text;
    EXPECT_NE(r.status().message().find(c.message_part), std::string::npos)
        << c.text << " -> " << r.status().ToString();
  }
  ImportOptions bad;
  bad.default_height_m = 0;
  StatusOr<ImportResult> r = ImportGeoJsonBuildings(Collection({}), bad);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
}

TEST(GeoJsonBuildingsTest, FileVariantAndErrors) {
  TempDir dir;
  const std::string path = dir.Write("city.geojson", MixedCollection());
  int calls = 0;
  StatusOr<ImportResult> r =
      ImportGeoJsonBuildingsFile(path, ImportOptions{}, [&](const ImportProgress&) { ++calls; });
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->report.imported_buildings, 7);
  EXPECT_GE(calls, 2);

  StatusOr<ImportResult> missing = ImportGeoJsonBuildingsFile(dir.Path("no.geojson"), {});
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);

  StatusOr<ImportResult> empty = ImportGeoJsonBuildingsFile(dir.Write("e.geojson", ""), {});
  ASSERT_FALSE(empty.ok());
  EXPECT_EQ(empty.status().code(), StatusCode::kInvalidArgument);

  StatusOr<ImportResult> bad = ImportGeoJsonBuildingsFile(dir.Write("b.geojson", "{oops"), {});
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("b.geojson"), std::string::npos);
}

TEST(MapFileTest, PicksTheImporterByExtensionThenContent) {
  TempDir dir;
  const std::string geojson = Collection({Feature(Polygon(Square(0, 0, 10)), "{}")});
  const std::string osm =
      "<?xml version='1.0'?>\n<osm version=\"0.6\">\n"
      "  <node id=\"1\" lat=\"52.52\" lon=\"13.40\"/>\n"
      "  <node id=\"2\" lat=\"52.52\" lon=\"13.4002\"/>\n"
      "  <node id=\"3\" lat=\"52.5202\" lon=\"13.4002\"/>\n"
      "  <way id=\"9\"><nd ref=\"1\"/><nd ref=\"2\"/><nd ref=\"3\"/><nd ref=\"1\"/>"
      "<tag k=\"building\" v=\"yes\"/></way>\n</osm>\n";
  struct Case {
    std::string name;
    std::string content;
    MapFileFormat format;
    BuildingOrigin origin;
  };
  const Case cases[] = {
      {"a.geojson", geojson, MapFileFormat::kGeoJson, BuildingOrigin::kGeoJson},
      {"a.json", geojson, MapFileFormat::kGeoJson, BuildingOrigin::kGeoJson},
      {"a.osm", osm, MapFileFormat::kOsm, BuildingOrigin::kOsmWay},
      {"no-extension", std::string("\n  ").append(geojson), MapFileFormat::kGeoJson,
       BuildingOrigin::kGeoJson},
      {"map.data", osm, MapFileFormat::kOsm, BuildingOrigin::kOsmWay},
  };
  for (const Case& c : cases) {
    const std::string path = dir.Write(c.name, c.content);
    StatusOr<MapFileFormat> format = DetectMapFileFormat(path);
    ASSERT_TRUE(format.ok()) << c.name;
    EXPECT_EQ(*format, c.format) << c.name;
    StatusOr<ImportResult> r = ImportMapFile(path, ImportOptions{});
    ASSERT_TRUE(r.ok()) << c.name << ": " << r.status().ToString();
    ASSERT_EQ(r->buildings.size(), 1u) << c.name;
    EXPECT_EQ(r->buildings[0].origin, c.origin) << c.name;
  }
  StatusOr<ImportResult> missing = ImportMapFile(dir.Path("gone.osm.pbf"), ImportOptions{});
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  StatusOr<ImportResult> junk = ImportMapFile(dir.Write("junk.bin", "\x01\x02\x03"), {});
  ASSERT_FALSE(junk.ok());
  EXPECT_EQ(junk.status().code(), StatusCode::kInvalidArgument) << junk.status().ToString();
}

TEST(MapFileTest, ReadsTheSharedMonacoExtract) {
  const std::string path = std::string(CITYPOSE_SHARED_DATA_DIR) + "/osm/monaco.osm.pbf";
  if (!fs::exists(path)) GTEST_SKIP() << "shared data absent: " << path;
  StatusOr<ImportResult> r = ImportMapFile(path, ImportOptions{});
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->report.imported_buildings, 23300);
}

}  // namespace
}  // namespace citypose
