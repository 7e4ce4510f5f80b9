#include "server/city_map_backend.h"

#include <fstream>

#include "core/estimate/segmenter_probability.h"
#include "core/map/in_memory_tile_source.h"
#include "core/map/map_pack.h"
#include "core/vision/cnn_segmenter.h"
#include "proto/map_file.h"

namespace citypose::server {
namespace {

bool LooksLikeMapPack(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char magic[5] = {};
  in.read(magic, sizeof(magic));
  return in.gcount() == 5 && std::string_view(magic, 5) == "CPMAP";
}

}  // namespace

std::string ResolveFacadeModel(const std::string& flag,
                               const std::vector<std::string>& search_dirs) {
  if (flag == "none") return "";
  if (flag != "auto") return flag;
  for (const std::string& dir : search_dirs) {
    const std::string path =
        dir.empty() ? kDefaultCnnModelRelativePath : dir + "/" + kDefaultCnnModelRelativePath;
    if (std::ifstream(path).good()) return path;
  }
  return "";
}

StatusOr<std::unique_ptr<CityMapBackend>> CityMapBackend::FromSource(
    std::shared_ptr<const TileSource> source, std::string name,
    const CityMapBackendOptions& given) {
  CityMapBackendOptions options = given;
  if (!options.facade_model.empty()) {
    StatusOr<std::shared_ptr<const Segmenter>> segmenter =
        CreateSegmenterForTranslation(options.facade_model);
    if (!segmenter.ok()) return segmenter.status();
    // One segmenter (thread-safe, immutable after Create) serves every worker.
    UseSegmenter(std::move(segmenter).value(), &options.localizer);
  }
  // Invalid estimator options are the operator's mistake, not the client's: refuse to start
  // rather than answer every request with an error.
  if (std::string why; !options.localizer.IsValid(&why)) {
    return InvalidArgumentError("estimator options: " + why);
  }
  CityMapOptions map_options;
  map_options.cache.max_bytes = options.cache_bytes;
  StatusOr<CityMap> map = CityMap::Create(std::move(source), map_options);
  if (!map.ok()) return map.status();
  return std::unique_ptr<CityMapBackend>(
      new CityMapBackend(std::move(map).value(), std::move(name), options));
}

StatusOr<std::unique_ptr<CityMapBackend>> CityMapBackend::Load(
    const std::string& path, const CityMapBackendOptions& options) {
  if (LooksLikeMapPack(path)) {
    StatusOr<std::shared_ptr<MapPackReader>> pack = MapPackReader::Open(path);
    if (!pack.ok()) return pack.status();
    return FromSource(std::move(pack).value(), path, options);
  }
  StatusOr<ImportResult> imported = ImportMapFile(path, ImportOptions{});
  if (!imported.ok()) return imported.status();
  return FromBuildings(std::move(imported->buildings), path, options);
}

StatusOr<std::unique_ptr<CityMapBackend>> CityMapBackend::FromBuildings(
    std::vector<Building> buildings, std::string source, const CityMapBackendOptions& options) {
  if (buildings.empty()) return InvalidArgumentError("the map " + source + " has no buildings");
  StatusOr<std::shared_ptr<InMemoryTileSource>> tiles =
      InMemoryTileSource::Create(std::move(buildings));
  if (!tiles.ok()) return tiles.status();
  return FromSource(std::move(tiles).value(), std::move(source), options);
}

MapInfo CityMapBackend::map_info() const {
  const MapSummary& summary = map_.summary();
  MapInfo info;
  info.loaded = true;
  info.source = source_;
  info.buildings = summary.num_buildings;
  info.tiles = summary.num_tiles;
  info.zoom = summary.zoom;
  info.bounds = summary.bounds;
  for (int i = 0; i < kNumHeightSources; ++i) {
    info.height_sources.emplace_back(std::string(HeightSourceName(static_cast<HeightSource>(i))),
                                     summary.height_sources[static_cast<size_t>(i)]);
  }
  return info;
}

CacheInfo CityMapBackend::cache_info() const {
  const TileCacheStats stats = map_.cache_stats();
  CacheInfo info;
  info.hits = stats.hits;
  info.misses = stats.misses;
  info.evictions = stats.evictions;
  info.bytes = stats.bytes;
  info.max_bytes = stats.max_bytes;
  info.tiles = stats.tiles;
  return info;
}

Status CityMapBackend::CheckCoverage(const LatLon& position) const {
  return map_.CheckCoverage(position);
}

StatusOr<std::vector<Building>> CityMapBackend::BuildingsWithin(const LatLon& center,
                                                                double radius_m) const {
  return map_.BuildingsWithin(center, radius_m);
}

StatusOr<LocalizeResult> CityMapBackend::Localize(const LocalizeQuery& query) const {
  return citypose::Localize(query, map_, options_.localizer);
}

}  // namespace citypose::server
