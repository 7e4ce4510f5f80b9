// citypose-mapbuild IN OUT: imports buildings from an OSM (.osm, .osm.pbf, ...) or GeoJSON file,
// tiles them at a slippy zoom and writes one map pack that citypose-server loads tile by tile.
// Prints a progress bar on stderr and a summary (buildings, tiles, height sources, bytes, time,
// peak memory) on stdout.

#include <sys/resource.h>
#include <unistd.h>

#include <boost/program_options.hpp>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <string>

#include "core/base/command_line.h"
#include "core/map/map_pack.h"
#include "proto/map_file.h"

namespace po = boost::program_options;

namespace citypose {
namespace {

// A one-line progress bar when stderr is a terminal; a line per 10% otherwise (CI logs).
class ProgressBar {
 public:
  explicit ProgressBar(bool enabled) : enabled_(enabled), tty_(isatty(STDERR_FILENO) != 0) {}

  void Update(const char* phase, double fraction) {
    if (!enabled_) return;
    const int percent = static_cast<int>(fraction * 100.0 + 0.5);
    if (tty_) {
      if (percent == last_percent_ && phase == last_phase_) return;
      const int filled = percent * 30 / 100;
      std::fprintf(stderr, "\r%-8s [%.*s%*s] %3d%%", phase, filled,
                   "==============================", 30 - filled, "", percent);
      std::fflush(stderr);
    } else if (percent / 10 != last_percent_ / 10 || phase != last_phase_) {
      std::fprintf(stderr, "%s %d%%\n", phase, percent);
    }
    last_percent_ = percent;
    last_phase_ = phase;
  }
  void Done() {
    if (enabled_ && tty_) std::fprintf(stderr, "\n");
  }

 private:
  bool enabled_;
  bool tty_;
  int last_percent_ = -1;
  const char* last_phase_ = nullptr;
};

double PeakRssMiB() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;  // ru_maxrss is KiB on Linux
}

int Run(const std::string& in, const std::string& out, const ImportOptions& import_options,
        const MapPackOptions& pack_options, bool verify, bool quiet) {
  const auto start = std::chrono::steady_clock::now();
  ProgressBar bar(!quiet);
  auto imported = ImportMapFile(in, import_options, [&bar](const ImportProgress& p) {
    bar.Update("import", p.fraction);
  });
  bar.Done();
  if (!imported.ok()) {
    std::cerr << "citypose-mapbuild: cannot import " << in << ": " << imported.status().ToString()
              << "\n";
    return 1;
  }
  if (imported->buildings.empty()) {
    std::cerr << "citypose-mapbuild: " << in << " holds no usable buildings\n"
              << imported->report.Summary() << "\n";
    return 1;
  }
  const auto imported_at = std::chrono::steady_clock::now();
  auto stats = WriteMapPack(out, imported->buildings, pack_options,
                            [&bar](size_t done, size_t total) {
                              bar.Update("write", total == 0 ? 1.0 : double(done) / double(total));
                            });
  bar.Done();
  if (!stats.ok()) {
    std::cerr << "citypose-mapbuild: cannot write " << out << ": " << stats.status().ToString()
              << "\n";
    return 1;
  }
  if (verify) {
    auto reader = MapPackReader::Open(out);
    Status status = reader.ok() ? (*reader)->VerifyAllTiles() : reader.status();
    if (!status.ok()) {
      std::cerr << "citypose-mapbuild: verification of " << out << " failed: " << status.ToString()
                << "\n";
      return 1;
    }
  }
  const auto end = std::chrono::steady_clock::now();
  const auto seconds = [](auto a, auto b) { return std::chrono::duration<double>(b - a).count(); };

  const MapSummary& s = stats->summary;
  std::printf("%s\n", imported->report.Summary().c_str());
  std::printf("map pack           %s\n", out.c_str());
  std::printf("zoom               %d\n", s.zoom);
  std::printf("buildings          %zu\n", s.num_buildings);
  std::printf("tiles              %zu (%zu building-in-tile references)\n", s.num_tiles,
              stats->num_building_refs);
  std::printf("bounds             lat [%.7f, %.7f] lon [%.7f, %.7f]\n", s.bounds.min_lat,
              s.bounds.max_lat, s.bounds.min_lon, s.bounds.max_lon);
  std::printf("bytes              %llu (header %llu, index %llu, tiles %llu; %.1f per building)\n",
              static_cast<unsigned long long>(stats->file_bytes),
              static_cast<unsigned long long>(stats->header_bytes),
              static_cast<unsigned long long>(stats->index_bytes),
              static_cast<unsigned long long>(stats->payload_bytes), stats->BytesPerBuilding());
  std::printf("time               %.3f s (import %.3f s, tile+write%s %.3f s)\n",
              seconds(start, end), seconds(start, imported_at), verify ? "+verify" : "",
              seconds(imported_at, end));
  std::printf("peak memory        %.1f MiB\n", PeakRssMiB());
  return 0;
}

}  // namespace
}  // namespace citypose

int main(int argc, char** argv) {
  citypose::ImportOptions import_options;
  citypose::MapPackOptions pack_options;
  std::string in, out;
  bool verify = false, quiet = false;
  po::options_description desc(
      "citypose-mapbuild: build a citypose map pack from OSM or GeoJSON buildings\n"
      "Usage: citypose-mapbuild IN OUT [options]\n"
      "  IN   .osm, .osm.pbf, .osm.gz, .osm.bz2 or .geojson\n"
      "  OUT  map pack file to write (replaced atomically)\nOptions");
  desc.add_options()("help,h", "show this help")(
      "zoom", po::value(&pack_options.zoom)->default_value(pack_options.zoom),
      "slippy-map zoom of the tiles")(
      "floor-height-m",
      po::value(&import_options.floor_height_m)->default_value(import_options.floor_height_m),
      "metres per building:levels level")(
      "default-height-m",
      po::value(&import_options.default_height_m)->default_value(import_options.default_height_m),
      "height of buildings with no usable height or levels tag")(
      "no-parts", "ignore building:part polygons")(
      "verify", po::bool_switch(&verify), "re-open the pack and check every tile's checksum")(
      "quiet,q", po::bool_switch(&quiet), "no progress bar");
  po::options_description hidden;
  hidden.add_options()("in", po::value(&in))("out", po::value(&out));
  po::options_description all;
  all.add(desc).add(hidden);
  po::positional_options_description positional;
  positional.add("in", 1).add("out", 1);
  po::variables_map vm;
  if (auto exit_code =
          citypose::ParseCommandLine("citypose-mapbuild", argc, argv, desc, all, positional, &vm)) {
    return *exit_code;
  }
  if (in.empty() || out.empty()) {
    std::cerr << "citypose-mapbuild: IN and OUT are required\n" << desc << "\n";
    return 2;
  }
  if (vm.count("no-parts")) import_options.import_parts = false;
  std::string error;
  if (!import_options.IsValid(&error) || !pack_options.IsValid(&error)) {
    std::cerr << "citypose-mapbuild: " << error << "\n";
    return 2;
  }
  return citypose::Run(in, out, import_options, pack_options, verify, quiet);
}
