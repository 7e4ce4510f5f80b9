#include "core/synth/scene_renderer.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <utility>

#include "core/geo/planar.h"
#include "core/synth/random.h"

namespace citypose {
namespace {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Rgb = Eigen::Vector3f;

constexpr float kInf = std::numeric_limits<float>::infinity();

// ---------------------------------------------------------------------------------------------
// Deterministic randomness: integer hashes (stable across platforms, unlike std distributions).

inline uint32_t Mix32(uint32_t x) {
  x ^= x >> 16;
  x *= 0x7feb352dU;
  x ^= x >> 15;
  x *= 0x846ca68bU;
  x ^= x >> 16;
  return x;
}
inline uint32_t Hash(uint32_t a, uint32_t b) { return Mix32(a ^ Mix32(b + 0x9e3779b9U)); }
inline uint32_t Hash(uint32_t a, uint32_t b, uint32_t c) { return Hash(Hash(a, b), c); }
inline uint32_t Hash(uint32_t a, uint32_t b, uint32_t c, uint32_t d) {
  return Hash(Hash(a, b, c), d);
}
inline float Unit(uint32_t h) { return static_cast<float>(h >> 8) * (1.0f / 16777216.0f); }

using synth::Rng;

inline float Smooth(float t) { return t * t * (3.0f - 2.0f * t); }

inline float Lattice2(int x, int y, uint32_t seed) {
  return Unit(Hash(static_cast<uint32_t>(x), static_cast<uint32_t>(y), seed));
}
float ValueNoise2(double x, double y, uint32_t seed) {
  const double fx = std::floor(x), fy = std::floor(y);
  const int ix = static_cast<int>(fx), iy = static_cast<int>(fy);
  const float tx = Smooth(static_cast<float>(x - fx)), ty = Smooth(static_cast<float>(y - fy));
  const float a = Lattice2(ix, iy, seed), b = Lattice2(ix + 1, iy, seed);
  const float c = Lattice2(ix, iy + 1, seed), d = Lattice2(ix + 1, iy + 1, seed);
  return (a + (b - a) * tx) + ((c + (d - c) * tx) - (a + (b - a) * tx)) * ty;
}
// Fractal noise in [0, 1]; octaves finer than `min_period` (same units as x) are replaced by
// their mean so the pattern does not alias at a distance.
float Fbm2(double x, double y, int octaves, uint32_t seed, double footprint = 0.0) {
  float sum = 0.0f, amp = 0.5f, norm = 0.0f;
  double f = 1.0;
  for (int o = 0; o < octaves; ++o) {
    const float fade = std::clamp(static_cast<float>(2.0 - footprint * f * 2.0), 0.0f, 1.0f);
    const float n =
        fade > 0 ? ValueNoise2(x * f, y * f, seed + static_cast<uint32_t>(o) * 1013u) : 0.5f;
    sum += amp * (fade * n + (1.0f - fade) * 0.5f);
    norm += amp;
    amp *= 0.5f;
    f *= 2.03;
  }
  return sum / norm;
}
float ValueNoise3(double x, double y, double z, uint32_t seed) {
  const double fx = std::floor(x), fy = std::floor(y), fz = std::floor(z);
  const int ix = static_cast<int>(fx), iy = static_cast<int>(fy), iz = static_cast<int>(fz);
  const float tx = Smooth(static_cast<float>(x - fx)), ty = Smooth(static_cast<float>(y - fy)),
              tz = Smooth(static_cast<float>(z - fz));
  auto l = [&](int dx, int dy, int dz) {
    return Unit(Hash(static_cast<uint32_t>(ix + dx), static_cast<uint32_t>(iy + dy),
                     static_cast<uint32_t>(iz + dz), seed));
  };
  auto lerp = [](float a, float b, float t) { return a + (b - a) * t; };
  const float x00 = lerp(l(0, 0, 0), l(1, 0, 0), tx), x10 = lerp(l(0, 1, 0), l(1, 1, 0), tx);
  const float x01 = lerp(l(0, 0, 1), l(1, 0, 1), tx), x11 = lerp(l(0, 1, 1), l(1, 1, 1), tx);
  return lerp(lerp(x00, x10, ty), lerp(x01, x11, ty), tz);
}
float Fbm3(const Vec3& p, int octaves, uint32_t seed) {
  float sum = 0.0f, amp = 0.5f, norm = 0.0f;
  double f = 1.0;
  for (int o = 0; o < octaves; ++o) {
    sum += amp * ValueNoise3(p.x() * f, p.y() * f, p.z() * f, seed + static_cast<uint32_t>(o));
    norm += amp;
    amp *= 0.5f;
    f *= 2.1;
  }
  return sum / norm;
}

// Integral from -inf to x of the indicator of [start + k*period, start + k*period + width) for
// k in [0, n) (n < 0: all integers k). Differences of it box-filter a window grid exactly over
// a pixel footprint, which is what keeps distant façades from aliasing.
double PulseIntegral(double x, double start, double period, double width, int n) {
  const double xr = x - start;
  if (n >= 0 && xr <= 0) return 0.0;
  const double k = std::floor(xr / period);
  if (n >= 0 && k >= n) return n * width;
  return k * width + std::min(xr - k * period, width);
}
double PulseCoverage(double x, double half_footprint, double start, double period, double width,
                     int n) {
  if (n == 0 || period <= 0) return 0.0;
  if (half_footprint < 1e-4) {
    const double xr = x - start;
    const double k = std::floor(xr / period);
    if (n >= 0 && (k < 0 || k >= n)) return 0.0;
    return xr - k * period < width ? 1.0 : 0.0;
  }
  return (PulseIntegral(x + half_footprint, start, period, width, n) -
          PulseIntegral(x - half_footprint, start, period, width, n)) /
         (2.0 * half_footprint);
}
// Box-filtered indicator of one interval [a, b].
double IntervalCoverage(double x, double half_footprint, double a, double b) {
  if (half_footprint < 1e-4) return x >= a && x <= b ? 1.0 : 0.0;
  const double lo = std::max(a, x - half_footprint), hi = std::min(b, x + half_footprint);
  return std::max(0.0, hi - lo) / (2.0 * half_footprint);
}
inline bool InPulse(double x, double start, double period, double width, int n) {
  return PulseCoverage(x, 0.0, start, period, width, n) > 0.5;
}
inline int PulseIndex(double x, double start, double period, int n) {
  const int k = static_cast<int>(std::floor((x - start) / period));
  return n > 0 ? std::clamp(k, 0, n - 1) : k;
}

inline Rgb Mix(const Rgb& a, const Rgb& b, double t) {
  const float f = static_cast<float>(std::clamp(t, 0.0, 1.0));
  return a * (1.0f - f) + b * f;
}
inline Rgb FromCv(const cv::Vec3f& v) { return Rgb(v[0], v[1], v[2]); }

// ---------------------------------------------------------------------------------------------
// Per-scene lighting and per-building style.

struct Lighting {
  Vec3 sun = Vec3(0.3, 0.5, 0.8).normalized();  // towards the sun
  float sun_strength = 0.6f;
  float ambient = 0.5f;
  Rgb sun_colour = Rgb(1.0f, 0.96f, 0.88f);
  Rgb zenith = Rgb(0.36f, 0.55f, 0.85f);
  Rgb horizon = Rgb(0.78f, 0.84f, 0.9f);
  float cloud_cover = 0.3f;
  Rgb cloud_colour = Rgb(0.95f, 0.95f, 0.96f);
  double haze_m = 2000.0;
  uint32_t seed = 0;
  int sky_patch = -1;
  double sky_patch_scale = 1.0;
  int ground_patch = -1;
  Rgb asphalt = Rgb(0.3f, 0.3f, 0.31f);
  Rgb sidewalk = Rgb(0.62f, 0.6f, 0.57f);
  bool yellow_lines = true;
};

Lighting SampleLighting(Rng& rng, const TextureLibrary* textures) {
  Lighting l;
  l.seed = static_cast<uint32_t>(rng.Next());
  const double az = rng.Uniform(0, 2 * std::numbers::pi);
  const double el = rng.Uniform(0.25, 1.05);
  l.sun = Vec3(std::cos(el) * std::sin(az), std::cos(el) * std::cos(az), std::sin(el));
  const bool overcast = rng.Chance(0.3);
  if (overcast) {
    l.sun_strength = static_cast<float>(rng.Uniform(0.05, 0.18));
    l.ambient = static_cast<float>(rng.Uniform(0.68, 0.8));
    const float g = static_cast<float>(rng.Uniform(0.68, 0.82));
    l.zenith = Rgb(g * 0.95f, g * 0.97f, g);
    l.horizon = Rgb(g + 0.08f, g + 0.08f, g + 0.08f);
    l.cloud_cover = static_cast<float>(rng.Uniform(0.6, 0.9));
    l.cloud_colour = Rgb(g + 0.1f, g + 0.1f, g + 0.11f);
  } else {
    l.sun_strength = static_cast<float>(rng.Uniform(0.45, 0.7));
    l.ambient = static_cast<float>(rng.Uniform(0.42, 0.56));
    const float b = static_cast<float>(rng.Uniform(-0.06, 0.06));
    l.zenith = Rgb(0.30f + b, 0.50f + b, 0.84f);
    l.horizon = Rgb(0.74f + b, 0.81f + b, 0.9f);
    l.cloud_cover = static_cast<float>(rng.Uniform(0.0, 0.55));
  }
  l.haze_m = rng.Uniform(900, 3000);
  if (textures != nullptr && !textures->sky_colours.empty() && rng.Chance(0.7)) {
    const SkyColours& s = textures->sky_colours[rng.Next() % textures->sky_colours.size()];
    l.zenith = FromCv(s.zenith);
    l.horizon = FromCv(s.horizon);
  }
  if (textures != nullptr && !textures->skies.empty() && rng.Chance(0.5)) {
    l.sky_patch = static_cast<int>(rng.Next() % textures->skies.size());
    l.sky_patch_scale = rng.Uniform(0.7, 1.4);
  }
  if (textures != nullptr && !textures->grounds.empty()) {
    l.ground_patch = static_cast<int>(rng.Next() % textures->grounds.size());
  }
  const float a = static_cast<float>(rng.Uniform(0.24, 0.36));
  l.asphalt = Rgb(a, a, a * 1.03f);
  const float s = static_cast<float>(rng.Uniform(0.52, 0.68));
  l.sidewalk = Rgb(s, s * 0.97f, s * 0.93f);
  l.yellow_lines = rng.Chance(0.6);
  return l;
}

enum class Material : uint8_t { kPlaster, kBrick, kConcrete, kGlass };

struct FacadeStyle {
  Material material = Material::kPlaster;
  Rgb wall = Rgb::Constant(0.7f), trim = Rgb::Constant(0.8f), frame = Rgb::Constant(0.9f),
      mortar = Rgb::Constant(0.65f);
  double storey_m = 3.2;
  double ground_m = 4.2;
  bool shop = false;
  double shop_unit_m = 6.0;
  double win_w = 1.2, win_h = 1.6, spacing = 3.0, sill = 0.9, frame_m = 0.09;
  double cornice_m = 0.6;
  bool ledges = false;
  bool mullion = true;
  // Photo textures (TextureLibrary): wall material and up to two window crops; -1 = none.
  int photo_wall = -1;
  double photo_wall_m_per_px = 0.012;
  std::array<int, 2> photo_windows = {-1, -1};
  Rgb photo_tint = Rgb(1, 1, 1);
  uint32_t seed = 0;
};

FacadeStyle MakeStyle(const ExtrudedBuilding& b, const TextureLibrary* textures,
                      double photo_probability) {
  FacadeStyle s;
  s.seed = b.appearance_seed;
  Rng rng(b.appearance_seed);
  const double height = b.height_m - b.min_height_m;
  const double r = rng.Uniform();
  if (b.height_m > 30 && r < 0.3) {
    s.material = Material::kGlass;
  } else if (r < 0.45) {
    s.material = Material::kBrick;
  } else if (r < 0.85) {
    s.material = Material::kPlaster;
  } else {
    s.material = Material::kConcrete;
  }
  static const std::array<Rgb, 4> kBrick = {Rgb(0.55f, 0.27f, 0.2f), Rgb(0.62f, 0.34f, 0.25f),
                                            Rgb(0.43f, 0.23f, 0.19f), Rgb(0.52f, 0.38f, 0.3f)};
  static const std::array<Rgb, 9> kPlaster = {
      Rgb(0.82f, 0.74f, 0.6f),  Rgb(0.88f, 0.84f, 0.74f), Rgb(0.72f, 0.72f, 0.7f),
      Rgb(0.8f, 0.62f, 0.4f),   Rgb(0.74f, 0.79f, 0.72f), Rgb(0.9f, 0.89f, 0.86f),
      Rgb(0.84f, 0.69f, 0.64f), Rgb(0.64f, 0.58f, 0.52f), Rgb(0.78f, 0.7f, 0.55f)};
  const float v = static_cast<float>(rng.Uniform(0.92, 1.08));
  switch (s.material) {
    case Material::kBrick:
      s.wall = kBrick[rng.Next() % kBrick.size()] * v;
      s.mortar = Rgb(0.68f, 0.65f, 0.6f);
      break;
    case Material::kPlaster:
      s.wall = kPlaster[rng.Next() % kPlaster.size()] * v;
      break;
    case Material::kConcrete: {
      const float g = static_cast<float>(rng.Uniform(0.5, 0.7));
      s.wall = Rgb(g, g * 0.99f, g * 0.96f);
      break;
    }
    case Material::kGlass:
      s.wall = Rgb(0.35f, 0.4f, 0.44f) * v;
      break;
  }
  const double t = rng.Uniform();
  s.trim = t < 0.5 ? Rgb(0.86f, 0.84f, 0.8f) : (t < 0.8 ? s.wall * 0.8f : s.wall * 1.12f);
  const double f = rng.Uniform();
  s.frame = f < 0.5 ? Rgb(0.9f, 0.9f, 0.88f)
                    : (f < 0.75 ? Rgb(0.18f, 0.18f, 0.19f) : Rgb(0.35f, 0.25f, 0.18f));
  s.storey_m = rng.Uniform(2.9, 3.6);
  s.ground_m = std::min(height, rng.Uniform(3.6, 4.8));
  s.shop = b.min_height_m < 0.5 && rng.Chance(0.6);
  s.shop_unit_m = rng.Uniform(4.5, 8.0);
  s.win_w = rng.Uniform(0.9, 1.6);
  s.win_h = std::min(s.storey_m - 0.9, rng.Uniform(1.3, 2.0));
  s.spacing = s.win_w + rng.Uniform(0.8, 2.2);
  s.sill = std::max(0.5, (s.storey_m - s.win_h) * rng.Uniform(0.45, 0.65));
  s.frame_m = rng.Uniform(0.06, 0.14);
  s.cornice_m = rng.Uniform(0.3, 1.0);
  s.ledges = rng.Chance(0.4);
  s.mullion = rng.Chance(0.6);
  if (s.material == Material::kGlass) {
    s.storey_m = rng.Uniform(3.4, 4.0);
    s.spacing = rng.Uniform(1.4, 1.8);
    s.win_w = s.spacing - 0.12;
    s.win_h = s.storey_m - 0.5;
    s.sill = 0.25;
    s.frame_m = 0.05;
    s.frame = Rgb(0.25f, 0.27f, 0.3f);
    s.ledges = false;
    s.mullion = false;
  }
  if (textures != nullptr && rng.Chance(photo_probability)) {
    s.photo_tint = Rgb(static_cast<float>(rng.Uniform(0.92, 1.08)),
                       static_cast<float>(rng.Uniform(0.94, 1.06)),
                       static_cast<float>(rng.Uniform(0.92, 1.08)));
    if (!textures->walls.empty() && s.material != Material::kGlass && rng.Chance(0.8)) {
      s.photo_wall = static_cast<int>(rng.Below(textures->walls.size()));
      s.photo_wall_m_per_px = rng.Uniform(0.008, 0.016);
      const cv::Vec3f m = textures->walls[s.photo_wall].mean;
      s.wall = Rgb(m[0], m[1], m[2]).cwiseProduct(s.photo_tint);
      s.trim = s.wall * (rng.Chance(0.5) ? 0.8f : 1.15f);
    }
    if (!textures->windows.empty()) {
      s.photo_windows[0] = static_cast<int>(rng.Below(textures->windows.size()));
      s.photo_windows[1] = rng.Chance(0.5) ? static_cast<int>(rng.Below(textures->windows.size()))
                                           : s.photo_windows[0];
    }
  }
  return s;
}

// ---------------------------------------------------------------------------------------------
// Geometry pass.

enum class Kind : uint8_t {
  kSky,
  kGround,
  kWall,
  kRoof,
  kUnderside,
  kTrunk,
  kCrown,
  kPerson,
  kCar,
  kPole,
};

struct Fragment {
  float depth = kInf;
  float u = 0, v = 0;            // surface coordinates (wall: along, height; ground: x, y)
  float nx = 0, ny = 0, nz = 1;  // world normal for curved objects
  uint32_t id = 0;
  Kind kind = Kind::kSky;
  uint8_t part = 0;
};

struct RayFrame {
  Vec3 d00, du, dv, c;
  Vec3 Ray(int x, int y) const { return d00 + x * du + y * dv; }
};

RayFrame MakeRayFrame(const CameraPose& pose, const PinholeCamera& cam) {
  const Eigen::Matrix3d& r = pose.world_from_cam;
  RayFrame f;
  f.du = r.col(0) / cam.fx;
  f.dv = r.col(1) / cam.fy;
  f.d00 = r.col(2) - cam.cx * f.du - cam.cy * f.dv;
  f.c = pose.cam_in_world;
  return f;
}

struct PixelBox {
  int x0 = 0, y0 = 0, x1 = -1, y1 = -1;
  bool empty() const { return x1 < x0 || y1 < y0; }
};

// Pixel box (one pixel of margin, clamped to the image) of camera-frame points all in front.
PixelBox PixelBoxOf(const std::vector<Vec3>& points_in_cam, const PinholeCamera& cam) {
  double umin = 1e18, umax = -1e18, vmin = 1e18, vmax = -1e18;
  for (const Vec3& p : points_in_cam) {
    const double u = cam.fx * p.x() / p.z() + cam.cx;
    const double v = cam.fy * p.y() / p.z() + cam.cy;
    umin = std::min(umin, u);
    umax = std::max(umax, u);
    vmin = std::min(vmin, v);
    vmax = std::max(vmax, v);
  }
  PixelBox box;
  box.x0 = static_cast<int>(std::max(0.0, std::floor(umin) - 1));
  box.x1 = static_cast<int>(std::min(cam.width - 1.0, std::ceil(umax) + 1));
  box.y0 = static_cast<int>(std::max(0.0, std::floor(vmin) - 1));
  box.y1 = static_cast<int>(std::min(cam.height - 1.0, std::ceil(vmax) + 1));
  return box;
}

// Clips a polygon (camera coordinates) to z >= near and returns the bounding box of its
// projection, grown by a pixel so every pixel centre whose ray meets the polygon is inside.
PixelBox ProjectedBox(const std::vector<Vec3>& poly, const PinholeCamera& cam, double near) {
  std::vector<Vec3> clipped;
  for (size_t i = 0; i < poly.size(); ++i) {
    const Vec3& p = poly[i];
    const Vec3& q = poly[(i + 1) % poly.size()];
    const bool pin = p.z() >= near, qin = q.z() >= near;
    if (pin) clipped.push_back(p);
    if (pin != qin) clipped.push_back(p + (q - p) * ((near - p.z()) / (q.z() - p.z())));
  }
  PixelBox box;
  if (clipped.empty()) return box;
  return PixelBoxOf(clipped, cam);
}

// Box of an axis-aligned world box; the whole image when any corner is behind the camera
// (only objects straddling the camera plane, rare and cheap to over-cover).
PixelBox ProjectedAabb(const Vec3& lo, const Vec3& hi, const CameraPose& pose,
                       const PinholeCamera& cam, double near) {
  std::vector<Vec3> pts;
  bool behind = false;
  bool any_front = false;
  for (int i = 0; i < 8; ++i) {
    const Vec3 w((i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(), (i & 4) ? hi.z() : lo.z());
    const Vec3 p = pose.CamFromWorld(w);
    if (p.z() < near) {
      behind = true;
    } else {
      any_front = true;
    }
    pts.push_back(p);
  }
  PixelBox box;
  if (!any_front) return box;
  if (behind) return PixelBox{0, 0, cam.width - 1, cam.height - 1};
  return PixelBoxOf(pts, cam);
}

// Ray (c + t d) against the box [lo, hi] in a frame where the box is axis aligned. Returns the
// entry t and the entry face's axis-normal (in that frame) when the ray starts outside.
std::optional<std::pair<double, Vec3>> RayBox(const Vec3& c, const Vec3& d, const Vec3& lo,
                                              const Vec3& hi) {
  double t0 = -1e18, t1 = 1e18;
  Vec3 normal = Vec3::Zero();
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-12) {
      if (c[k] < lo[k] || c[k] > hi[k]) return std::nullopt;
      continue;
    }
    double a = (lo[k] - c[k]) / d[k], b = (hi[k] - c[k]) / d[k];
    double sign = -1.0;
    if (a > b) {
      std::swap(a, b);
      sign = 1.0;
    }
    if (a > t0) {
      t0 = a;
      normal = Vec3::Zero();
      normal[k] = sign;
    }
    t1 = std::min(t1, b);
    if (t0 > t1) return std::nullopt;
  }
  if (t0 <= 0) return std::nullopt;
  return std::pair{t0, normal};
}

// Clutter primitives in an object's frame, each inscribed in its box [lo, hi]: the box itself,
// the vertical elliptic cylinder, or the ellipsoid.
struct Shape {
  enum Type : uint8_t { kBox, kCylinder, kEllipsoid } type;
  Vec3 lo, hi;
  uint8_t part;

  // Entry distance and outward normal (object frame) of the ray c + t d, camera outside.
  std::optional<std::pair<double, Vec3>> Intersect(const Vec3& c, const Vec3& d) const {
    if (type == kBox) return RayBox(c, d, lo, hi);
    const Vec3 mid = 0.5 * (lo + hi), half = 0.5 * (hi - lo);
    if (type == kEllipsoid) {
      const Vec3 o = (c - mid).cwiseQuotient(half), ds = d.cwiseQuotient(half);
      const double a = ds.squaredNorm(), b = 2 * ds.dot(o), cc = o.squaredNorm() - 1;
      const double disc = b * b - 4 * a * cc;
      if (disc < 0) return std::nullopt;
      const double t = (-b - std::sqrt(disc)) / (2 * a);
      if (t <= 0) return std::nullopt;
      const Vec3 q = (o + t * ds).cwiseQuotient(half);
      return std::pair{t, q.normalized()};
    }
    const Eigen::Vector2d o = (c - mid).head<2>().cwiseQuotient(half.head<2>());
    const Eigen::Vector2d ds = d.head<2>().cwiseQuotient(half.head<2>());
    std::optional<std::pair<double, Vec3>> best;
    const double a = ds.squaredNorm();
    if (a > 1e-12) {
      const double b = 2 * ds.dot(o), cc = o.squaredNorm() - 1;
      const double disc = b * b - 4 * a * cc;
      if (disc >= 0) {
        const double t = (-b - std::sqrt(disc)) / (2 * a);
        const double z = c.z() + t * d.z();
        if (t > 0 && z >= lo.z() && z <= hi.z()) {
          const Eigen::Vector2d q = (o + t * ds).cwiseQuotient(half.head<2>());
          best = std::pair{t, Vec3(q.x(), q.y(), 0).normalized()};
        }
      }
    }
    // Top cap, seen from above.
    if (!best && d.z() < 0 && c.z() > hi.z()) {
      const double t = (hi.z() - c.z()) / d.z();
      if ((o + t * ds).squaredNorm() <= 1) best = std::pair{t, Vec3::UnitZ()};
    }
    return best;
  }
};

class GeometryPass {
 public:
  GeometryPass(const SceneGeometry& g, const CameraPose& pose, const PinholeCamera& cam,
               double near)
      : g_(g),
        pose_(pose),
        cam_(cam),
        near_(near),
        rays_(MakeRayFrame(pose, cam)),
        frags_(static_cast<size_t>(cam.width) * cam.height) {}

  std::vector<Fragment>& fragments() { return frags_; }
  Fragment& At(int x, int y) { return frags_[static_cast<size_t>(y) * cam_.width + x]; }

  void GroundAndSky() {
    const double cz = rays_.c.z();
    for (int y = 0; y < cam_.height; ++y) {
      for (int x = 0; x < cam_.width; ++x) {
        const Vec3 d = rays_.Ray(x, y);
        Fragment& f = At(x, y);
        if (d.z() < -1e-9 && cz > 0) {
          const double t = -cz / d.z();
          f.depth = static_cast<float>(t);
          f.kind = Kind::kGround;
          f.u = static_cast<float>(rays_.c.x() + t * d.x());
          f.v = static_cast<float>(rays_.c.y() + t * d.y());
        }
      }
    }
  }

  void Walls(const std::vector<uint32_t>& candidates) {
    const Vec2 c2 = rays_.c.head<2>();
    std::vector<Vec3> poly(4);
    for (uint32_t wi : candidates) {
      const SceneWall& w = g_.walls()[wi];
      const double side = w.normal.dot(c2 - w.a);
      if (side <= 1e-9) continue;  // the camera sees the wall's back: hidden by its building
      poly[0] = pose_.CamFromWorld(Vec3(w.a.x(), w.a.y(), w.z0));
      poly[1] = pose_.CamFromWorld(Vec3(w.b.x(), w.b.y(), w.z0));
      poly[2] = pose_.CamFromWorld(Vec3(w.b.x(), w.b.y(), w.z1));
      poly[3] = pose_.CamFromWorld(Vec3(w.a.x(), w.a.y(), w.z1));
      const PixelBox box = ProjectedBox(poly, cam_, near_);
      if (box.empty()) continue;
      for (int y = box.y0; y <= box.y1; ++y) {
        for (int x = box.x0; x <= box.x1; ++x) {
          const Vec3 d = rays_.Ray(x, y);
          const double nd = w.normal.x() * d.x() + w.normal.y() * d.y();
          if (nd >= -1e-12) continue;
          const double t = -side / nd;
          Fragment& f = At(x, y);
          if (t >= f.depth || t < near_) continue;
          const double z = rays_.c.z() + t * d.z();
          if (z < w.z0 || z > w.z1) continue;
          const double s = (c2 + t * d.head<2>() - w.a).dot(w.direction);
          if (s < 0 || s > w.length_m) continue;
          f.depth = static_cast<float>(t);
          f.kind = Kind::kWall;
          f.id = wi;
          f.u = static_cast<float>(s);
          f.v = static_cast<float>(z);
        }
      }
    }
  }

  // Tops below the camera (roofs) and bottoms above it (raised parts, arcades).
  void HorizontalFaces(const std::vector<uint32_t>& buildings) {
    const double cz = rays_.c.z();
    for (uint32_t bi : buildings) {
      const ExtrudedBuilding& b = g_.model().buildings[bi];
      for (int face = 0; face < 2; ++face) {
        const double h = face == 0 ? b.height_m : b.min_height_m;
        if (face == 0 && !(h < cz)) continue;
        if (face == 1 && !(h > cz)) continue;
        std::vector<Vec3> poly;
        for (const Vec2& p : b.rings[0]) poly.push_back(pose_.CamFromWorld(Vec3(p.x(), p.y(), h)));
        const PixelBox box = ProjectedBox(poly, cam_, near_);
        if (box.empty()) continue;
        for (int y = box.y0; y <= box.y1; ++y) {
          for (int x = box.x0; x <= box.x1; ++x) {
            const Vec3 d = rays_.Ray(x, y);
            if (std::abs(d.z()) < 1e-12) continue;
            const double t = (h - cz) / d.z();
            Fragment& f = At(x, y);
            if (t < near_ || t >= f.depth) continue;
            const Vec2 p = rays_.c.head<2>() + t * d.head<2>();
            if (!PointInRings(b.rings, p)) continue;
            f.depth = static_cast<float>(t);
            f.kind = face == 0 ? Kind::kRoof : Kind::kUnderside;
            f.id = bi;
            f.u = static_cast<float>(p.x());
            f.v = static_cast<float>(p.y());
          }
        }
      }
    }
  }

  void Trees(const std::vector<TreeObject>& trees) {
    for (uint32_t ti = 0; ti < trees.size(); ++ti) {
      const TreeObject& tr = trees[ti];
      const double top = tr.trunk_height_m + 2 * tr.crown_half_height_m;
      const Vec3 lo(tr.position.x() - tr.crown_radius_m, tr.position.y() - tr.crown_radius_m, 0);
      const Vec3 hi(tr.position.x() + tr.crown_radius_m, tr.position.y() + tr.crown_radius_m, top);
      const PixelBox box = ProjectedAabb(lo, hi, pose_, cam_, near_);
      if (box.empty()) continue;
      const Vec3 centre(tr.position.x(), tr.position.y(),
                        tr.trunk_height_m + tr.crown_half_height_m);
      const Vec3 scale(tr.crown_radius_m, tr.crown_radius_m, tr.crown_half_height_m);
      struct Blob {
        Vec3 centre, scale;
      };
      std::array<Blob, 5> blobs;
      blobs[0] = {centre, scale * 0.78};
      for (int k = 1; k < 5; ++k) {
        const double a = 2 * std::numbers::pi * (k + Unit(Hash(tr.seed, k, 1)) * 0.6) / 4.0;
        const double rr = 0.42 + 0.12 * Unit(Hash(tr.seed, k, 2));
        const double dz = (Unit(Hash(tr.seed, k, 3)) - 0.45) * 0.7;
        const double sz = 0.5 + 0.12 * Unit(Hash(tr.seed, k, 4));
        blobs[k] = {centre + Vec3(scale.x() * rr * std::cos(a), scale.y() * rr * std::sin(a),
                                  scale.z() * dz),
                    scale * sz};
      }
      const Vec2 oc = rays_.c.head<2>() - tr.position;
      const double trunk_top = tr.trunk_height_m + tr.crown_half_height_m;
      for (int y = box.y0; y <= box.y1; ++y) {
        for (int x = box.x0; x <= box.x1; ++x) {
          const Vec3 d = rays_.Ray(x, y);
          Fragment& f = At(x, y);
          // Trunk: vertical cylinder.
          const Vec2 d2 = d.head<2>();
          const double a2 = d2.squaredNorm();
          if (a2 > 1e-12) {
            const double b2 = 2 * d2.dot(oc);
            const double c2 = oc.squaredNorm() - tr.trunk_radius_m * tr.trunk_radius_m;
            const double disc = b2 * b2 - 4 * a2 * c2;
            if (disc >= 0) {
              const double t = (-b2 - std::sqrt(disc)) / (2 * a2);
              const double z = rays_.c.z() + t * d.z();
              if (t > near_ && t < f.depth && z >= 0 && z <= trunk_top) {
                const Vec2 n = (oc + t * d2) / tr.trunk_radius_m;
                f.depth = static_cast<float>(t);
                f.kind = Kind::kTrunk;
                f.id = ti;
                f.u = static_cast<float>(std::atan2(n.y(), n.x()));
                f.v = static_cast<float>(z);
                f.nx = static_cast<float>(n.x());
                f.ny = static_cast<float>(n.y());
                f.nz = 0;
              }
            }
          }
          // Crown: a cluster of ellipsoids (a lumpy silhouette) with holes where the leaf noise
          // is thin; a ray through a hole may still hit leaves behind it. Far away the holes
          // close (the noise would only alias into speckles).
          const double footprint = d.norm() * f.depth / cam_.fx;
          const double hole_scale =
              std::clamp(1.0 - (std::min<double>(footprint, 1e3) - 0.08) / 0.25, 0.0, 1.0);
          double best_t = f.depth;
          Vec3 best_n = Vec3::UnitZ();
          float best_leaf = 0.5f;
          for (const Blob& b : blobs) {
            const Vec3 ob = (rays_.c - b.centre).cwiseQuotient(b.scale);
            const Vec3 ds = d.cwiseQuotient(b.scale);
            const double qa = ds.squaredNorm(), qb = 2 * ds.dot(ob), qc = ob.squaredNorm() - 1;
            const double disc = qb * qb - 4 * qa * qc;
            if (disc < 0) continue;
            const double sq = std::sqrt(disc);
            for (int side = 0; side < 2; ++side) {
              const double t = (-qb + (side == 0 ? -sq : sq)) / (2 * qa);
              if (t < near_ || t >= best_t) continue;
              const Vec3 p = rays_.c + t * d;
              const Vec3 local = (p - b.centre).cwiseQuotient(b.scale);
              const float leaf = Fbm3(p * 1.3 + Vec3(tr.seed % 97, 0, 0), 3, tr.seed);
              const double rim = std::sqrt(std::max(0.0, 1.0 - local.head<2>().squaredNorm()));
              if (leaf < (0.45 - 0.15 * rim) * hole_scale) continue;
              Vec3 n = local.cwiseQuotient(b.scale).normalized();
              const Vec3 whole = (p - centre).cwiseQuotient(scale.cwiseProduct(scale)).normalized();
              n = (0.5 * n + 0.5 * whole).normalized();
              best_t = t;
              best_n = side == 0 ? n : Vec3(-0.3 * n);
              best_leaf = leaf;
              break;
            }
          }
          if (best_t < f.depth) {
            f.depth = static_cast<float>(best_t);
            f.kind = Kind::kCrown;
            f.id = ti;
            f.u = best_leaf;
            const Vec3 p = rays_.c + best_t * d;
            f.v = static_cast<float>((p.z() - centre.z()) / scale.z());
            f.nx = static_cast<float>(best_n.x());
            f.ny = static_cast<float>(best_n.y());
            f.nz = static_cast<float>(best_n.z());
          }
        }
      }
    }
  }

  void Clutter(const std::vector<ClutterObject>& objects) {
    for (uint32_t oi = 0; oi < objects.size(); ++oi) {
      const ClutterObject& ob = objects[oi];
      // Poles' lamp arms start at the pole and reach length_m out.
      const double r = (ob.kind == ClutterKind::kPole ? ob.length_m
                                                      : 0.5 * std::hypot(ob.length_m, ob.width_m)) +
                       0.1;
      const Vec3 lo(ob.position.x() - r, ob.position.y() - r, 0);
      const Vec3 hi(ob.position.x() + r, ob.position.y() + r, ob.height_m + 0.05);
      const PixelBox box = ProjectedAabb(lo, hi, pose_, cam_, near_);
      if (box.empty()) continue;
      // Object frame: x along heading, y left, z up.
      const double ch = std::cos(ob.heading_rad), sh = std::sin(ob.heading_rad);
      auto to_local = [&](const Vec3& v) {
        return Vec3(ch * v.x() + sh * v.y(), -sh * v.x() + ch * v.y(), v.z());
      };
      auto to_world = [&](const Vec3& v) {
        return Vec3(ch * v.x() - sh * v.y(), sh * v.x() + ch * v.y(), v.z());
      };
      const Vec3 c_local = to_local(rays_.c - Vec3(ob.position.x(), ob.position.y(), 0));
      std::vector<Shape> shapes;
      const double hl = ob.length_m / 2, hw = ob.width_m / 2;
      if (ob.kind == ClutterKind::kCar) {
        const double z_belt = 0.42 * ob.height_m + 0.35;
        shapes.push_back({Shape::kBox, Vec3(-hl, -hw, 0.22), Vec3(hl, hw, z_belt), 0});
        shapes.push_back({Shape::kBox, Vec3(-0.3 * ob.length_m, -hw + 0.1, z_belt),
                          Vec3(0.2 * ob.length_m, hw - 0.1, ob.height_m), 1});
        for (int k = 0; k < 4; ++k) {
          const double wx = (k & 1 ? 1 : -1) * (hl - 0.75);
          const double wy = (k & 2 ? 1 : -1) * (hw - 0.13);
          shapes.push_back(
              {Shape::kBox, Vec3(wx - 0.32, wy - 0.13, 0), Vec3(wx + 0.32, wy + 0.14, 0.62), 2});
        }
      } else if (ob.kind == ClutterKind::kPole) {
        shapes.push_back({Shape::kCylinder, Vec3(-hw, -hw, 0), Vec3(hw, hw, ob.height_m), 0});
        shapes.push_back({Shape::kBox, Vec3(0, -0.05, ob.height_m - 0.12),
                          Vec3(ob.length_m, 0.05, ob.height_m), 1});
        shapes.push_back({Shape::kBox, Vec3(ob.length_m - 0.45, -0.14, ob.height_m - 0.22),
                          Vec3(ob.length_m, 0.14, ob.height_m - 0.05), 1});
      } else {
        const double leg = 0.48 * ob.height_m;
        const double head = 0.24;
        for (int k = 0; k < 2; ++k) {
          const double yc = (k ? 1 : -1) * hw * 0.45;
          shapes.push_back({Shape::kCylinder, Vec3(-0.08, yc - 0.075, 0),
                            Vec3(0.08, yc + 0.075, leg + 0.05), 0});
        }
        shapes.push_back({Shape::kCylinder, Vec3(-hl * 0.7, -hw * 0.8, leg),
                          Vec3(hl * 0.7, hw * 0.8, ob.height_m - head + 0.02), 1});
        for (int k = 0; k < 2; ++k) {  // arms
          const double yc = (k ? 1 : -1) * (hw * 0.8 + 0.04);
          shapes.push_back({Shape::kCylinder, Vec3(-0.05, yc - 0.05, leg + 0.05),
                            Vec3(0.05, yc + 0.05, ob.height_m - head - 0.05), 1});
        }
        shapes.push_back({Shape::kEllipsoid, Vec3(-0.1, -0.09, ob.height_m - head),
                          Vec3(0.1, 0.09, ob.height_m), 2});
      }
      const Kind kind = ob.kind == ClutterKind::kCar
                            ? Kind::kCar
                            : (ob.kind == ClutterKind::kPole ? Kind::kPole : Kind::kPerson);
      for (int y = box.y0; y <= box.y1; ++y) {
        for (int x = box.x0; x <= box.x1; ++x) {
          const Vec3 d = to_local(rays_.Ray(x, y));
          Fragment& f = At(x, y);
          for (const Shape& shape : shapes) {
            const auto hit = shape.Intersect(c_local, d);
            if (!hit || hit->first < near_ || hit->first >= f.depth) continue;
            const Vec3 n = to_world(hit->second);
            const Vec3 p = c_local + hit->first * d;
            f.depth = static_cast<float>(hit->first);
            f.kind = kind;
            f.id = oi;
            f.part = shape.part;
            f.u = static_cast<float>(p.x());
            f.v = static_cast<float>(p.z());
            f.nx = static_cast<float>(n.x());
            f.ny = static_cast<float>(n.y());
            f.nz = static_cast<float>(n.z());
          }
        }
      }
    }
  }

  const RayFrame& rays() const { return rays_; }

 private:
  const SceneGeometry& g_;
  const CameraPose& pose_;
  const PinholeCamera& cam_;
  double near_;
  RayFrame rays_;
  std::vector<Fragment> frags_;
};

std::vector<uint32_t> CandidateWalls(const SceneGeometry& g, const CameraPose& pose,
                                     double max_distance) {
  std::vector<uint32_t> walls = g.WallsNear(pose.cam_in_world.head<2>(), max_distance);
  // Near walls first, so farther ones mostly fail the depth test instead of overwriting
  // fragments (shading is deferred either way).
  const Vec2 c = pose.cam_in_world.head<2>();
  std::vector<std::pair<double, uint32_t>> by_distance;
  by_distance.reserve(walls.size());
  for (uint32_t w : walls) {
    const double d = PointSegmentDistance(c, g.walls()[w].a, g.walls()[w].b);
    if (d <= max_distance) by_distance.push_back({d, w});
  }
  std::sort(by_distance.begin(), by_distance.end());
  walls.clear();
  for (const auto& p : by_distance) walls.push_back(p.second);
  return walls;
}

std::vector<uint32_t> BuildingsOf(const SceneGeometry& g, const std::vector<uint32_t>& walls) {
  std::vector<uint32_t> b;
  for (uint32_t w : walls) b.push_back(g.walls()[w].building);
  std::sort(b.begin(), b.end());
  b.erase(std::unique(b.begin(), b.end()), b.end());
  return b;
}

// ---------------------------------------------------------------------------------------------
// Ground fields: exact distances from a ground point to carriageway edges, centre lines and wall
// feet, through a grid of the segments near the camera (a rasterised distance transform shows
// its pixels as saw-tooth curbs right in front of the camera).

class SegmentGrid {
 public:
  struct Item {
    Vec2 a, b;
    double value;  // per-segment payload (half width)
  };

  SegmentGrid(const Vec2& centre, double radius_m, double cell_m)
      : origin_(centre - Vec2(radius_m, radius_m)),
        cell_(cell_m),
        n_(static_cast<int>(std::ceil(2 * radius_m / cell_m))),
        cells_(static_cast<size_t>(n_) * n_) {}

  // Registers the segment in every cell within `reach` of it (by cell bounding boxes).
  void Add(const Vec2& a, const Vec2& b, double value, double reach) {
    const Vec2 lo = a.cwiseMin(b) - Vec2(reach, reach), hi = a.cwiseMax(b) + Vec2(reach, reach);
    const int x0 = std::max(0, Cell(lo.x() - origin_.x())),
              x1 = std::min(n_ - 1, Cell(hi.x() - origin_.x()));
    const int y0 = std::max(0, Cell(lo.y() - origin_.y())),
              y1 = std::min(n_ - 1, Cell(hi.y() - origin_.y()));
    if (x0 > x1 || y0 > y1) return;
    const uint32_t id = static_cast<uint32_t>(items_.size());
    items_.push_back({a, b, value});
    const double half_diag = cell_ * std::numbers::sqrt2 / 2;
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        const Vec2 c = origin_ + Vec2((x + 0.5) * cell_, (y + 0.5) * cell_);
        if (PointSegmentDistance(c, a, b) > reach + half_diag) continue;
        cells_[static_cast<size_t>(y) * n_ + x].push_back(id);
      }
    }
  }

  // Items registered in p's cell (empty outside the grid).
  template <typename F>
  void ForEach(const Vec2& p, F&& f) const {
    const int x = Cell(p.x() - origin_.x()), y = Cell(p.y() - origin_.y());
    if (x < 0 || y < 0 || x >= n_ || y >= n_) return;
    for (uint32_t id : cells_[static_cast<size_t>(y) * n_ + x]) f(items_[id]);
  }

 private:
  int Cell(double d) const { return static_cast<int>(std::floor(d / cell_)); }

  Vec2 origin_;
  double cell_;
  int n_;
  std::vector<Item> items_;
  std::vector<std::vector<uint32_t>> cells_;
};

class GroundFields {
 public:
  static constexpr double kReach = 1.5;          // beyond the asphalt edge: plain sidewalk
  static constexpr double kSidewalkReach = 8.0;  // slab joints follow the street this far
  static constexpr double kWallReach = 4.0;

  GroundFields(const SceneGeometry& g, const Vec2& centre, double radius_m)
      : roads_(centre, radius_m, 6.0),
        centres_(centre, radius_m, 6.0),
        walls_(centre, radius_m, 6.0) {
    for (const StreetPolyline& s : g.model().streets) {
      if (!s.carriageway) continue;
      for (size_t i = 0; i + 1 < s.points.size(); ++i) {
        roads_.Add(s.points[i], s.points[i + 1], s.half_width_m, s.half_width_m + kSidewalkReach);
        if (s.half_width_m >= 4.0) centres_.Add(s.points[i], s.points[i + 1], 0.0, 0.5);
      }
    }
    for (uint32_t wi : g.WallsNear(centre, radius_m * 1.5)) {
      const SceneWall& w = g.walls()[wi];
      if (w.z0 < 0.5) walls_.Add(w.a, w.b, 0.0, kWallReach);
    }
  }

  // Signed distance to the asphalt edge (negative on the road), clamped to kReach.
  // *along / *across: coordinates of p along the nearest carriageway segment and away from its
  // curb (sidewalk slabs are laid out by them); NaN when no road is near.
  double Edge(const Vec2& p, double* along, double* across) const {
    double e = kReach, best = 1e18;
    *along = *across = std::numeric_limits<double>::quiet_NaN();
    roads_.ForEach(p, [&](const SegmentGrid::Item& it) {
      const double d = PointSegmentDistance(p, it.a, it.b) - it.value;
      e = std::min(e, d);
      if (d < best) {
        best = d;
        *along = (p - it.a).dot((it.b - it.a).normalized());
        *across = d;
      }
    });
    return e;
  }
  double Centre(const Vec2& p) const { return Nearest(centres_, p, 0.5); }
  double Wall(const Vec2& p) const { return Nearest(walls_, p, kWallReach); }

 private:
  static double Nearest(const SegmentGrid& grid, const Vec2& p, double cap) {
    double d = cap;
    grid.ForEach(p, [&](const SegmentGrid::Item& it) {
      d = std::min(d, PointSegmentDistance(p, it.a, it.b));
    });
    return d;
  }

  SegmentGrid roads_, centres_, walls_;
};

// ---------------------------------------------------------------------------------------------
// Sun shadows: an orthographic depth map along the sun direction (walls only), with bilinear
// percentage-closer filtering so shadow edges are soft like a real sun's penumbra.

class ShadowMap {
 public:
  ShadowMap(const SceneGeometry& g, const Vec3& sun, const Vec2& centre, double radius_m,
            double texel_m)
      : s_(sun.normalized()), texel_(texel_m) {
    e1_ = s_.cross(Vec3::UnitZ());
    if (e1_.norm() < 1e-6) e1_ = Vec3::UnitX();
    e1_.normalize();
    e2_ = s_.cross(e1_).normalized();
    const double el = std::asin(std::clamp(s_.z(), 0.05, 1.0));
    double hmax = 0;
    for (uint32_t wi : g.WallsNear(centre, radius_m)) hmax = std::max(hmax, g.walls()[wi].z1);
    const double reach = radius_m + std::min(250.0, hmax / std::tan(el));
    const std::vector<uint32_t> walls = g.WallsNear(centre, reach);
    for (uint32_t wi : walls) hmax = std::max(hmax, g.walls()[wi].z1);
    // Extent: where the receivers (within radius of the camera, up to hmax) land in the map.
    double u0 = 1e18, u1 = -1e18, v0 = 1e18, v1 = -1e18;
    for (int i = 0; i < 8; ++i) {
      const Vec3 p(centre.x() + ((i & 1) ? radius_m : -radius_m),
                   centre.y() + ((i & 2) ? radius_m : -radius_m), (i & 4) ? hmax : 0.0);
      u0 = std::min(u0, p.dot(e1_));
      u1 = std::max(u1, p.dot(e1_));
      v0 = std::min(v0, p.dot(e2_));
      v1 = std::max(v1, p.dot(e2_));
    }
    const double longest = std::max(u1 - u0, v1 - v0);
    if (longest / texel_ > 2500) texel_ = longest / 2500;
    u0_ = u0;
    v0_ = v0;
    nu_ = static_cast<int>(std::ceil((u1 - u0) / texel_)) + 1;
    nv_ = static_cast<int>(std::ceil((v1 - v0) / texel_)) + 1;
    depth_.assign(static_cast<size_t>(nu_) * nv_, -kInf);
    for (uint32_t wi : walls) Rasterise(g.walls()[wi]);
  }

  // Share of the sun visible from p (0 in shadow, 1 lit); `n` is the receiving surface normal.
  float Visible(const Vec3& p, const Vec3& n) const {
    const double cos_i = std::max(0.05, std::abs(n.dot(s_)));
    const double bias = 0.15 + std::min(3.0, 1.5 * texel_ * std::sqrt(1 - cos_i * cos_i) / cos_i);
    const double depth = p.dot(s_) + bias;
    const double gu = (p.dot(e1_) - u0_) / texel_ - 0.5, gv = (p.dot(e2_) - v0_) / texel_ - 0.5;
    if (!(gu >= 0 && gv >= 0 && gu < nu_ - 1 && gv < nv_ - 1)) return 1.0f;
    const int iu = static_cast<int>(gu), iv = static_cast<int>(gv);
    const double fu = gu - iu, fv = gv - iv;
    auto lit = [&](int u, int v) {
      return depth_[static_cast<size_t>(v) * nu_ + u] > depth ? 0.0 : 1.0;
    };
    return static_cast<float>((lit(iu, iv) * (1 - fu) + lit(iu + 1, iv) * fu) * (1 - fv) +
                              (lit(iu, iv + 1) * (1 - fu) + lit(iu + 1, iv + 1) * fu) * fv);
  }

 private:
  void Rasterise(const SceneWall& w) {
    const Vec3 n(w.normal.x(), w.normal.y(), 0);
    const double ns = n.dot(s_);
    if (std::abs(ns) < 1e-3) return;  // edge-on to the sun: casts no area
    double u0 = 1e18, u1 = -1e18, v0 = 1e18, v1 = -1e18;
    for (int i = 0; i < 4; ++i) {
      const Vec2& q = (i & 1) ? w.b : w.a;
      const Vec3 p(q.x(), q.y(), (i & 2) ? w.z1 : w.z0);
      u0 = std::min(u0, p.dot(e1_));
      u1 = std::max(u1, p.dot(e1_));
      v0 = std::min(v0, p.dot(e2_));
      v1 = std::max(v1, p.dot(e2_));
    }
    const int iu0 = std::max(0, static_cast<int>(std::floor((u0 - u0_) / texel_))),
              iu1 = std::min(nu_ - 1, static_cast<int>(std::ceil((u1 - u0_) / texel_)));
    const int iv0 = std::max(0, static_cast<int>(std::floor((v0 - v0_) / texel_))),
              iv1 = std::min(nv_ - 1, static_cast<int>(std::ceil((v1 - v0_) / texel_)));
    const Vec3 a(w.a.x(), w.a.y(), 0);
    const double na = n.dot(a);
    const Vec3 dir(w.direction.x(), w.direction.y(), 0);
    for (int v = iv0; v <= iv1; ++v) {
      for (int u = iu0; u <= iu1; ++u) {
        const Vec3 base = (u0_ + (u + 0.5) * texel_) * e1_ + (v0_ + (v + 0.5) * texel_) * e2_;
        const double t = (na - n.dot(base)) / ns;
        const Vec3 x = base + t * s_;
        if (x.z() < w.z0 || x.z() > w.z1) continue;
        const double along = (x - a).dot(dir);
        if (along < 0 || along > w.length_m) continue;
        float& d = depth_[static_cast<size_t>(v) * nu_ + u];
        d = std::max(d, static_cast<float>(t));
      }
    }
  }

  Vec3 s_, e1_, e2_;
  double texel_;
  double u0_ = 0, v0_ = 0;
  int nu_ = 0, nv_ = 0;
  std::vector<float> depth_;  // largest depth towards the sun per texel (the occluder)
};

// ---------------------------------------------------------------------------------------------
// Shading.

class Shader {
 public:
  Shader(const SceneGeometry& g, const SceneObjects& objects, const Lighting& light,
         const TextureLibrary* textures, const RenderOptions& options, const PinholeCamera& cam,
         const RayFrame& rays, const GroundFields* ground, const ShadowMap* shadow)
      : g_(g),
        objects_(objects),
        l_(light),
        tex_(textures),
        cam_(cam),
        rays_(rays),
        ground_(ground),
        shadow_(shadow) {
    styles_.resize(g.model().buildings.size());
    style_ready_.assign(g.model().buildings.size(), false);
    photo_probability_ = options.photo_facade_probability;
  }

  const FacadeStyle& Style(uint32_t building) {
    if (!style_ready_[building]) {
      styles_[building] = MakeStyle(g_.model().buildings[building], tex_, photo_probability_);
      style_ready_[building] = true;
    }
    return styles_[building];
  }

  // Window test at the pixel centre (the label), independent of the shading's filtering.
  uint8_t WallLabel(const Fragment& f) {
    const SceneWall& w = g_.walls()[f.id];
    const FacadeStyle& st = Style(w.building);
    FacadeLayout lay = Layout(w, st);
    return WindowAt(lay, st, f.u, f.v) ? kClassWindow : kClassFacade;
  }

  Rgb Shade(const Fragment& f, const Vec3& d) {
    const double dist = f.depth * d.norm();
    Rgb c = Rgb::Zero();
    sun_visible_ = 1.0f;
    if (shadow_ != nullptr && f.kind != Kind::kSky) {
      Vec3 n(f.nx, f.ny, f.nz);
      if (f.kind == Kind::kWall) {
        const SceneWall& w = g_.walls()[f.id];
        n = Vec3(w.normal.x(), w.normal.y(), 0);
      } else if (f.kind == Kind::kGround || f.kind == Kind::kRoof) {
        n = Vec3::UnitZ();
      } else if (f.kind == Kind::kUnderside) {
        n = -Vec3::UnitZ();
      }
      sun_visible_ = shadow_->Visible(rays_.c + static_cast<double>(f.depth) * d, n);
    }
    switch (f.kind) {
      case Kind::kSky:
        return Sky(d.normalized());
      case Kind::kGround:
        c = Ground(f, d);
        break;
      case Kind::kWall:
        c = Wall(f, d);
        break;
      case Kind::kRoof:
        c = Rgb(0.35f, 0.33f, 0.32f) *
            (l_.ambient + l_.sun_strength * static_cast<float>(l_.sun.z()));
        break;
      case Kind::kUnderside:
        c = Style(f.id).wall * (l_.ambient * 0.7f);
        break;
      case Kind::kTrunk:
        c = Trunk(f);
        break;
      case Kind::kCrown:
        c = Crown(f, rays_.c + static_cast<double>(f.depth) * d, dist / cam_.fx);
        break;
      case Kind::kPerson:
        c = Person(f);
        break;
      case Kind::kCar:
        c = Car(f, d);
        break;
      case Kind::kPole: {
        const float g = 0.12f + 0.1f * Unit(objects_.clutter[f.id].seed);
        c = Lit(Rgb(g, g * 1.05f, g), Vec3(f.nx, f.ny, f.nz), 0.9f);
        break;
      }
    }
    const double haze = 1.0 - std::exp(-dist / l_.haze_m);
    return Mix(c, l_.horizon, haze);
  }

 private:
  struct FacadeLayout {
    double len, z0, z1;
    int cols;
    double col_start;
    double base;  // bottom of the regular window rows
    int rows;
    bool ground_floor;  // this wall has a ground floor (starts at the street)
  };

  static FacadeLayout Layout(const SceneWall& w, const FacadeStyle& st) {
    FacadeLayout lay;
    lay.len = w.length_m;
    lay.z0 = w.z0;
    lay.z1 = w.z1;
    const double margin = 0.6;
    lay.cols = std::max(
        0, static_cast<int>(std::floor((w.length_m - 2 * margin - st.win_w) / st.spacing)) + 1);
    if (w.length_m - 2 * margin < st.win_w) lay.cols = 0;
    lay.col_start = 0.5 * (w.length_m - (lay.cols - 1) * st.spacing - st.win_w);
    lay.ground_floor = w.z0 < 0.5 && st.material != Material::kGlass;
    lay.base = lay.ground_floor ? st.ground_m : w.z0 + (st.material == Material::kGlass ? 0 : 0.3);
    const double usable = w.z1 - st.cornice_m - lay.base;
    lay.rows =
        std::max(0, static_cast<int>(std::floor((usable - st.sill - st.win_h) / st.storey_m)) + 1);
    if (usable < st.sill + st.win_h) lay.rows = 0;
    return lay;
  }

  static bool WindowAt(const FacadeLayout& lay, const FacadeStyle& st, double s, double z) {
    if (lay.ground_floor && z < st.ground_m) {
      if (!st.shop)
        return InPulse(s, lay.col_start, st.spacing, st.win_w, lay.cols) && z > 1.0 &&
               z < std::min(st.ground_m - 0.5, 1.0 + st.win_h);
      const int units = std::max(1, static_cast<int>(std::lround(lay.len / st.shop_unit_m)));
      const double unit = lay.len / units;
      return InPulse(s, 0.35, unit, unit - 0.7, units) && z > 0.35 && z < st.ground_m - 1.0;
    }
    return InPulse(s, lay.col_start, st.spacing, st.win_w, lay.cols) &&
           InPulse(z, lay.base + st.sill, st.storey_m, st.win_h, lay.rows);
  }

  Rgb Lit(const Rgb& albedo, const Vec3& n, float ao = 1.0f) const {
    const float diffuse = static_cast<float>(std::max(0.0, n.dot(l_.sun))) * sun_visible_;
    const Rgb light = Rgb::Constant(l_.ambient * ao) + l_.sun_colour * (l_.sun_strength * diffuse);
    return albedo.cwiseProduct(light);
  }

  Rgb Sky(const Vec3& d) const {
    const double el = std::asin(std::clamp(d.z(), -1.0, 1.0));
    const double t = std::pow(std::clamp(el / (0.5 * std::numbers::pi), 0.0, 1.0), 0.55);
    Rgb c = Mix(l_.horizon, l_.zenith, t);
    if (l_.sky_patch >= 0) {
      const TexturePatch& p = tex_->skies[l_.sky_patch];
      const double az = std::atan2(d.x(), d.y());
      const double scale = p.levels[0].cols / (1.2 * l_.sky_patch_scale);
      const Rgb s = FromCv(SamplePatch(p, az * scale, (0.6 - el) * scale, 1.0));
      c = Mix(c, s, 0.75);
    }
    if (d.z() > 0.005 && l_.cloud_cover > 0.01) {
      const double k = 1.0 / d.z();
      const double x = d.x() * k * 0.9, y = d.y() * k * 0.9;
      const double footprint = k * k / cam_.fx * 2.0;
      const float n = Fbm2(x + (l_.seed % 1000), y, 5, l_.seed, footprint);
      const float lo = 1.0f - l_.cloud_cover - 0.05f;
      float cov = std::clamp((n - lo) / 0.25f, 0.0f, 1.0f);
      cov *= static_cast<float>(std::clamp(el / 0.08, 0.0, 1.0));  // fade into the haze
      const Rgb cloud = l_.cloud_colour * (0.82f + 0.25f * (n - lo));
      c = Mix(c, cloud, cov);
    }
    const double sun = std::max(0.0, d.dot(l_.sun));
    c += l_.sun_colour * static_cast<float>(0.35 * std::pow(sun, 200) + 0.08 * std::pow(sun, 8)) *
         (l_.sun_strength / 0.6f);
    return c;
  }

  Rgb Ground(const Fragment& f, const Vec3& d) {
    const double x = f.u, y = f.v;
    const double dist = f.depth * d.norm();
    const double grazing = std::max(0.03, std::abs(d.normalized().z()));
    const double fp = dist / cam_.fx / grazing;  // metres per pixel along the view
    double edge = GroundFields::kReach, centre = 0.5, wall = GroundFields::kWallReach;
    double along = std::numeric_limits<double>::quiet_NaN(), across = along;
    if (ground_ != nullptr) {
      const Vec2 p(x, y);
      edge = ground_->Edge(p, &along, &across);
      centre = ground_->Centre(p);
      wall = ground_->Wall(p);
    }
    const float big = Fbm2(x * 0.15, y * 0.15, 3, l_.seed + 5);
    const float fine = Fbm2(x * 3.0, y * 3.0, 4, l_.seed + 6, fp * 3.0);
    Rgb asphalt = l_.asphalt * (0.85f + 0.3f * big) * (0.88f + 0.24f * fine);
    Rgb sidewalk = l_.sidewalk * (0.9f + 0.2f * big) * (0.9f + 0.2f * fine);
    if (l_.ground_patch >= 0) {
      // Real road photos are steep perspective views: their texture smears when laid flat, so
      // only their colour is used.
      const Rgb m = FromCv(tex_->grounds[l_.ground_patch].mean);
      asphalt = Mix(asphalt, m * (asphalt.mean() / std::max(0.05f, m.mean())), 0.6);
    }
    const double hf = 0.5 * fp;
    // Road surface, curb top (light), gutter (dark), then sidewalk.
    const double road = IntervalCoverage(edge, hf, -1e9, 0.0);
    if (std::isfinite(along) && across > 0.18) {
      // Concrete slabs, 1.5 m square, aligned with the street and its curb.
      const double joints = std::max(PulseCoverage(along, hf, 0.0, 1.5, 0.025, -1),
                                     PulseCoverage(across, hf, 0.18, 1.5, 0.025, -1));
      const float slab = Unit(Hash(l_.seed, static_cast<uint32_t>(std::floor(along / 1.5) + 100000),
                                   static_cast<uint32_t>(std::floor(across / 1.5))));
      const float var =
          static_cast<float>(std::clamp(1.0 - hf / 0.5, 0.0, 1.0)) * (slab - 0.5f) * 0.12f;
      sidewalk = Mix(sidewalk * (1.0f + var), sidewalk * 0.72f, joints);
    }
    Rgb c = Mix(sidewalk, asphalt, road);
    c = Mix(c, l_.sidewalk * 1.12f, IntervalCoverage(edge, hf, 0.0, 0.18));
    c = Mix(c, l_.asphalt * 0.7f, IntervalCoverage(edge, hf, -0.35, 0.0) * 0.6);
    if (edge < 0) {
      const Rgb line = l_.yellow_lines ? Rgb(0.78f, 0.64f, 0.2f) : Rgb(0.85f, 0.85f, 0.82f);
      const double cov = IntervalCoverage(centre, hf, 0.06, 0.18);
      c = Mix(c, line, cov * 0.85);
    }
    float ao = static_cast<float>(1.0 - 0.35 * std::exp(-wall / 1.2));
    // Contact shadows: the ground under and right around cars and people gets little sky.
    for (const ClutterObject& o : objects_.clutter) {
      const Vec2 q = Vec2(x, y) - o.position;
      if (q.squaredNorm() > 16.0) continue;
      const double ch = std::cos(o.heading_rad), sh = std::sin(o.heading_rad);
      const double lx = std::abs(ch * q.x() + sh * q.y()), ly = std::abs(-sh * q.x() + ch * q.y());
      const double ex = std::max(0.0, lx - 0.5 * o.length_m),
                   ey = std::max(0.0, ly - 0.5 * o.width_m);
      const double outside = std::hypot(ex, ey);
      if (o.kind == ClutterKind::kPole) continue;
      ao *= static_cast<float>(1.0 - (o.kind == ClutterKind::kCar ? 0.6 : 0.4) *
                                         std::exp(-outside / 0.25));
    }
    return Lit(c, Vec3::UnitZ(), ao) * (0.85f + 0.15f * ao);
  }

  Rgb Wall(const Fragment& f, const Vec3& d) {
    const SceneWall& w = g_.walls()[f.id];
    const FacadeStyle& st = Style(w.building);
    const double s = f.u, z = f.v;
    const double dist = f.depth * d.norm();
    const Vec3 dn = d.normalized();
    const Vec3 n(w.normal.x(), w.normal.y(), 0);
    const double pix = dist / cam_.fx;
    const double hu = 0.5 * pix / std::max(0.2, std::abs(n.dot(dn)));
    const double hz = 0.5 * pix / std::max(0.2, std::sqrt(1 - dn.z() * dn.z()));
    const double along = w.perimeter_offset_m + s;
    const float ao = static_cast<float>(1.0 - 0.25 * std::exp(-(z - w.z0) / 0.6));
    const uint32_t wseed = Hash(st.seed, f.id);
    // Base material.
    Rgb c = st.wall;
    switch (st.material) {
      case Material::kBrick: {
        const int row = static_cast<int>(std::floor(z / 0.075));
        const double off = (row & 1) ? 0.115 : 0.0;
        const double cu = PulseCoverage(along + off, hu, 0.0, 0.23, 0.215, -1);
        const double cv = PulseCoverage(z, hz, 0.0, 0.075, 0.063, -1);
        const int bi = static_cast<int>(std::floor((along + off) / 0.23));
        const float var =
            (Unit(Hash(st.seed, static_cast<uint32_t>(bi), static_cast<uint32_t>(row))) - 0.5f) *
            0.22f * static_cast<float>(std::clamp(1.0 - hu / 0.1, 0.0, 1.0));
        c = Mix(st.mortar, st.wall * (1.0f + var), cu * cv);
        break;
      }
      case Material::kConcrete: {
        const double joint = PulseCoverage(along, hu, 0.0, 1.5, 0.02, -1) +
                             PulseCoverage(z, hz, 0.0, st.storey_m, 0.02, -1);
        c = st.wall * static_cast<float>(1.0 - 0.25 * std::min(1.0, joint));
        break;
      }
      default:
        break;
    }
    if (st.photo_wall >= 0) {
      // Real wall material, lit by our sun: normalise the photo's own brightness away.
      const TexturePatch& p = tex_->walls[st.photo_wall];
      const Rgb t =
          FromCv(SamplePatch(p, along / st.photo_wall_m_per_px, (w.z1 - z) / st.photo_wall_m_per_px,
                             2 * std::max(hu, hz) / st.photo_wall_m_per_px));
      // Detail only, at reduced contrast: mirrored tiles of a 1-2 m patch would otherwise show
      // their symmetry up close. The colour is the patch's mean (set in MakeStyle).
      const Rgb rel = t.cwiseQuotient(FromCv(p.mean).cwiseMax(Rgb::Constant(0.03f)));
      c = st.wall.cwiseProduct(Mix(Rgb::Ones(), rel, 0.55)) * 1.1f;
    }
    const float stain = Fbm2(along * 0.25, z * 0.25, 3, st.seed + 1);
    const float grain = Fbm2(along * 6, z * 6, 3, st.seed + 2, 2 * std::max(hu, hz) * 6);
    c *= (0.88f + 0.24f * stain) * (0.94f + 0.12f * grain);
    c *= static_cast<float>(1.0 - 0.12 * std::exp(-(z - w.z0) / 1.5));  // street dirt

    const FacadeLayout lay = Layout(w, st);
    // Ledges and cornice.
    if (st.ledges && lay.rows > 0) {
      const double ledge = PulseCoverage(z, hz, lay.base - 0.12, st.storey_m, 0.16, lay.rows);
      c = Mix(c, st.trim, ledge);
    }
    const double cornice = IntervalCoverage(z, hz, w.z1 - st.cornice_m, w.z1 + 1);
    c = Mix(c, st.trim * 0.95f, cornice);
    c = Mix(c, st.trim * 0.45f,
            IntervalCoverage(z, hz, w.z1 - st.cornice_m - 0.12, w.z1 - st.cornice_m) * 0.8);

    // Openings: window grid or shop fronts; frames first, then glass.
    double glass_cov = 0, frame_cov = 0;
    int wi = 0, wj = 0;
    double glass_u = 0.5;  // horizontal position inside the opening, 0 left .. 1 right
    bool shop_zone = false;
    double glass_v = 0.5;  // vertical position inside the opening, 0 top .. 1 bottom
    if (lay.ground_floor && z < st.ground_m + hz) {
      if (st.shop) {
        shop_zone = true;
        const int units = std::max(1, static_cast<int>(std::lround(lay.len / st.shop_unit_m)));
        const double unit = lay.len / units;
        const double gu = PulseCoverage(s, hu, 0.35, unit, unit - 0.7, units);
        const double gz = IntervalCoverage(z, hz, 0.35, st.ground_m - 1.0);
        const double fu = PulseCoverage(s, hu, 0.25, unit, unit - 0.5, units);
        const double fz = IntervalCoverage(z, hz, 0.25, st.ground_m - 0.9);
        glass_cov = gu * gz;
        frame_cov = std::max(0.0, fu * fz - glass_cov);
        wi = PulseIndex(s, 0.0, unit, units);
        glass_v = (st.ground_m - 1.0 - z) / std::max(0.5, st.ground_m - 1.35);
        glass_u = (s - wi * unit - 0.35) / std::max(0.3, unit - 0.7);
        // Sign band above the shop window.
        const Rgb sign =
            Rgb(Unit(Hash(wseed, wi, 1)), Unit(Hash(wseed, wi, 2)), Unit(Hash(wseed, wi, 3))) *
                0.8f +
            Rgb::Constant(0.1f);
        const double band = PulseCoverage(s, hu, 0.2, unit, unit - 0.4, units) *
                            IntervalCoverage(z, hz, st.ground_m - 0.8, st.ground_m - 0.2);
        c = Mix(c, sign, band);
        c = Mix(c, st.wall * 0.6f, IntervalCoverage(z, hz, st.ground_m - 0.1, st.ground_m + 0.1));
      } else {
        const double top = std::min(st.ground_m - 0.5, 1.0 + st.win_h);
        glass_cov = PulseCoverage(s, hu, lay.col_start, st.spacing, st.win_w, lay.cols) *
                    IntervalCoverage(z, hz, 1.0, top);
        frame_cov =
            std::max(0.0, PulseCoverage(s, hu, lay.col_start - st.frame_m, st.spacing,
                                        st.win_w + 2 * st.frame_m, lay.cols) *
                                  IntervalCoverage(z, hz, 1.0 - st.frame_m, top + st.frame_m) -
                              glass_cov);
        wi = PulseIndex(s, lay.col_start, st.spacing, lay.cols);
        wj = -1;
        glass_v = (top - z) / std::max(0.5, top - 1.0);
        glass_u = (s - lay.col_start - wi * st.spacing) / st.win_w;
        // A door in one bay, where a window would have been.
        const int door =
            static_cast<int>(Hash(wseed, 7) % static_cast<uint32_t>(std::max(1, lay.cols)));
        const double du =
            IntervalCoverage(s, hu, lay.col_start + door * st.spacing,
                             lay.col_start + door * st.spacing + std::max(1.1, st.win_w));
        const double dz = IntervalCoverage(z, hz, 0.0, std::min(2.4, st.ground_m - 0.4));
        if (lay.cols > 0) {
          c = Mix(c, Rgb(0.25f, 0.17f, 0.12f), du * dz);
          glass_cov *= 1.0 - du * dz;
          frame_cov *= 1.0 - du * dz;
        }
      }
    } else if (lay.rows > 0 && lay.cols > 0) {
      const double gu = PulseCoverage(s, hu, lay.col_start, st.spacing, st.win_w, lay.cols);
      const double gz = PulseCoverage(z, hz, lay.base + st.sill, st.storey_m, st.win_h, lay.rows);
      const double fu = PulseCoverage(s, hu, lay.col_start - st.frame_m, st.spacing,
                                      st.win_w + 2 * st.frame_m, lay.cols);
      const double fz = PulseCoverage(z, hz, lay.base + st.sill - st.frame_m, st.storey_m,
                                      st.win_h + 2 * st.frame_m, lay.rows);
      glass_cov = gu * gz;
      frame_cov = std::max(0.0, fu * fz - glass_cov);
      // Sills cast a soft shadow line under each window.
      const double sill = PulseCoverage(z, hz, lay.base + st.sill - st.frame_m - 0.12, st.storey_m,
                                        0.12, lay.rows) *
                          fu;
      c = Mix(c, c * 0.7f, sill);
      wi = PulseIndex(s, lay.col_start, st.spacing, lay.cols);
      wj = PulseIndex(z, lay.base + st.sill, st.storey_m, lay.rows);
      const double zin = z - (lay.base + st.sill + wj * st.storey_m);
      glass_v = 1.0 - zin / st.win_h;
      glass_u = (s - lay.col_start - wi * st.spacing) / st.win_w;
    }
    if (glass_cov > 0 || frame_cov > 0) {
      const uint32_t h = Hash(wseed, static_cast<uint32_t>(wi), static_cast<uint32_t>(wj + 1000));
      const float r = Unit(h);
      // Glass reflects the sky and the street: dark below, sky-tinted above, varying by pane.
      Rgb dark = Rgb(0.1f, 0.11f, 0.13f) * (0.8f + 0.6f * Unit(Hash(h, 1)));
      Rgb refl = l_.horizon * (0.45f + 0.35f * r);
      if (st.material == Material::kGlass) {
        dark = Rgb(0.16f, 0.22f, 0.26f);
        refl = Mix(l_.horizon, l_.zenith, 0.5) * (0.55f + 0.3f * r);
      }
      Rgb glass = Mix(refl, dark, std::clamp(glass_v * 0.9 + 0.2 * (r - 0.5), 0.0, 1.0));
      if (shop_zone) glass = Mix(glass, Rgb(0.55f, 0.45f, 0.35f), 0.25 * Unit(Hash(h, 2)));
      // Curtains or blinds behind some panes.
      if (!shop_zone && Unit(Hash(h, 3)) < 0.35 && glass_v < 0.35 + 0.4 * Unit(Hash(h, 4))) {
        glass = Mix(glass, Rgb(0.75f, 0.72f, 0.65f), 0.55);
      }
      if (st.photo_windows[0] >= 0) {
        // A real window photo stretched over the opening (the label stays the layout's).
        const TexturePatch& p = tex_->windows[st.photo_windows[(h >> 3) & 1]];
        const double px = std::clamp(glass_u, 0.0, 1.0) * (p.levels[0].cols - 1);
        const double py = std::clamp(glass_v, 0.0, 1.0) * (p.levels[0].rows - 1);
        const double fp =
            2 * std::max(hu / st.win_w * p.levels[0].cols, hz / st.win_h * p.levels[0].rows);
        glass =
            Mix(glass, FromCv(SamplePatch(p, px, py, fp)).cwiseProduct(st.photo_tint) * 1.1f, 0.85);
      } else if (st.mullion && !shop_zone) {
        const double mid = lay.col_start + wi * st.spacing + 0.5 * st.win_w;
        const double m = IntervalCoverage(s, hu, mid - 0.03, mid + 0.03);
        glass = Mix(glass, st.frame, m * glass_cov);
      }
      c = Mix(c, st.frame * (st.material == Material::kGlass ? 1.0f : 0.95f), frame_cov);
      // Windows sit in a recess: the reveal shades the top and the sun-facing side of the pane.
      float reveal = 1.0f;
      if (st.material != Material::kGlass) {
        const double depth_m = 0.12;
        const double top = IntervalCoverage(glass_v * st.win_h, hz, -1.0, depth_m * 1.4);
        const double side_u = glass_u * st.win_w;
        const double side = IntervalCoverage(side_u, hu, -1.0, depth_m) * 0.5 +
                            IntervalCoverage(st.win_w - side_u, hu, -1.0, depth_m) * 0.3;
        reveal = static_cast<float>(1.0 - 0.45 * std::min(1.0, top + side));
      }
      const Rgb lit_glass = glass * ((0.7f + 0.6f * l_.ambient) * reveal);
      const Rgb lit_c = Lit(c, n, ao);
      return Mix(lit_c, lit_glass, glass_cov);
    }
    return Lit(c, n, ao);
  }

  Rgb Trunk(const Fragment& f) const {
    const TreeObject& t = TreeAt(f.id);
    const float bark = Fbm2(f.u * 4.0, f.v * 1.5, 3, t.seed + 3);
    const Rgb c = Rgb(0.3f, 0.24f, 0.18f) * (0.75f + 0.5f * bark);
    return Lit(c, Vec3(f.nx, f.ny, f.nz), 0.8f);
  }

  Rgb Crown(const Fragment& f, const Vec3& hit, double footprint_m) const {
    const TreeObject& t = TreeAt(f.id);
    const float hue = Unit(Hash(t.seed, 5));
    Rgb c = Mix(Rgb(0.24f, 0.37f, 0.11f), Rgb(0.4f, 0.5f, 0.2f), hue);
    if (tex_ != nullptr && !tex_->vegetation.empty()) {
      const TexturePatch& p = tex_->vegetation[Hash(t.seed, 6) % tex_->vegetation.size()];
      const double az = std::atan2(f.ny, f.nx);
      const double px = (az + std::numbers::pi) * p.levels[0].cols / std::numbers::pi;
      const double py = (1.0 - f.v) * 0.5 * p.levels[0].rows;
      c = Mix(c, FromCv(SamplePatch(p, px, py, 1.0)), 0.7);
    }
    // Leaf-scale flicker (about 10 cm), faded out where a pixel covers many leaves.
    const float fade = static_cast<float>(std::clamp(1.0 - (footprint_m - 0.02) / 0.08, 0.0, 1.0));
    const float fine = fade > 0 ? Fbm3(hit * 9.0, 2, t.seed + 17) : 0.5f;
    const float leaf = (0.7f + 1.1f * (f.u - 0.4f)) * (1.0f + fade * 0.9f * (fine - 0.5f));
    // Self-shadowing: the underside and the far side of the crown are darker.
    const float under = 0.7f + 0.3f * std::clamp(0.5f + 0.5f * f.v, 0.0f, 1.0f);
    // Leaves pass some light through: a floor under the lighting keeps shaded crowns green.
    return Lit(c * leaf, Vec3(f.nx, f.ny, f.nz), under) + c * (0.12f * leaf);
  }

  Rgb Person(const Fragment& f) const {
    const ClutterObject& o = objects_.clutter[f.id];
    const uint32_t h = o.seed;
    Rgb c = Rgb::Zero();
    if (f.part == 2) {
      const float skin = Unit(Hash(h, 1));
      c = Mix(Rgb(0.85f, 0.67f, 0.55f), Rgb(0.35f, 0.24f, 0.18f), skin);
      if (f.v > o.height_m - 0.08) c = Rgb(0.12f, 0.1f, 0.08f) * (1 + Unit(Hash(h, 9)));  // hair
    } else if (f.part == 1) {
      c = Rgb(Unit(Hash(h, 2)), Unit(Hash(h, 3)), Unit(Hash(h, 4))) * 0.7f + Rgb::Constant(0.08f);
    } else {
      const float g = 0.1f + 0.3f * Unit(Hash(h, 5));
      c = Rgb(g, g, g * 1.2f);
    }
    return Lit(c, Vec3(f.nx, f.ny, f.nz), 0.85f);
  }

  Rgb Car(const Fragment& f, const Vec3& d) const {
    const ClutterObject& o = objects_.clutter[f.id];
    static const std::array<Rgb, 8> kPaint = {Rgb(0.85f, 0.85f, 0.85f), Rgb(0.08f, 0.08f, 0.09f),
                                              Rgb(0.55f, 0.56f, 0.58f), Rgb(0.6f, 0.1f, 0.1f),
                                              Rgb(0.12f, 0.2f, 0.45f),  Rgb(0.3f, 0.31f, 0.33f),
                                              Rgb(0.85f, 0.7f, 0.15f),  Rgb(0.75f, 0.75f, 0.72f)};
    const Vec3 n(f.nx, f.ny, f.nz);
    Rgb c = kPaint[o.seed % kPaint.size()];
    if (f.part == 2) {
      c = Rgb(0.06f, 0.06f, 0.06f);
    } else if (f.part == 1) {
      // Cabin: windows on the sides, front and back; roof in paint colour.
      if (std::abs(f.nz) < 0.5) c = Rgb(0.1f, 0.12f, 0.14f) + l_.horizon * 0.15f;
    } else {
      if (f.v < 0.4f) c *= 0.6f;  // sills and bumpers in shade
    }
    // A glossy sky reflection on upward faces.
    Rgb lit = Lit(c, n, 0.9f);
    if (f.nz > 0.5 || f.part == 1) {
      const Vec3 r = d.normalized() - 2 * d.normalized().dot(n) * n;
      lit = Mix(lit, Sky(r), 0.18);
    }
    return lit;
  }

  const TreeObject& TreeAt(uint32_t id) const {
    return id < objects_.trees.size() ? objects_.trees[id] : objects_.trees.back();
  }

  const SceneGeometry& g_;
  const SceneObjects& objects_;
  const Lighting& l_;
  const TextureLibrary* tex_;
  const PinholeCamera& cam_;
  const RayFrame& rays_;
  const GroundFields* ground_;
  const ShadowMap* shadow_;
  float sun_visible_ = 1.0f;  // of the fragment being shaded
  std::vector<FacadeStyle> styles_;
  std::vector<bool> style_ready_;
  double photo_probability_ = 0.75;
};

uint8_t ClassOf(Kind k) {
  switch (k) {
    case Kind::kSky:
      return kClassSky;
    case Kind::kGround:
      return kClassGround;
    case Kind::kWall:
    case Kind::kUnderside:
      return kClassFacade;
    case Kind::kRoof:
      return kClassRoof;
    case Kind::kTrunk:
    case Kind::kCrown:
      return kClassVegetation;
    case Kind::kPerson:
    case Kind::kCar:
    case Kind::kPole:
      return kClassOther;
  }
  return kClassOther;
}

// ---------------------------------------------------------------------------------------------
// Photometric stage, in linear light.

cv::Mat Photometric(const cv::Mat& rgb_display, const PhotometricOptions& o, Rng& rng,
                    int* jpeg_quality) {
  cv::Mat lin;
  cv::pow(cv::max(rgb_display, 0.0), 2.2, lin);
  const double exposure = rng.Uniform(o.exposure_min, o.exposure_max);
  const double wr = 1.0 + rng.Uniform(-o.white_balance_spread, o.white_balance_spread);
  const double wb = 1.0 + rng.Uniform(-o.white_balance_spread, o.white_balance_spread);
  lin = lin.mul(cv::Scalar(wr * exposure, exposure, wb * exposure));
  // Vignetting: a smooth radial falloff, strongest in the corners.
  const double vig = rng.Uniform(o.vignetting_min, o.vignetting_max);
  const double cx = 0.5 * (lin.cols - 1), cy = 0.5 * (lin.rows - 1);
  const double r2max = cx * cx + cy * cy;
  for (int y = 0; y < lin.rows; ++y) {
    cv::Vec3f* row = lin.ptr<cv::Vec3f>(y);
    for (int x = 0; x < lin.cols; ++x) {
      const double r2 = ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / r2max;
      row[x] *= static_cast<float>(1.0 - vig * r2 * (0.6 + 0.4 * r2));
    }
  }
  const double sigma = rng.Uniform(o.blur_sigma_min_px, o.blur_sigma_max_px);
  cv::GaussianBlur(lin, lin, cv::Size(0, 0), sigma);
  if (rng.Chance(o.motion_blur_probability)) {
    const int len = 2 + static_cast<int>(rng.Uniform(0, 3));
    const double angle = rng.Uniform(0, std::numbers::pi);
    cv::Mat k = cv::Mat::zeros(2 * len + 1, 2 * len + 1, CV_32F);
    cv::line(k,
             cv::Point(len - static_cast<int>(len * std::cos(angle)),
                       len - static_cast<int>(len * std::sin(angle))),
             cv::Point(len + static_cast<int>(len * std::cos(angle)),
                       len + static_cast<int>(len * std::sin(angle))),
             cv::Scalar(1.0), 1);
    k /= cv::sum(k)[0];
    cv::filter2D(lin, lin, -1, k);
  }
  // Sensor noise: shot noise grows with the signal, read noise does not; a touch of
  // correlation (demosaicing) by blurring the noise field slightly.
  cv::Mat noise(lin.size(), CV_32FC3);
  cv::RNG cvrng(rng.Next());
  cvrng.fill(noise, cv::RNG::NORMAL, 0.0, 1.0);
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), 0.6);
  noise *= 1.6;  // restore the variance the blur removed (roughly)
  for (int y = 0; y < lin.rows; ++y) {
    cv::Vec3f* row = lin.ptr<cv::Vec3f>(y);
    const cv::Vec3f* nrow = noise.ptr<cv::Vec3f>(y);
    for (int x = 0; x < lin.cols; ++x) {
      for (int c = 0; c < 3; ++c) {
        const float v = std::max(0.0f, row[x][c]);
        const float sd = std::sqrt(static_cast<float>(o.read_noise * o.read_noise) +
                                   static_cast<float>(o.shot_noise * o.shot_noise) * v);
        row[x][c] = v + sd * nrow[x][c];
      }
    }
  }
  // Tone curve: soft shoulder instead of a hard clip, then display gamma.
  cv::Mat out(lin.size(), CV_8UC3);
  for (int y = 0; y < lin.rows; ++y) {
    const cv::Vec3f* row = lin.ptr<cv::Vec3f>(y);
    cv::Vec3b* orow = out.ptr<cv::Vec3b>(y);
    for (int x = 0; x < lin.cols; ++x) {
      for (int c = 0; c < 3; ++c) {
        float v = std::max(0.0f, row[x][c]);
        v = v * (1.0f + v / 2.2f) / (1.0f + v);
        v = std::pow(std::min(v, 1.0f), 1.0f / 2.2f);
        // RGB -> BGR for OpenCV.
        orow[x][2 - c] = cv::saturate_cast<uint8_t>(v * 255.0f + 0.5f);
      }
    }
  }
  *jpeg_quality = o.jpeg_quality_min +
                  static_cast<int>(rng.Next() % static_cast<uint64_t>(o.jpeg_quality_max -
                                                                      o.jpeg_quality_min + 1));
  return out;
}

}  // namespace

bool PhotometricOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* m) {
    if (error != nullptr) *error = m;
    return false;
  };
  if (!(exposure_min > 0 && exposure_max >= exposure_min)) return fail("bad exposure range");
  if (!(white_balance_spread >= 0 && white_balance_spread < 0.5)) return fail("bad white balance");
  if (!(vignetting_min >= 0 && vignetting_max >= vignetting_min && vignetting_max < 1)) {
    return fail("bad vignetting range");
  }
  if (!(blur_sigma_min_px > 0 && blur_sigma_max_px >= blur_sigma_min_px &&
        blur_sigma_max_px < 10)) {
    return fail("bad blur range (sigma must be > 0)");
  }
  if (!(motion_blur_probability >= 0 && motion_blur_probability <= 1))
    return fail("bad motion blur");
  if (!(read_noise >= 0 && shot_noise >= 0 && read_noise < 0.5 && shot_noise < 0.5)) {
    return fail("bad noise levels");
  }
  if (jpeg_quality_min < 1 || jpeg_quality_max > 100 || jpeg_quality_max < jpeg_quality_min) {
    return fail("bad JPEG quality range");
  }
  return true;
}

bool RenderOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* m) {
    if (error != nullptr) *error = m;
    return false;
  };
  if (!(max_distance_m > 1 && max_distance_m < 1e5)) return fail("max_distance_m out of range");
  if (!(near_m > 0 && near_m < 1)) return fail("near_m must be in (0, 1)");
  if (!(photo_facade_probability >= 0 && photo_facade_probability <= 1)) {
    return fail("photo_facade_probability must be in [0, 1]");
  }
  return photometric.IsValid(error);
}

StatusOr<RenderedScene> RenderScene(const SceneGeometry& geometry, const SceneObjects& objects,
                                    const CameraPose& pose, const PinholeCamera& camera,
                                    const RenderOptions& options, const TextureLibrary* textures,
                                    uint64_t seed) {
  std::string error;
  if (!options.IsValid(&error)) return InvalidArgumentError("RenderOptions: " + error);
  if (!camera.IsValid(&error)) return InvalidArgumentError("camera: " + error);
  if (!pose.cam_in_world.allFinite() || !pose.world_from_cam.allFinite()) {
    return InvalidArgumentError("pose is not finite");
  }
  if (static_cast<int64_t>(camera.width) * camera.height > 64 * 1024 * 1024) {
    return InvalidArgumentError("image too large");
  }
  if (textures != nullptr && textures->empty()) textures = nullptr;

  GeometryPass pass(geometry, pose, camera, options.near_m);
  pass.GroundAndSky();
  const std::vector<uint32_t> walls = CandidateWalls(geometry, pose, options.max_distance_m);
  pass.Walls(walls);
  pass.HorizontalFaces(BuildingsOf(geometry, walls));

  // Map trees near the camera join the scene's own objects (indices after them).
  SceneObjects all = objects;
  if (options.draw_objects) {
    for (const TreeObject& t : geometry.model().trees) {
      if ((t.position - pose.cam_in_world.head<2>()).norm() < 200) all.trees.push_back(t);
    }
    pass.Trees(all.trees);
    pass.Clutter(all.clutter);
  }

  RenderedScene out;
  out.label.create(camera.height, camera.width, CV_8UC1);
  out.depth.create(camera.height, camera.width, CV_32FC1);
  Rng rng(seed);
  const Lighting light = SampleLighting(rng, textures);
  std::optional<GroundFields> ground;
  if (options.shade) ground.emplace(geometry, pose.cam_in_world.head<2>(), 200.0);
  std::optional<ShadowMap> shadow;
  if (options.shade && light.sun_strength > 0.2f) {
    shadow.emplace(geometry, light.sun, pose.cam_in_world.head<2>(), 160.0, 0.15);
  }
  Shader shader(geometry, all, light, textures, options, camera, pass.rays(),
                ground ? &*ground : nullptr, shadow ? &*shadow : nullptr);
  cv::Mat display;
  if (options.shade) display.create(camera.height, camera.width, CV_32FC3);
  for (int y = 0; y < camera.height; ++y) {
    uint8_t* lrow = out.label.ptr<uint8_t>(y);
    float* drow = out.depth.ptr<float>(y);
    for (int x = 0; x < camera.width; ++x) {
      const Fragment& f = pass.At(x, y);
      drow[x] = f.depth;
      lrow[x] = f.kind == Kind::kWall ? shader.WallLabel(f) : ClassOf(f.kind);
      if (options.shade) {
        const Rgb c = shader.Shade(f, pass.rays().Ray(x, y));
        display.at<cv::Vec3f>(y, x) = cv::Vec3f(c.x(), c.y(), c.z());
      }
    }
  }
  if (options.shade) {
    if (options.photometric.enabled) {
      out.photo = Photometric(display, options.photometric, rng, &out.jpeg_quality);
    } else {
      cv::Mat bgr;
      cv::cvtColor(display, bgr, cv::COLOR_RGB2BGR);
      bgr.convertTo(out.photo, CV_8UC3, 255.0);
    }
  }
  return out;
}

Status DrawModelOutline(const SceneGeometry& geometry, const CameraPose& pose,
                        const PinholeCamera& camera, const cv::Scalar& colour, cv::Mat* image,
                        double max_distance_m) {
  std::string error;
  if (!camera.IsValid(&error)) return InvalidArgumentError("camera: " + error);
  if (image == nullptr || image->type() != CV_8UC3 || image->cols != camera.width ||
      image->rows != camera.height) {
    return InvalidArgumentError("image must be CV_8UC3 of the camera's size");
  }
  // The model's own depth (walls and horizontal faces only) decides which parts of an edge are
  // visible; the edge points themselves are projected with the pinhole model directly.
  const double near = 0.05;
  GeometryPass pass(geometry, pose, camera, near);
  const std::vector<uint32_t> walls = CandidateWalls(geometry, pose, max_distance_m);
  pass.Walls(walls);
  pass.HorizontalFaces(BuildingsOf(geometry, walls));
  cv::Mat depth(camera.height, camera.width, CV_32FC1);
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) depth.at<float>(y, x) = pass.At(x, y).depth;
  }
  cv::Mat min_depth;
  cv::erode(depth, min_depth, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(5, 5)));
  const Vec2 c2 = pose.cam_in_world.head<2>();
  const cv::Vec3b pen(static_cast<uint8_t>(colour[0]), static_cast<uint8_t>(colour[1]),
                      static_cast<uint8_t>(colour[2]));
  auto draw_edge = [&](const Vec3& p, const Vec3& q) {
    Vec3 a = pose.CamFromWorld(p), b = pose.CamFromWorld(q);
    if (a.z() < near && b.z() < near) return;
    if (a.z() < near) a = a + (b - a) * ((near - a.z()) / (b.z() - a.z()));
    if (b.z() < near) b = b + (a - b) * ((near - b.z()) / (a.z() - b.z()));
    const auto pa = camera.Project(a, near * 0.5), pb = camera.Project(b, near * 0.5);
    if (!pa || !pb) return;
    const int steps = std::clamp(static_cast<int>((*pa - *pb).norm() * 1.5) + 2, 2, 20000);
    for (int i = 0; i <= steps; ++i) {
      // Interpolate in 3D (projective), not in the image, so the depth is right.
      const double t = static_cast<double>(i) / steps;
      const Vec3 x = a + t * (b - a);
      const auto px = camera.Project(x, near * 0.5);
      if (!px || !camera.InImage(*px)) continue;
      const int u = static_cast<int>(std::lround(px->x())),
                v = static_cast<int>(std::lround(px->y()));
      if (u < 0 || v < 0 || u >= camera.width || v >= camera.height) continue;
      const float occluder = min_depth.at<float>(v, u);
      if (x.z() > occluder * 1.05 + 0.3) continue;
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const int uu = u + dx, vv = v + dy;
          if (uu >= 0 && vv >= 0 && uu < camera.width && vv < camera.height) {
            image->at<cv::Vec3b>(vv, uu) = pen;
          }
        }
      }
    }
  };
  for (uint32_t wi : walls) {
    const SceneWall& w = geometry.walls()[wi];
    if (w.normal.dot(c2 - w.a) <= 0) continue;
    draw_edge(Vec3(w.a.x(), w.a.y(), w.z0), Vec3(w.a.x(), w.a.y(), w.z1));
    draw_edge(Vec3(w.b.x(), w.b.y(), w.z0), Vec3(w.b.x(), w.b.y(), w.z1));
    draw_edge(Vec3(w.a.x(), w.a.y(), w.z1), Vec3(w.b.x(), w.b.y(), w.z1));
    draw_edge(Vec3(w.a.x(), w.a.y(), w.z0), Vec3(w.b.x(), w.b.y(), w.z0));
  }
  return Status::Ok();
}

}  // namespace citypose
