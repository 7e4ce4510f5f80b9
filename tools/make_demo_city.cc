// citypose-make-demo-city: writes the small synthetic city that ships with the repository
// (data/demo-city.osm) so the service runs on a fresh machine without ../shared.
//
// The city is a rotated street grid of perimeter blocks: buildings of varied width, depth and
// height along every block edge, some courtyard buildings (multipolygon relations with a hole),
// a few towers modelled as building:part on a podium, a park with trees, and every height
// tagging style the importer understands (height in m and ft, building:levels, none). It is
// deterministic for a given seed, and written as plain OSM XML that any OSM tool reads.

#include <algorithm>
#include <boost/program_options.hpp>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "core/geo/local_frame.h"
#include "core/base/command_line.h"

namespace po = boost::program_options;

namespace citypose {
namespace {

struct Options {
  double origin_lat = 47.0;
  double origin_lon = 8.0;
  int blocks_x = 6;
  int blocks_y = 6;
  double block_size_m = 84.0;
  double street_width_m = 20.0;
  double grid_rotation_deg = 17.0;  // façades not aligned with north: yaw must be estimated
  unsigned seed = 2015;
};

struct Xy {
  double x;
  double y;
};

class OsmWriter {
 public:
  explicit OsmWriter(const Options& options)
      : options_(options), frame_(options.origin_lat, options.origin_lon) {}

  // Adds a node at local grid coordinates (metres, before rotation) and returns its id.
  long Node(Xy p, const std::vector<std::pair<std::string, std::string>>& tags = {}) {
    const double t = options_.grid_rotation_deg * std::numbers::pi / 180.0;
    const Eigen::Vector3d enu(p.x * std::cos(t) - p.y * std::sin(t),
                              p.x * std::sin(t) + p.y * std::cos(t), 0.0);
    const Wgs84Point w = frame_.Wgs84FromEnu(enu);
    const long id = next_node_id_++;
    char buf[160];
    std::snprintf(buf, sizeof(buf), "  <node id=\"%ld\" version=\"1\" lat=\"%.8f\" lon=\"%.8f\"",
                  id, w.lat, w.lon);
    nodes_ << buf;
    WriteTags(nodes_, tags, "node");
    return id;
  }

  // A closed way through the given points (counter-clockwise in grid coordinates).
  long ClosedWay(const std::vector<Xy>& ring,
                 const std::vector<std::pair<std::string, std::string>>& tags) {
    std::vector<long> ids;
    for (const Xy& p : ring) ids.push_back(Node(p));
    ids.push_back(ids.front());
    return Way(ids, tags);
  }

  long Way(const std::vector<long>& node_ids,
           const std::vector<std::pair<std::string, std::string>>& tags) {
    const long id = next_way_id_++;
    ways_ << "  <way id=\"" << id << "\" version=\"1\">\n";
    for (long n : node_ids) ways_ << "    <nd ref=\"" << n << "\"/>\n";
    WriteTags(ways_, tags, "way", /*open=*/false);
    ways_ << "  </way>\n";
    return id;
  }

  void Multipolygon(long outer, long inner,
                    const std::vector<std::pair<std::string, std::string>>& tags) {
    const long id = next_relation_id_++;
    relations_ << "  <relation id=\"" << id << "\" version=\"1\">\n"
               << "    <member type=\"way\" ref=\"" << outer << "\" role=\"outer\"/>\n"
               << "    <member type=\"way\" ref=\"" << inner << "\" role=\"inner\"/>\n";
    auto all = tags;
    all.insert(all.begin(), {"type", "multipolygon"});
    WriteTags(relations_, all, "relation", /*open=*/false);
    relations_ << "  </relation>\n";
  }

  std::string Document() const {
    std::ostringstream out;
    out << "<?xml version='1.0' encoding='UTF-8'?>\n"
        << "<osm version=\"0.6\" generator=\"citypose-make-demo-city\">\n"
        << nodes_.str() << ways_.str() << relations_.str() << "</osm>\n";
    return out.str();
  }

 private:
  static std::string Escape(const std::string& s) {
    std::string out;
    for (char c : s) {
      switch (c) {
        case '&': out += "&amp;"; break;
        case '<': out += "&lt;"; break;
        case '>': out += "&gt;"; break;
        case '"': out += "&quot;"; break;
        case '\'': out += "&apos;"; break;
        default: out += c;
      }
    }
    return out;
  }

  // Nodes are written self-closing when they have no tags.
  static void WriteTags(std::ostringstream& out,
                        const std::vector<std::pair<std::string, std::string>>& tags,
                        const char* element, bool open = true) {
    if (open) {
      if (tags.empty()) {
        out << "/>\n";
        return;
      }
      out << ">\n";
    }
    for (const auto& [k, v] : tags) {
      out << "    <tag k=\"" << Escape(k) << "\" v=\"" << Escape(v) << "\"/>\n";
    }
    if (open) out << "  </" << element << ">\n";
  }

  Options options_;
  LocalEnuFrame frame_;
  long next_node_id_ = 1;
  long next_way_id_ = 1;
  long next_relation_id_ = 1;
  std::ostringstream nodes_;
  std::ostringstream ways_;
  std::ostringstream relations_;
};

std::vector<Xy> Rect(double x0, double y0, double x1, double y1) {
  return {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};  // counter-clockwise
}

class CityGenerator {
 public:
  explicit CityGenerator(const Options& options)
      : options_(options), writer_(options), rng_(options.seed) {}

  std::string Generate() {
    const double pitch = options_.block_size_m + options_.street_width_m;
    const double total_x = options_.blocks_x * pitch;
    const double total_y = options_.blocks_y * pitch;
    // Streets: centre lines between and around the blocks.
    for (int i = 0; i <= options_.blocks_x; ++i) {
      const double x = i * pitch - options_.street_width_m / 2 - total_x / 2;
      Street({x, -total_y / 2 - options_.street_width_m / 2},
             {x, total_y / 2 - options_.street_width_m / 2}, "Avenue " + std::to_string(i + 1));
    }
    for (int j = 0; j <= options_.blocks_y; ++j) {
      const double y = j * pitch - options_.street_width_m / 2 - total_y / 2;
      Street({-total_x / 2 - options_.street_width_m / 2, y},
             {total_x / 2 - options_.street_width_m / 2, y}, "Street " + std::to_string(j + 1));
    }
    for (int i = 0; i < options_.blocks_x; ++i) {
      for (int j = 0; j < options_.blocks_y; ++j) {
        const double x0 = i * pitch - total_x / 2;
        const double y0 = j * pitch - total_y / 2;
        const int kind = (i * 7 + j * 3) % 9;
        if (kind == 4) {
          Park(x0, y0);
        } else if (kind == 2) {
          CourtyardBlock(x0, y0);
        } else if (kind == 6) {
          TowerOnPodium(x0, y0);
        } else {
          PerimeterBlock(x0, y0);
        }
      }
    }
    return writer_.Document();
  }

 private:
  double Uniform(double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng_); }

  void Street(Xy a, Xy b, const std::string& name) {
    writer_.Way({writer_.Node(a), writer_.Node(b)},
                {{"highway", "residential"}, {"name", name}});
  }

  // Height tags in every style the importer reads, so the demo exercises each rule.
  std::vector<std::pair<std::string, std::string>> BuildingTags(double height_m) {
    const double style = Uniform(0, 1);
    std::vector<std::pair<std::string, std::string>> tags = {{"building", "yes"}};
    char buf[32];
    if (style < 0.6) {
      std::snprintf(buf, sizeof(buf), "%.1f", height_m);
      tags.emplace_back("height", buf);
    } else if (style < 0.7) {
      std::snprintf(buf, sizeof(buf), "%.0f ft", height_m / 0.3048);
      tags.emplace_back("height", buf);
    } else if (style < 0.9) {
      tags.emplace_back("building:levels", std::to_string(std::max(1, int(height_m / 3.0))));
    }  // else: no height information; the importer's default applies
    return tags;
  }

  // Buildings along the four edges of the block, of varying frontage, depth and height.
  void PerimeterBlock(double x0, double y0) {
    const double s = options_.block_size_m;
    const double depth = Uniform(14, 22);
    // South and north rows span the full block width; east and west rows fill between them.
    Row(x0, y0, x0 + s, y0 + depth, /*along_x=*/true);
    Row(x0, y0 + s - depth, x0 + s, y0 + s, /*along_x=*/true);
    Row(x0, y0 + depth, x0 + depth, y0 + s - depth, /*along_x=*/false);
    Row(x0 + s - depth, y0 + depth, x0 + s, y0 + s - depth, /*along_x=*/false);
  }

  // Splits a strip into lots; a few lots stay empty (gaps show the buildings behind).
  void Row(double x0, double y0, double x1, double y1, bool along_x) {
    const double length = along_x ? x1 - x0 : y1 - y0;
    double pos = 0;
    while (pos < length - 4.0) {
      double width = Uniform(10, 28);
      if (pos + width > length - 6.0) width = length - pos;
      const double height = Uniform(0, 1) < 0.15 ? Uniform(30, 48) : Uniform(7, 26);
      if (Uniform(0, 1) > 0.08) {
        const double setback = Uniform(0, 1) < 0.2 ? Uniform(0.5, 3.0) : 0.0;
        if (along_x) {
          writer_.ClosedWay(Rect(x0 + pos, y0 + setback, x0 + pos + width, y1 - setback),
                            BuildingTags(height));
        } else {
          writer_.ClosedWay(Rect(x0 + setback, y0 + pos, x1 - setback, y0 + pos + width),
                            BuildingTags(height));
        }
      }
      pos += width;
    }
  }

  // One building around an inner courtyard: a multipolygon relation with a hole.
  void CourtyardBlock(double x0, double y0) {
    const double s = options_.block_size_m;
    const double inset = Uniform(2, 6);
    const double ring = Uniform(16, 22);
    const long outer = writer_.ClosedWay(Rect(x0 + inset, y0 + inset, x0 + s - inset, y0 + s - inset), {});
    std::vector<Xy> hole = Rect(x0 + inset + ring, y0 + inset + ring, x0 + s - inset - ring,
                                y0 + s - inset - ring);
    std::reverse(hole.begin(), hole.end());  // holes clockwise, as OSM tools expect
    const long inner = writer_.ClosedWay(hole, {});
    char buf[32];
    std::snprintf(buf, sizeof(buf), "%.1f", Uniform(14, 24));
    writer_.Multipolygon(outer, inner, {{"building", "apartments"}, {"height", buf}});
  }

  // A podium outline with two building:part volumes (the podium and a tower), as Simple 3D
  // Buildings models them; plus a perimeter row on the far side.
  void TowerOnPodium(double x0, double y0) {
    const double s = options_.block_size_m;
    const double podium_h = Uniform(8, 12);
    const double tower_h = Uniform(55, 80);
    const auto outline = Rect(x0 + 4, y0 + 4, x0 + s - 4, y0 + s / 2);
    char buf[32];
    std::snprintf(buf, sizeof(buf), "%.1f", tower_h);
    writer_.ClosedWay(outline, {{"building", "office"}, {"height", buf}});
    std::snprintf(buf, sizeof(buf), "%.1f", podium_h);
    writer_.ClosedWay(outline, {{"building:part", "yes"}, {"height", buf}});
    std::snprintf(buf, sizeof(buf), "%.1f", tower_h);
    writer_.ClosedWay(Rect(x0 + 20, y0 + 10, x0 + s - 20, y0 + s / 2 - 6),
                      {{"building:part", "yes"}, {"height", buf}, {"min_height", "0"}});
    Row(x0, y0 + s - 18, x0 + s, y0 + s, /*along_x=*/true);
  }

  void Park(double x0, double y0) {
    const double s = options_.block_size_m;
    writer_.ClosedWay(Rect(x0, y0, x0 + s, y0 + s), {{"leisure", "park"}, {"name", "Demo Park"}});
    for (int k = 0; k < 14; ++k) {
      writer_.Node({x0 + Uniform(5, s - 5), y0 + Uniform(5, s - 5)}, {{"natural", "tree"}});
    }
  }

  Options options_;
  OsmWriter writer_;
  std::mt19937 rng_;
};

}  // namespace
}  // namespace citypose

int main(int argc, char** argv) {
  citypose::Options options;
  std::string out_path;
  po::options_description desc(
      "citypose-make-demo-city: write a synthetic OSM city (streets, blocks of buildings with "
      "varied heights)\nUsage: citypose-make-demo-city --out FILE.osm [options]\nOptions");
  desc.add_options()("help,h", "show this help")(
      "out,o", po::value(&out_path)->required(), "output .osm file")(
      "lat", po::value(&options.origin_lat)->default_value(options.origin_lat),
      "latitude of the city centre")(
      "lon", po::value(&options.origin_lon)->default_value(options.origin_lon),
      "longitude of the city centre")(
      "blocks-x", po::value(&options.blocks_x)->default_value(options.blocks_x), "blocks east-west")(
      "blocks-y", po::value(&options.blocks_y)->default_value(options.blocks_y),
      "blocks north-south")(
      "rotation-deg", po::value(&options.grid_rotation_deg)->default_value(options.grid_rotation_deg),
      "street grid rotation, degrees counter-clockwise from east")(
      "seed", po::value(&options.seed)->default_value(options.seed), "random seed");
  po::variables_map vm;
  if (auto exit_code = citypose::ParseCommandLine("citypose-make-demo-city", argc, argv, desc, &vm)) {
    return *exit_code;
  }
  if (options.blocks_x < 1 || options.blocks_y < 1 || options.blocks_x > 200 ||
      options.blocks_y > 200 || !citypose::IsValidLatLon(options.origin_lat, options.origin_lon) ||
      std::abs(options.origin_lat) > 80) {
    std::cerr << "citypose-make-demo-city: blocks must be in [1, 200] and the centre a valid "
                 "latitude/longitude within +-80 degrees latitude\n";
    return 2;
  }
  const std::string document = citypose::CityGenerator(options).Generate();
  std::ofstream out(out_path, std::ios::binary);
  out << document;
  out.close();
  if (!out) {
    std::cerr << "citypose-make-demo-city: cannot write " << out_path << "\n";
    return 1;
  }
  std::cout << "wrote " << out_path << " (" << document.size() << " bytes)\n";
  return 0;
}
