#include "core/map/map_pack.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <cerrno>
#include <cstdio>
#include <cstring>

#include "core/map/tile_codec.h"
#include "core/map/tiling.h"

namespace citypose {
namespace {

constexpr char kMagic[8] = {'C', 'P', 'M', 'A', 'P', '\r', '\n', '\x1a'};
constexpr size_t kHeaderBytes = 192;
constexpr size_t kHeaderCrcOffset = 188;
constexpr size_t kIndexEntryBytes = 24;

// Header field offsets (see map_pack.h).
constexpr size_t kOffVersion = 8;
constexpr size_t kOffHeaderBytes = 12;
constexpr size_t kOffZoom = 16;
constexpr size_t kOffCodecFormat = 20;
constexpr size_t kOffFileBytes = 24;
constexpr size_t kOffNumBuildings = 32;
constexpr size_t kOffNumTiles = 40;
constexpr size_t kOffNumRefs = 48;
constexpr size_t kOffIndexOffset = 56;
constexpr size_t kOffPayloadOffset = 64;
constexpr size_t kOffPayloadBytes = 72;
constexpr size_t kOffBounds = 80;          // 4 x f64: min_lat, min_lon, max_lat, max_lon
constexpr size_t kOffHeightSources = 112;  // kNumHeightSources x u64
static_assert(kOffHeightSources + 8 * kNumHeightSources <= kHeaderCrcOffset);

void Put32(uint32_t v, char* p) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<char>(v >> (8 * i));
}
void Put64(uint64_t v, char* p) {
  for (int i = 0; i < 8; ++i) p[i] = static_cast<char>(v >> (8 * i));
}
uint32_t Get32(const char* p) {
  uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<uint32_t>(static_cast<uint8_t>(p[i])) << (8 * i);
  return v;
}
uint64_t Get64(const char* p) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= static_cast<uint64_t>(static_cast<uint8_t>(p[i])) << (8 * i);
  return v;
}

// zlib's crc32 takes uInt lengths: feed large buffers in pieces.
uint32_t Crc32(uint32_t crc, const char* data, size_t size) {
  uLong c = crc;
  while (size > 0) {
    const auto n = static_cast<uInt>(std::min<size_t>(size, 1u << 30));
    c = crc32(c, reinterpret_cast<const Bytef*>(data), n);
    data += n;
    size -= n;
  }
  return static_cast<uint32_t>(c);
}

uint32_t HeaderIndexCrc(const char* header, const std::string& index) {
  uint32_t crc = Crc32(0, header, kHeaderCrcOffset);
  return Crc32(crc, index.data(), index.size());
}

std::string Hex(uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "0x%08x", v);
  return buf;
}

std::string ErrnoText(int err) { return std::strerror(err); }

Status WriteAll(int fd, const char* data, size_t size, uint64_t offset, const std::string& path) {
  while (size > 0) {
    const ssize_t n = pwrite(fd, data, size, static_cast<off_t>(offset));
    if (n < 0) {
      if (errno == EINTR) continue;
      return FailedPreconditionError("cannot write " + path + ": " + ErrnoText(errno));
    }
    data += n;
    size -= static_cast<size_t>(n);
    offset += static_cast<uint64_t>(n);
  }
  return Status::Ok();
}

// Reads exactly `size` bytes at `offset`; *got says how many arrived before end of file.
Status ReadAll(int fd, char* data, size_t size, uint64_t offset, size_t* got) {
  *got = 0;
  while (*got < size) {
    const ssize_t n = pread(fd, data + *got, size - *got, static_cast<off_t>(offset + *got));
    if (n < 0) {
      if (errno == EINTR) continue;
      return DataLossError(ErrnoText(errno));
    }
    if (n == 0) break;
    *got += static_cast<size_t>(n);
  }
  return Status::Ok();
}

std::string DirectoryOf(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

// Removes the temporary file unless the write completed.
struct TempFile {
  std::string path;
  int fd = -1;
  bool keep = false;
  ~TempFile() {
    if (fd >= 0) close(fd);
    if (!keep && !path.empty()) unlink(path.c_str());
  }
};

}  // namespace

bool MapPackOptions::IsValid(std::string* error) const {
  if (zoom < 0 || zoom > kMaxTileZoom) {
    if (error) {
      *error =
          "zoom must be in [0, " + std::to_string(kMaxTileZoom) + "], got " + std::to_string(zoom);
    }
    return false;
  }
  return true;
}

StatusOr<MapPackStats> WriteMapPack(const std::string& path, const std::vector<Building>& buildings,
                                    const MapPackOptions& options,
                                    const MapPackProgressFn& progress) {
  std::string error;
  if (!options.IsValid(&error)) return InvalidArgumentError("MapPackOptions: " + error);
  if (path.empty()) return InvalidArgumentError("map pack path is empty");
  if (Status status = ValidateMapBuildings(buildings); !status.ok()) return status;

  MapPackStats stats;
  stats.summary.zoom = options.zoom;
  stats.summary.num_buildings = buildings.size();
  for (const Building& b : buildings) {
    stats.summary.bounds.Extend(BoundsOf(b));
    ++stats.summary.height_sources[static_cast<size_t>(b.height_source)];
  }
  const auto assignment = AssignBuildingsToTiles(buildings, options.zoom);
  stats.summary.num_tiles = assignment.size();
  stats.header_bytes = kHeaderBytes;
  stats.index_bytes = assignment.size() * kIndexEntryBytes;
  const uint64_t payload_offset = kHeaderBytes + stats.index_bytes;

  // A unique name beside the target, so the final rename() is atomic (same file system).
  static std::atomic<uint64_t> counter{0};
  TempFile temp;
  temp.path = path + ".tmp-" + std::to_string(getpid()) + "-" + std::to_string(counter++);
  temp.fd = open(temp.path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (temp.fd < 0) {
    return FailedPreconditionError("cannot create " + temp.path + ": " + ErrnoText(errno));
  }

  std::string index(stats.index_bytes, '\0');
  std::string buffer;  // payloads are written in ~1 MiB batches
  std::string encoded;
  uint64_t offset = payload_offset;
  uint64_t buffer_offset = payload_offset;
  size_t done = 0;
  stats.tile_ids.reserve(assignment.size());
  stats.tile_bytes.reserve(assignment.size());
  for (const auto& [id, positions] : assignment) {
    Tile tile;
    tile.id = id;
    tile.buildings.reserve(positions.size());
    for (uint32_t pos : positions) tile.buildings.push_back(buildings[pos]);
    if (Status status = EncodeTile(tile, &encoded); !status.ok()) return status;
    if (encoded.size() > UINT32_MAX) {
      return InvalidArgumentError("tile " + id.ToString() + " encodes to more than 4 GiB");
    }
    char* entry = index.data() + done * kIndexEntryBytes;
    Put64(id.Key(), entry);
    Put64(offset, entry + 8);
    Put32(static_cast<uint32_t>(encoded.size()), entry + 16);
    Put32(Crc32(0, encoded.data(), encoded.size()), entry + 20);
    stats.tile_ids.push_back(id);
    stats.tile_bytes.push_back(static_cast<uint32_t>(encoded.size()));
    stats.num_building_refs += positions.size();
    offset += encoded.size();
    buffer += encoded;
    if (buffer.size() >= (size_t{1} << 20)) {
      if (Status s = WriteAll(temp.fd, buffer.data(), buffer.size(), buffer_offset, temp.path);
          !s.ok()) {
        return s;
      }
      buffer_offset += buffer.size();
      buffer.clear();
    }
    ++done;
    if (progress) progress(done, assignment.size());
  }
  if (Status s = WriteAll(temp.fd, buffer.data(), buffer.size(), buffer_offset, temp.path);
      !s.ok()) {
    return s;
  }
  stats.payload_bytes = offset - payload_offset;
  stats.file_bytes = offset;

  char header[kHeaderBytes] = {};
  std::memcpy(header, kMagic, sizeof(kMagic));
  Put32(kMapPackFormatVersion, header + kOffVersion);
  Put32(kHeaderBytes, header + kOffHeaderBytes);
  Put32(static_cast<uint32_t>(options.zoom), header + kOffZoom);
  Put32(kTileCodecFormat, header + kOffCodecFormat);
  Put64(stats.file_bytes, header + kOffFileBytes);
  Put64(stats.summary.num_buildings, header + kOffNumBuildings);
  Put64(stats.summary.num_tiles, header + kOffNumTiles);
  Put64(stats.num_building_refs, header + kOffNumRefs);
  Put64(kHeaderBytes, header + kOffIndexOffset);
  Put64(payload_offset, header + kOffPayloadOffset);
  Put64(stats.payload_bytes, header + kOffPayloadBytes);
  const LatLonBox& box = stats.summary.bounds;
  const double bounds[4] = {box.min_lat, box.min_lon, box.max_lat, box.max_lon};
  for (int i = 0; i < 4; ++i) {
    Put64(std::bit_cast<uint64_t>(bounds[i]), header + kOffBounds + 8 * i);
  }
  for (int i = 0; i < kNumHeightSources; ++i) {
    Put64(stats.summary.height_sources[static_cast<size_t>(i)], header + kOffHeightSources + 8 * i);
  }
  Put32(HeaderIndexCrc(header, index), header + kHeaderCrcOffset);
  if (Status s = WriteAll(temp.fd, header, kHeaderBytes, 0, temp.path); !s.ok()) return s;
  if (Status s = WriteAll(temp.fd, index.data(), index.size(), kHeaderBytes, temp.path); !s.ok()) {
    return s;
  }

  if (options.sync && fsync(temp.fd) != 0) {
    return FailedPreconditionError("cannot sync " + temp.path + ": " + ErrnoText(errno));
  }
  const int fd = temp.fd;
  temp.fd = -1;
  if (close(fd) != 0) {
    return FailedPreconditionError("cannot close " + temp.path + ": " + ErrnoText(errno));
  }
  if (rename(temp.path.c_str(), path.c_str()) != 0) {
    return FailedPreconditionError("cannot rename " + temp.path + " to " + path + ": " +
                                   ErrnoText(errno));
  }
  temp.keep = true;
  if (options.sync) {
    // The rename is durable only once the directory entry is.
    const int dir = open(DirectoryOf(path).c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (dir >= 0) {
      fsync(dir);
      close(dir);
    }
  }
  return stats;
}

StatusOr<std::shared_ptr<MapPackReader>> MapPackReader::Open(const std::string& path) {
  const std::string name = "map pack " + path;
  std::shared_ptr<MapPackReader> reader(new MapPackReader());
  reader->path_ = path;
  reader->fd_ = open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (reader->fd_ < 0) {
    const int err = errno;
    if (err == ENOENT) return NotFoundError(name + ": no such file");
    return FailedPreconditionError("cannot open " + name + ": " + ErrnoText(err));
  }
  struct stat st {};
  if (fstat(reader->fd_, &st) != 0) {
    return FailedPreconditionError("cannot stat " + name + ": " + ErrnoText(errno));
  }
  if (!S_ISREG(st.st_mode)) return InvalidArgumentError(name + " is not a regular file");
  const auto size = static_cast<uint64_t>(st.st_size);
  reader->file_bytes_ = size;
  if (size == 0) return DataLossError(name + " is empty (0 bytes)");

  char header[kHeaderBytes] = {};
  size_t got = 0;
  if (Status s = ReadAll(reader->fd_, header, kHeaderBytes, 0, &got); !s.ok()) {
    return DataLossError("cannot read " + name + ": " + s.message());
  }
  // Magic first (is this a pack at all?), then the version (can this build read it?), and only
  // then the rest, whose layout the version defines.
  const size_t magic_bytes = std::min(got, sizeof(kMagic));
  if (std::memcmp(header, kMagic, magic_bytes) != 0) {
    return InvalidArgumentError(name + " is not a citypose map pack (bad magic)");
  }
  if (got < kOffVersion + 4) {
    return DataLossError(name + " is truncated: " + std::to_string(size) +
                         " bytes, shorter than the " + std::to_string(kHeaderBytes) +
                         "-byte header");
  }
  const uint32_t version = Get32(header + kOffVersion);
  if (version != kMapPackFormatVersion) {
    return FailedPreconditionError(
        name + " has format version " + std::to_string(version) + "; this build reads version " +
        std::to_string(kMapPackFormatVersion) + " (rebuild the pack with this citypose-mapbuild)");
  }
  if (got < kHeaderBytes) {
    return DataLossError(name + " is truncated: " + std::to_string(size) +
                         " bytes, shorter than the " + std::to_string(kHeaderBytes) +
                         "-byte header");
  }
  const uint64_t recorded_size = Get64(header + kOffFileBytes);
  if (recorded_size != size) {
    return DataLossError(name + (size < recorded_size ? " is truncated" : " has trailing data") +
                         ": the header records " + std::to_string(recorded_size) +
                         " bytes, the file has " + std::to_string(size));
  }
  const uint64_t num_tiles = Get64(header + kOffNumTiles);
  const uint64_t index_offset = Get64(header + kOffIndexOffset);
  if (Get32(header + kOffHeaderBytes) != kHeaderBytes || index_offset != kHeaderBytes ||
      num_tiles > (size - kHeaderBytes) / kIndexEntryBytes) {
    return DataLossError(name + " is damaged: the header's section sizes do not fit the file");
  }
  std::string index(num_tiles * kIndexEntryBytes, '\0');
  if (Status s = ReadAll(reader->fd_, index.data(), index.size(), kHeaderBytes, &got);
      !s.ok() || got != index.size()) {
    return DataLossError("cannot read the index of " + name);
  }
  const uint32_t stored_crc = Get32(header + kHeaderCrcOffset);
  const uint32_t crc = HeaderIndexCrc(header, index);
  if (crc != stored_crc) {
    return DataLossError(name + " is damaged: header/index checksum mismatch (stored " +
                         Hex(stored_crc) + ", computed " + Hex(crc) + ")");
  }

  // The checksum matched, so what follows can only fail for a pack written wrongly (or
  // maliciously): still check everything that decides where reads go.
  const uint32_t zoom = Get32(header + kOffZoom);
  const uint64_t payload_offset = Get64(header + kOffPayloadOffset);
  const uint64_t payload_bytes = Get64(header + kOffPayloadBytes);
  if (zoom > static_cast<uint32_t>(kMaxTileZoom)) {
    return DataLossError(name + " is damaged: zoom " + std::to_string(zoom));
  }
  if (Get32(header + kOffCodecFormat) != kTileCodecFormat) {
    return FailedPreconditionError(name + " uses tile format " +
                                   std::to_string(Get32(header + kOffCodecFormat)) +
                                   "; this build reads " + std::to_string(kTileCodecFormat));
  }
  if (payload_offset != kHeaderBytes + index.size() || payload_bytes != size - payload_offset) {
    return DataLossError(name + " is damaged: the payload section does not match the file");
  }
  reader->index_.resize(num_tiles);
  reader->tile_ids_.resize(num_tiles);
  for (size_t i = 0; i < num_tiles; ++i) {
    const char* e = index.data() + i * kIndexEntryBytes;
    IndexEntry& entry = reader->index_[i];
    entry = {Get64(e), Get64(e + 8), Get32(e + 16), Get32(e + 20)};
    const TileId id = TileId::FromKey(entry.key);
    const std::string tile = "index entry " + std::to_string(i) + " (tile " + id.ToString() + ")";
    if (static_cast<uint32_t>(id.z) != zoom || id.Key() != entry.key || (id.x >> id.z) != 0 ||
        (id.y >> id.z) != 0) {
      return DataLossError(name + " is damaged: " + tile + " is not a zoom-" +
                           std::to_string(zoom) + " tile");
    }
    if (i > 0 && entry.key <= reader->index_[i - 1].key) {
      return DataLossError(name + " is damaged: " + tile + " is out of order");
    }
    if (entry.size == 0 || entry.offset < payload_offset || entry.offset > size ||
        entry.size > size - entry.offset) {
      return DataLossError(name + " is damaged: " + tile + " points at bytes [" +
                           std::to_string(entry.offset) + ", +" + std::to_string(entry.size) +
                           ") outside the payload section [" + std::to_string(payload_offset) +
                           ", " + std::to_string(size) + ")");
    }
    reader->tile_ids_[i] = id;
  }

  MapSummary& summary = reader->summary_;
  summary.zoom = static_cast<int>(zoom);
  summary.num_buildings = Get64(header + kOffNumBuildings);
  summary.num_tiles = num_tiles;
  summary.bounds = {std::bit_cast<double>(Get64(header + kOffBounds)),
                    std::bit_cast<double>(Get64(header + kOffBounds + 8)),
                    std::bit_cast<double>(Get64(header + kOffBounds + 16)),
                    std::bit_cast<double>(Get64(header + kOffBounds + 24))};
  for (int i = 0; i < kNumHeightSources; ++i) {
    summary.height_sources[static_cast<size_t>(i)] = Get64(header + kOffHeightSources + 8 * i);
  }
  reader->num_building_refs_ = Get64(header + kOffNumRefs);
  return reader;
}

MapPackReader::~MapPackReader() {
  if (fd_ >= 0) close(fd_);
}

const MapPackReader::IndexEntry* MapPackReader::Find(const TileId& id) const {
  const uint64_t key = id.Key();
  auto it = std::lower_bound(index_.begin(), index_.end(), key,
                             [](const IndexEntry& e, uint64_t k) { return e.key < k; });
  return it != index_.end() && it->key == key ? &*it : nullptr;
}

bool MapPackReader::HasTile(const TileId& id) const { return Find(id) != nullptr; }

StatusOr<std::shared_ptr<const Tile>> MapPackReader::LoadTile(const TileId& id) const {
  const IndexEntry* entry = Find(id);
  if (entry == nullptr) return NotFoundError("no buildings in tile " + id.ToString());
  const std::string name = "map pack " + path_ + ": tile " + id.ToString();
  std::string bytes(entry->size, '\0');
  size_t got = 0;
  if (Status s = ReadAll(fd_, bytes.data(), bytes.size(), entry->offset, &got); !s.ok()) {
    return DataLossError(name + ": read failed: " + s.message());
  }
  if (got != bytes.size()) {
    return DataLossError(name + ": file shrank after opening (read " + std::to_string(got) +
                         " of " + std::to_string(bytes.size()) + " bytes)");
  }
  const uint32_t crc = Crc32(0, bytes.data(), bytes.size());
  if (crc != entry->crc) {
    return DataLossError(name + ": payload checksum mismatch (stored " + Hex(entry->crc) +
                         ", computed " + Hex(crc) + ")");
  }
  StatusOr<Tile> tile = DecodeTile(bytes);
  if (!tile.ok()) return DataLossError(name + ": " + tile.status().message());
  if (tile->id != id) {
    return DataLossError(name + ": payload holds tile " + tile->id.ToString());
  }
  return std::shared_ptr<const Tile>(std::make_shared<Tile>(std::move(*tile)));
}

Status MapPackReader::VerifyAllTiles() const {
  for (const TileId& id : tile_ids_) {
    StatusOr<std::shared_ptr<const Tile>> tile = LoadTile(id);
    if (!tile.ok()) return tile.status();
  }
  return Status::Ok();
}

}  // namespace citypose
