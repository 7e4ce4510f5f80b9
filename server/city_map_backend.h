#pragma once

// The real backend: a CityMap (OSM/GeoJSON imported into memory at start, or a map pack read
// per tile) behind the shared TileCache, and the estimator's Localize().

#include <memory>
#include <string>
#include <vector>

#include "core/estimate/localizer.h"
#include "core/map/city_map.h"
#include "server/backend.h"

namespace citypose::server {

struct CityMapBackendOptions {
  size_t cache_bytes = size_t{256} << 20;
  LocalizerOptions localizer;
  // The segmenter model (.onnx: the CNN segmenter, else the patch classifier; core/vision) whose
  // p(facade) the translation stage scores with.
  // Empty: none, so kPose requests keep the sensor position (ORIENTATION_ONLY at best).
  std::string facade_model;
};

// The --facade-model flag of the server and citypose-localize as a model path: "none" -> empty
// (no classifier), "auto" -> the repository's CNN segmenter (kDefaultCnnModelRelativePath: on
// the validation renders its answers beat the patch classifier's, README.md) under the
// first of `search_dirs` that has it ("" = the working directory; empty when none has it),
// anything else as given.
std::string ResolveFacadeModel(const std::string& flag,
                               const std::vector<std::string>& search_dirs);

class CityMapBackend final : public Backend {
 public:
  // `path`: a map pack (recognised by its magic bytes) or anything ImportMapFile reads
  // (.osm, .osm.pbf, .geojson, ...). Errors are the loader's (NotFound, DataLoss, ...).
  static StatusOr<std::unique_ptr<CityMapBackend>> Load(const std::string& path,
                                                        const CityMapBackendOptions& options);
  // From buildings already in memory (tests, tools).
  static StatusOr<std::unique_ptr<CityMapBackend>> FromBuildings(
      std::vector<Building> buildings, std::string source, const CityMapBackendOptions& options);

  MapInfo map_info() const override;
  CacheInfo cache_info() const override;
  Status CheckCoverage(const LatLon& position) const override;
  StatusOr<std::vector<Building>> BuildingsWithin(const LatLon& center,
                                                  double radius_m) const override;
  StatusOr<LocalizeResult> Localize(const LocalizeQuery& query) const override;

  const CityMap& map() const { return map_; }

 private:
  CityMapBackend(CityMap map, std::string source, const CityMapBackendOptions& options)
      : map_(std::move(map)), source_(std::move(source)), options_(options) {}

  static StatusOr<std::unique_ptr<CityMapBackend>> FromSource(
      std::shared_ptr<const TileSource> source, std::string name,
      const CityMapBackendOptions& options);

  CityMap map_;
  std::string source_;
  CityMapBackendOptions options_;
};

}  // namespace citypose::server
