#include "proto/map_file.h"

#include <cctype>
#include <filesystem>
#include <fstream>
#include <string_view>

#include "core/map/osm_import.h"
#include "proto/geojson_buildings.h"

namespace citypose {
namespace {

bool EndsWithIgnoreCase(std::string_view s, std::string_view suffix) {
  if (s.size() < suffix.size()) return false;
  s = s.substr(s.size() - suffix.size());
  for (size_t i = 0; i < s.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(s[i])) != suffix[i]) return false;
  }
  return true;
}

}  // namespace

StatusOr<MapFileFormat> DetectMapFileFormat(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return NotFoundError("no such file: " + path);
  if (EndsWithIgnoreCase(path, ".geojson") || EndsWithIgnoreCase(path, ".json")) {
    return MapFileFormat::kGeoJson;
  }
  if (HasOsmFileExtension(path)) return MapFileFormat::kOsm;
  // Unknown extension: GeoJSON starts with '{' (after whitespace or a UTF-8 BOM); OSM XML
  // starts with '<' and PBF with a binary length, both of which the OSM reader sorts out.
  std::ifstream in(path, std::ios::binary);
  char head[256] = {};
  in.read(head, sizeof(head));
  const std::string_view bytes(head, static_cast<size_t>(in.gcount()));
  size_t i = bytes.substr(0, 3) == "\xEF\xBB\xBF" ? 3 : 0;
  while (i < bytes.size() && std::isspace(static_cast<unsigned char>(bytes[i]))) ++i;
  if (i < bytes.size() && bytes[i] == '{') return MapFileFormat::kGeoJson;
  return MapFileFormat::kOsm;
}

StatusOr<ImportResult> ImportMapFile(const std::string& path, const ImportOptions& options,
                                     ProgressCallback progress) {
  const StatusOr<MapFileFormat> format = DetectMapFileFormat(path);
  if (!format.ok()) return format.status();
  if (*format == MapFileFormat::kGeoJson) {
    return ImportGeoJsonBuildingsFile(path, options, std::move(progress));
  }
  return ImportOsmFile(path, options, std::move(progress));
}

}  // namespace citypose
