// citypose-bench-map: the map stack's speed figures of the foundation issue, as a table.
//
//   citypose-bench-map [--data DIR] [--map FILE] [--radius M] [--queries N] [--rays N]
//                      [--cell M] [--synthetic]
//
// Measures, on nyc-lower-east-side.osm.pbf (DIR/osm/; DIR from --data, else $CITYPOSE_SHARED_DATA,
// else <repo>/../shared/data): the 150 m neighbourhood query on a warm cache (goal < 1 ms), its
// parts (tile gather, ENU conversion, façade index build), 2D ray casts per ray (goal < 2 us)
// against a brute force (also checked for exactness), the scorer's per-column casts, and the
// cache's bytes per building. Without the file (or with --synthetic) it runs on a synthetic
// city and says so. One thread; timings are steady_clock, per call.

#include <GeographicLib/LocalCartesian.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "core/map/city_map.h"
#include "core/map/enu_projector.h"
#include "core/map/in_memory_tile_source.h"
#include "core/map/osm_import.h"
#include "core/map/tiling.h"

namespace citypose {
namespace {

using Clock = std::chrono::steady_clock;

double Ns(Clock::duration d) { return std::chrono::duration<double, std::nano>(d).count(); }

// This thread's CPU time: unlike wall time it excludes preemption, which on a shared machine
// dominates the wall-time tail.
double ThreadCpuNs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e9 + static_cast<double>(ts.tv_nsec);
}

struct Summary {
  double median = 0, p90 = 0, p99 = 0, max = 0, mean = 0;
};

Summary Summarize(std::vector<double> v) {
  Summary s;
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  auto q = [&](double f) { return v[std::min(v.size() - 1, static_cast<size_t>(f * v.size()))]; };
  s.median = q(0.5);
  s.p90 = q(0.9);
  s.p99 = q(0.99);
  s.max = v.back();
  double sum = 0;
  for (double x : v) sum += x;
  s.mean = sum / static_cast<double>(v.size());
  return s;
}

void Row(const char* what, const Summary& s, const char* unit, const char* goal) {
  std::printf("| %-44s | %9.3f | %9.3f | %9.3f | %9.3f | %-4s | %-10s |\n", what, s.median, s.p99,
              s.p90, s.max, unit, goal);
}

std::string CpuModel() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  }
  return "unknown CPU";
}

struct Args {
  std::string data_dir;
  std::string map_file;
  double radius = 150.0;
  int queries = 2000;
  int rays = 200000;
  bool synthetic = false;
  double cell = 0.0;  // FacadeIndexOptions::cell_size_m (0 = automatic)
};

bool ParseArgs(int argc, char** argv, Args* args) {
  if (const char* env = std::getenv("CITYPOSE_SHARED_DATA"); env != nullptr && *env != 0) {
    args->data_dir = env;
  } else {
    args->data_dir = std::string(CITYPOSE_SOURCE_DIR) + "/../shared/data";
  }
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> const char* { return i + 1 < argc ? argv[++i] : ""; };
    if (a == "--data") {
      args->data_dir = value();
    } else if (a == "--map") {
      args->map_file = value();
    } else if (a == "--radius") {
      args->radius = std::atof(value());
    } else if (a == "--queries") {
      args->queries = std::atoi(value());
    } else if (a == "--rays") {
      args->rays = std::atoi(value());
    } else if (a == "--cell") {
      args->cell = std::atof(value());
    } else if (a == "--synthetic") {
      args->synthetic = true;
    } else {
      std::fprintf(stderr,
                   "usage: citypose-bench-map [--data DIR] [--map FILE] [--radius M] "
                   "[--queries N] [--rays N] [--cell M] [--synthetic]\n");
      return false;
    }
  }
  if (args->map_file.empty()) args->map_file = args->data_dir + "/osm/nyc-lower-east-side.osm.pbf";
  return args->radius > 0 && args->queries > 0 && args->rays > 0;
}

// A synthetic Manhattan-like grid: blocks of row houses with varied heights, ~25 k buildings.
std::vector<Building> SyntheticCity(const LatLon& center) {
  const LocalEnuFrame frame(center);
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> unit(0, 1);
  std::vector<Building> out;
  auto to_ring = [&](std::vector<Eigen::Vector2d> pts) {
    Ring ring;
    for (const auto& p : pts) {
      const Wgs84Point w = frame.Wgs84FromEnu({p.x(), p.y(), 0});
      ring.push_back({w.lat, w.lon});
    }
    return ring;
  };
  for (int bx = -12; bx < 12; ++bx) {
    for (int by = -30; by < 30; ++by) {
      const double x0 = bx * 80.0, y0 = by * 60.0;  // 80 x 60 m pitch, 20 / 18 m streets
      double x = x0;
      while (x < x0 + 60.0) {
        const double w = 6.0 + 10.0 * unit(rng);
        const double x1 = std::min(x + w, x0 + 60.0);
        for (int side = 0; side < 2; ++side) {
          const double ya = y0 + side * 21.0, yb = ya + 21.0;
          Building b;
          b.index = static_cast<uint32_t>(out.size());
          b.origin = BuildingOrigin::kSynthetic;
          b.height_m = 6.0 + 50.0 * unit(rng) * unit(rng);
          b.rings.push_back(to_ring({{x, ya}, {x1, ya}, {x1, yb}, {x, yb}}));
          out.push_back(std::move(b));
        }
        x = x1;
      }
    }
  }
  return out;
}

int Run(const Args& args) {
  std::vector<Building> buildings;
  std::string map_name;
  bool loaded = false;
  double import_s = 0;
  if (!args.synthetic) {
    if (!std::filesystem::exists(args.map_file)) {
      std::printf(
          "note: %s not found (set --data or CITYPOSE_SHARED_DATA); skipping the real map "
          "and using a synthetic city\n",
          args.map_file.c_str());
    } else {
      const auto t0 = Clock::now();
      StatusOr<ImportResult> imported = ImportOsmFile(args.map_file, ImportOptions{});
      import_s = Ns(Clock::now() - t0) * 1e-9;
      if (!imported.ok()) {
        std::fprintf(stderr, "import of %s failed: %s\n", args.map_file.c_str(),
                     imported.status().ToString().c_str());
        return 1;
      }
      buildings = std::move(imported->buildings);
      map_name = std::filesystem::path(args.map_file).filename().string();
      loaded = true;
    }
  }
  if (!loaded) {
    buildings = SyntheticCity({40.7203, -73.9890});
    map_name = "synthetic Manhattan grid";
  }

  StatusOr<std::shared_ptr<InMemoryTileSource>> source = InMemoryTileSource::Create(buildings);
  if (!source.ok()) {
    std::fprintf(stderr, "tiling failed: %s\n", source.status().ToString().c_str());
    return 1;
  }
  CityMapOptions map_options;
  map_options.local_map.index.cell_size_m = args.cell;
  StatusOr<CityMap> created = CityMap::Create(*source, map_options);
  if (!created.ok()) {
    std::fprintf(stderr, "%s\n", created.status().ToString().c_str());
    return 1;
  }
  const CityMap map = std::move(created).value();
  const MapSummary& summary = map.summary();

  // Query centres: random street positions (not inside a building) well inside the bounds.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> unit(0, 1);
  const LatLonBox& b = summary.bounds;
  const double shrink_lat = std::min(0.3 * (b.max_lat - b.min_lat), args.radius / 111000.0);
  const double shrink_lon = std::min(0.3 * (b.max_lon - b.min_lon), args.radius / 84000.0);
  std::vector<LatLon> centers;
  for (int attempt = 0; attempt < 10000 && centers.size() < 200; ++attempt) {
    const LatLon c{b.min_lat + shrink_lat + unit(rng) * (b.max_lat - b.min_lat - 2 * shrink_lat),
                   b.min_lon + shrink_lon + unit(rng) * (b.max_lon - b.min_lon - 2 * shrink_lon)};
    StatusOr<LocalMap> local = map.QueryNeighbourhood(c, args.radius);  // also warms the cache
    if (!local.ok() || local->buildings.size() < 10) continue;
    if (local->index.BuildingContaining({0, 0}).has_value()) continue;
    centers.push_back(c);
  }
  if (centers.empty()) {
    std::fprintf(stderr, "no query centre with buildings found\n");
    return 1;
  }

  // --- Neighbourhood queries (warm cache) and their parts.
  std::vector<double> query_us, query_cpu_us, gather_us, build_us, index_us;
  double buildings_sum = 0, facades_sum = 0, corners_sum = 0, candidates_sum = 0;
  size_t local_bytes_sum = 0;
  for (int i = 0; i < args.queries; ++i) {
    const LatLon& c = centers[static_cast<size_t>(i) % centers.size()];
    const double cpu0 = ThreadCpuNs();
    const auto t0 = Clock::now();
    StatusOr<LocalMap> local = map.QueryNeighbourhood(c, args.radius);
    query_us.push_back(Ns(Clock::now() - t0) * 1e-3);
    query_cpu_us.push_back((ThreadCpuNs() - cpu0) * 1e-3);
    if (!local.ok()) {
      std::fprintf(stderr, "query failed: %s\n", local.status().ToString().c_str());
      return 1;
    }
    buildings_sum += static_cast<double>(local->buildings.size());
    facades_sum += static_cast<double>(local->facades.size());
    corners_sum += static_cast<double>(local->corners.size());
    local_bytes_sum += local->facades.capacity() * sizeof(Facade) +
                       local->corners.capacity() * sizeof(Corner) + local->index.ByteSize();

    // Parts, as CityMap::QueryNeighbourhood does them: tile gather, bounding-box prefilter and
    // de-dup; then BuildLocalMap; then the index alone.
    const auto g0 = Clock::now();
    std::vector<std::shared_ptr<const Tile>> tiles;
    std::vector<const Building*> candidates;
    const EnuProjector scale(c);
    for (const TileId& id : TilesWithinRadius(c, args.radius, summary.zoom)) {
      StatusOr<std::shared_ptr<const Tile>> tile = map.cache()->Get(id);
      if (!tile.ok()) continue;
      for (const Building& bb : (*tile)->buildings) {
        const LatLonBox box = BoundsOf(bb);
        const double dlat = std::max({0.0, box.min_lat - c.lat, c.lat - box.max_lat});
        const double dlon = std::max({0.0, box.min_lon - c.lon, c.lon - box.max_lon});
        const double mlat = dlat * scale.metres_per_deg_lat();
        const double mlon = dlon * scale.metres_per_deg_lon();
        if (std::sqrt(mlat * mlat + mlon * mlon) <= args.radius * 1.01 + 1.0) {
          candidates.push_back(&bb);
        }
      }
      tiles.push_back(std::move(tile).value());
    }
    std::sort(candidates.begin(), candidates.end(),
              [](const Building* x, const Building* y) { return x->index < y->index; });
    candidates.erase(
        std::unique(candidates.begin(), candidates.end(),
                    [](const Building* x, const Building* y) { return x->index == y->index; }),
        candidates.end());
    gather_us.push_back(Ns(Clock::now() - g0) * 1e-3);
    candidates_sum += static_cast<double>(candidates.size());
    LocalMapOptions options = map_options.local_map;
    options.radius_m = args.radius;
    const auto b0 = Clock::now();
    StatusOr<LocalMap> built = BuildLocalMap(LocalEnuFrame(c), candidates, options);
    build_us.push_back(Ns(Clock::now() - b0) * 1e-3);
    const auto i0 = Clock::now();
    StatusOr<FacadeIndex> index = FacadeIndex::Build(local->facades, map_options.local_map.index);
    index_us.push_back(Ns(Clock::now() - i0) * 1e-3);
    if (!built.ok() || !index.ok()) return 1;
  }
  const double n_queries = static_cast<double>(args.queries);

  // --- ENU conversion: GeographicLib LocalCartesian::Forward vs EnuProjector, per vertex.
  std::vector<LatLon> vertices;
  for (const Building& bb : buildings) {
    for (const Ring& ring : bb.rings) vertices.insert(vertices.end(), ring.begin(), ring.end());
    if (vertices.size() > 200000) break;
  }
  const LatLon origin = centers[0];
  const GeographicLib::LocalCartesian lc(origin.lat, origin.lon, 0.0);
  const EnuProjector projector(origin);
  double sink = 0, max_diff = 0;
  std::vector<double> geolib_ns, fast_ns;
  for (int rep = 0; rep < 5; ++rep) {
    // Thread CPU time: these loops run for milliseconds, long enough to be preempted.
    double t0 = ThreadCpuNs();
    for (const LatLon& p : vertices) {
      double x, y, z;
      lc.Forward(p.lat, p.lon, 0.0, x, y, z);
      sink += x + y;
    }
    geolib_ns.push_back((ThreadCpuNs() - t0) / static_cast<double>(vertices.size()));
    t0 = ThreadCpuNs();
    for (const LatLon& p : vertices) {
      const Eigen::Vector2d e = projector.Project(p);
      sink += e.x() + e.y();
    }
    fast_ns.push_back((ThreadCpuNs() - t0) / static_cast<double>(vertices.size()));
  }
  for (const LatLon& p : vertices) {
    double x, y, z;
    lc.Forward(p.lat, p.lon, 0.0, x, y, z);
    max_diff = std::max(max_diff, (projector.Project(p) - Eigen::Vector2d(x, y)).norm());
  }

  // --- Ray casts from the query centres (camera positions) in random directions.
  std::vector<LocalMap> locals;
  for (size_t i = 0; i < std::min<size_t>(centers.size(), 50); ++i) {
    locals.push_back(std::move(map.QueryNeighbourhood(centers[i], args.radius)).value());
  }
  struct RayCase {
    size_t map;
    Eigen::Vector2d origin, direction;
  };
  std::vector<RayCase> rays;
  for (int i = 0; i < args.rays; ++i) {
    const size_t m = static_cast<size_t>(i) % locals.size();
    const double a = 2 * std::numbers::pi * unit(rng);
    // Camera within 12.5 m of the centre (the paper's start circle), not inside a building.
    Eigen::Vector2d o(12.5 * (2 * unit(rng) - 1), 12.5 * (2 * unit(rng) - 1));
    if (locals[m].index.BuildingContaining(o)) o.setZero();
    rays.push_back({m, o, {std::cos(a), std::sin(a)}});
  }
  const double kMaxRay = 2.0 * args.radius;
  std::vector<double> first_ns, brute_ns, column_ns;
  first_ns.reserve(rays.size());
  size_t mismatches = 0, hits = 0;
  const size_t brute_every = 10;
  for (size_t i = 0; i < rays.size(); ++i) {
    const RayCase& r = rays[i];
    const FacadeIndex& index = locals[r.map].index;
    const auto t0 = Clock::now();
    const std::optional<RayHit> hit = index.FirstHit(r.origin, r.direction, kMaxRay);
    first_ns.push_back(Ns(Clock::now() - t0));
    hits += hit.has_value();
    const auto t1 = Clock::now();
    const ColumnCast column = index.CastColumn(r.origin, r.direction, 1.6, kMaxRay);
    column_ns.push_back(Ns(Clock::now() - t1));
    sink += column.top_tan > 0 ? column.top_tan : 0;
    if (i % brute_every == 0) {
      const auto t2 = Clock::now();
      const std::optional<RayHit> want = index.FirstHitBruteForce(r.origin, r.direction, kMaxRay);
      brute_ns.push_back(Ns(Clock::now() - t2));
      if (hit.has_value() != want.has_value() ||
          (hit && (hit->facade != want->facade || hit->t != want->t))) {
        ++mismatches;
      }
    }
  }
  // Scoring one pose hypothesis: every column of a 1024-pixel-wide upright camera (fx = 880, as
  // in DESIGN.md's example request), batched vs one CastColumn per column.
  std::vector<double> slopes;
  for (int u = 0; u < 1024; ++u) slopes.push_back((u - 511.5) / 880.0);
  std::vector<double> columns_us, columns_single_us;
  std::vector<ColumnCast> columns;
  size_t column_mismatches = 0;
  for (int h = 0; h < 400; ++h) {
    const RayCase& r = rays[static_cast<size_t>(h)];
    const FacadeIndex& index = locals[r.map].index;
    const Eigen::Vector2d forward = r.direction;
    const Eigen::Vector2d right(forward.y(), -forward.x());
    const auto t0 = Clock::now();
    index.CastColumns(r.origin, forward, right, slopes, 1.6, kMaxRay, &columns);
    columns_us.push_back(Ns(Clock::now() - t0) * 1e-3);
    const auto t1 = Clock::now();
    for (size_t k = 0; k < slopes.size(); ++k) {
      const ColumnCast single =
          index.CastColumn(r.origin, forward + slopes[k] * right, 1.6, kMaxRay);
      if (single.top_tan != columns[k].top_tan ||
          single.nearest.has_value() != columns[k].nearest.has_value()) {
        ++column_mismatches;
      }
    }
    columns_single_us.push_back(Ns(Clock::now() - t1) * 1e-3);
  }

  // Clock overhead, to read the per-ray figures.
  std::vector<double> clock_ns;
  for (int i = 0; i < 10000; ++i) {
    const auto t0 = Clock::now();
    clock_ns.push_back(Ns(Clock::now() - t0));
  }
  // Batched (no per-ray clock): mean ns per FirstHit.
  const double tb = ThreadCpuNs();
  for (const RayCase& r : rays) {
    const auto hit = locals[r.map].index.FirstHit(r.origin, r.direction, kMaxRay);
    sink += hit ? hit->t : 0.0;
  }
  const double batched_ns = (ThreadCpuNs() - tb) / static_cast<double>(rays.size());

  // --- Cache bytes per building: every tile resident.
  for (const TileId& id : (*source)->tile_ids()) (void)map.cache()->Get(id);
  const TileCacheStats stats = map.cache_stats();
  size_t copies = 0;
  for (const TileId& id : (*source)->tile_ids())
    copies += (*(*source)->LoadTile(id))->buildings.size();

  // --- The table.
  std::printf("\ncitypose-bench-map: %s (%zu buildings, %zu tiles at z%d; %s)\n", map_name.c_str(),
              summary.num_buildings, summary.num_tiles, summary.zoom,
              loaded ? ("imported in " + std::to_string(import_s).substr(0, 5) + " s").c_str()
                     : "generated");
  std::printf("machine: %s, %u hardware threads, one used; %s, %s build\n", CpuModel().c_str(),
              std::thread::hardware_concurrency(), "GCC " __VERSION__,
#ifdef NDEBUG
              "optimised"
#else
              "debug"
#endif
  );
  std::printf(
      "queries: %d over %zu street positions, radius %.0f m; rays: %zu (max %.0f m) from "
      "within 12.5 m of them\n\n",
      args.queries, centers.size(), args.radius, rays.size(), kMaxRay);
  std::printf("| %-44s | %9s | %9s | %9s | %9s | %-4s | %-10s |\n", "measure", "median", "p99",
              "p90", "max", "unit", "goal");
  std::printf("|%s|%s|%s|%s|%s|%s|%s|\n", std::string(46, '-').c_str(),
              std::string(11, '-').c_str(), std::string(11, '-').c_str(),
              std::string(11, '-').c_str(), std::string(11, '-').c_str(),
              std::string(6, '-').c_str(), std::string(12, '-').c_str());
  Row("neighbourhood query, warm cache (wall)", Summarize(query_us), "us", "< 1000 us");
  Row("neighbourhood query, warm cache (thread CPU)", Summarize(query_cpu_us), "us", "< 1000 us");
  Row("  part: tile gather, prefilter, de-dup", Summarize(gather_us), "us", "");
  Row("  part: BuildLocalMap (ENU, facades, index)", Summarize(build_us), "us", "");
  Row("  part: FacadeIndex::Build alone", Summarize(index_us), "us", "");
  Row("ray cast FirstHit, per ray (clocked singly)", Summarize(first_ns), "ns", "< 2000 ns");
  Row("ray cast FirstHitBruteForce, per ray", Summarize(brute_ns), "ns", "");
  Row("CastColumn (nearest + top edge), per ray", Summarize(column_ns), "ns", "");
  Row("hypothesis: CastColumns, 1024 columns", Summarize(columns_us), "us", "");
  Row("hypothesis: 1024 x CastColumn (+ compare)", Summarize(columns_single_us), "us", "");
  Row("ENU GeographicLib LocalCartesian::Forward *", Summarize(geolib_ns), "ns", "");
  Row("ENU EnuProjector::Project, per vertex *", Summarize(fast_ns), "ns", "");
  Row("steady_clock::now() pair (overhead in rows)", Summarize(clock_ns), "ns", "");
  std::printf(
      "(* thread CPU time of 5 passes over all vertices; other rows are wall time per call)\n\n");
  std::printf(
      "per query (mean): %.0f candidate buildings from tiles, %.0f kept, %.0f façades, "
      "%.0f corners, %.0f KB LocalMap\n",
      candidates_sum / n_queries, buildings_sum / n_queries, facades_sum / n_queries,
      corners_sum / n_queries, static_cast<double>(local_bytes_sum) / n_queries / 1024.0);
  std::printf(
      "FirstHit batched (thread CPU, no per-ray clock): %.1f ns/ray mean; %zu of %zu rays hit; "
      "exactness: "
      "%zu mismatches vs brute force on %zu rays\n",
      batched_ns, hits, rays.size(), mismatches, brute_ns.size());
  std::printf("facade index grid: %.1f m cells (%s), %dx%d cells in the first neighbourhood\n",
              locals[0].index.cell_size_m(), args.cell > 0 ? "--cell" : "automatic",
              locals[0].index.cells_x(), locals[0].index.cells_y());
  std::printf("ENU fast path max |difference| to GeographicLib over %zu vertices: %.2e m\n",
              vertices.size(), max_diff);
  std::printf(
      "cache: %zu tiles resident, %.2f MB; %.0f bytes per building (%zu buildings, %zu "
      "building-tile copies, %.0f bytes per copy)\n",
      stats.tiles, static_cast<double>(stats.bytes) / 1e6,
      static_cast<double>(stats.bytes) / static_cast<double>(summary.num_buildings),
      summary.num_buildings, copies,
      static_cast<double>(stats.bytes) / static_cast<double>(copies));
  std::printf("CastColumns vs CastColumn: %zu mismatching columns of %zu\n", column_mismatches,
              columns_us.size() * slopes.size());
  if (sink == 42.4242) std::printf(" ");  // keep the loops
  return mismatches == 0 && column_mismatches == 0 ? 0 : 2;
}

}  // namespace
}  // namespace citypose

int main(int argc, char** argv) {
  citypose::Args args;
  if (!citypose::ParseArgs(argc, argv, &args)) return 64;
  return citypose::Run(args);
}
