#include "core/synth/camera_sampler.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

#include "core/geo/planar.h"
#include "core/synth/random.h"

namespace citypose {
namespace {

using synth::Rng;
using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;

struct Segment {
  Vec2 a, b;
  double half_width_m;
  bool carriageway;
};

std::vector<Segment> Segments(const SceneModel& model) {
  std::vector<Segment> out;
  for (const StreetPolyline& s : model.streets) {
    for (size_t i = 0; i + 1 < s.points.size(); ++i) {
      if ((s.points[i + 1] - s.points[i]).norm() < 0.5) continue;
      out.push_back({s.points[i], s.points[i + 1], s.half_width_m, s.carriageway});
    }
  }
  return out;
}

// Nearest carriageway segment to p: its index (or -1) and the distance to its centre line.
std::pair<int, double> NearestCarriageway(const std::vector<Segment>& segs, const Vec2& p) {
  int best = -1;
  double best_d = 1e18;
  for (size_t i = 0; i < segs.size(); ++i) {
    if (!segs[i].carriageway) continue;
    const double d = PointSegmentDistance(p, segs[i].a, segs[i].b);
    if (d < best_d) {
      best_d = d;
      best = static_cast<int>(i);
    }
  }
  return {best, best_d};
}

// Truncated (resampled) draws.
double TruncatedRayleigh(Rng& rng, double sigma, double max) {
  for (int i = 0; i < 1000; ++i) {
    const double r = sigma * std::sqrt(-2.0 * std::log(1.0 - rng.Uniform()));
    if (r <= max) return r;
  }
  return max;
}
double TruncatedNormal(Rng& rng, double sigma, double max) {
  if (sigma <= 0) return 0.0;
  for (int i = 0; i < 1000; ++i) {
    const double v = sigma * rng.Normal();
    if (std::abs(v) <= max) return v;
  }
  return 0.0;
}

// Vertical wall edges (one per ring vertex: the start of each wall) of which at least a third
// of the samples up the edge are in the image and not hidden behind other model surfaces, by
// the acceptance render's depth.
int CountVisibleCorners(const SceneGeometry& g, const CameraPose& pose, const PinholeCamera& cam,
                        const cv::Mat& depth) {
  int corners = 0;
  constexpr int kSamples = 6;
  for (uint32_t wi : g.WallsNear(pose.cam_in_world.head<2>(), 200.0)) {
    const SceneWall& w = g.walls()[wi];
    int visible = 0;
    for (int k = 0; k < kSamples; ++k) {
      const double z = w.z0 + (w.z1 - w.z0) * (k + 0.5) / kSamples;
      const Vec3 x = pose.CamFromWorld(Vec3(w.a.x(), w.a.y(), z));
      const auto px = cam.Project(x, 0.1);
      if (!px || !cam.InImage(*px)) continue;
      const int u = static_cast<int>(std::lround(px->x())),
                v = static_cast<int>(std::lround(px->y()));
      float nearest = std::numeric_limits<float>::infinity();
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const int uu = std::clamp(u + dx, 0, cam.width - 1),
                    vv = std::clamp(v + dy, 0, cam.height - 1);
          nearest = std::min(nearest, depth.at<float>(vv, uu));
        }
      }
      if (x.z() <= nearest * 1.05 + 0.5) ++visible;
    }
    if (visible * 3 >= kSamples) ++corners;
  }
  return corners;
}

double HeadingOf(const Vec2& v) { return WrapDeg360(RadToDeg(std::atan2(v.x(), v.y()))); }

void PlaceClutter(const SceneGeometry& g, const std::vector<Segment>& segs, const ClutterOptions& o,
                  const CameraPose& pose, const PinholeCamera& cam, Rng& rng,
                  SceneObjects* objects) {
  if (rng.Chance(o.empty_probability)) return;
  // A label render at modest resolution tells where ground is visible in front of façades.
  RenderOptions ro;
  ro.shade = false;
  ro.draw_objects = false;
  const PinholeCamera small = cam.Scaled(256.0 / std::max(cam.width, cam.height));
  const StatusOr<RenderedScene> r = RenderScene(g, {}, pose, small, ro, nullptr, 0);
  if (!r.ok()) return;
  std::vector<cv::Point> ground;
  for (int y = 0; y < small.height; ++y) {
    for (int x = 0; x < small.width; ++x) {
      const float d = r->depth.at<float>(y, x);
      if (r->label.at<uint8_t>(y, x) == kClassGround && d >= o.min_distance_m &&
          d <= o.max_distance_m) {
        ground.push_back({x, y});
      }
    }
  }
  if (ground.empty()) return;
  struct Placed {
    Vec2 p;
    double r;
  };
  std::vector<Placed> placed;
  auto free_at = [&](const Vec2& p, double radius) {
    for (const Placed& q : placed) {
      if ((q.p - p).norm() < q.r + radius) return false;
    }
    return !g.InsideBuilding(p, 0.5) && g.DistanceToNearestWall(p, radius + 0.3) >= radius + 0.3;
  };
  auto ground_point = [&]() {
    const cv::Point px = ground[rng.Below(ground.size())];
    const Vec3 ray = pose.world_from_cam * small.BackProject(Vec2(px.x + rng.Uniform(-0.5, 0.5),
                                                                  px.y + rng.Uniform(-0.5, 0.5)));
    const double t = -pose.cam_in_world.z() / std::min(-1e-6, ray.z());
    return Vec2((pose.cam_in_world + t * ray).head<2>());
  };
  const int trees = static_cast<int>(rng.Below(o.max_trees + 1));
  const int people = static_cast<int>(rng.Below(o.max_people + 1));
  const int cars = static_cast<int>(rng.Below(o.max_cars + 1));
  const int poles = static_cast<int>(rng.Below(o.max_poles + 1));
  for (int i = 0, tries = 0; i < cars && tries < 60; ++tries) {
    const Vec2 p = ground_point();
    const auto [si, d] = NearestCarriageway(segs, p);
    if (si < 0) break;
    const Segment& s = segs[si];
    if (d < 0.4 * s.half_width_m || d > s.half_width_m - 1.0) continue;
    ClutterObject car;
    car.kind = ClutterKind::kCar;
    car.position = p;
    const Vec2 dir = (s.b - s.a).normalized();
    car.heading_rad = std::atan2(dir.y(), dir.x()) + (rng.Chance(0.5) ? 0.0 : std::numbers::pi);
    car.length_m = rng.Uniform(4.0, 4.9);
    car.width_m = rng.Uniform(1.7, 1.9);
    car.height_m = rng.Uniform(1.4, 1.65);
    car.seed = static_cast<uint32_t>(rng.Next());
    const double radius = 0.5 * car.length_m;
    if ((p - pose.cam_in_world.head<2>()).norm() < o.min_distance_m + radius) continue;
    if (!free_at(p, radius)) continue;
    placed.push_back({p, radius});
    objects->clutter.push_back(car);
    ++i;
  }
  for (int i = 0, tries = 0; i < trees && tries < 60; ++tries) {
    const Vec2 p = ground_point();
    const auto [si, d] = NearestCarriageway(segs, p);
    if (si >= 0 && d < segs[si].half_width_m + 0.6) continue;  // trees stand on sidewalks
    TreeObject t;
    t.position = p;
    t.seed = static_cast<uint32_t>(rng.Next());
    t.crown_radius_m = rng.Uniform(1.6, 3.0);
    t.crown_half_height_m = rng.Uniform(1.8, 3.0);
    t.trunk_height_m = rng.Uniform(1.8, 3.0);
    t.trunk_radius_m = rng.Uniform(0.12, 0.25);
    if ((p - pose.cam_in_world.head<2>()).norm() < o.min_distance_m + t.crown_radius_m) continue;
    if (!free_at(p, 1.0)) continue;
    placed.push_back({p, t.crown_radius_m});
    objects->trees.push_back(t);
    ++i;
  }
  for (int i = 0, tries = 0; i < poles && tries < 60; ++tries) {
    const Vec2 p = ground_point();
    const auto [si, d] = NearestCarriageway(segs, p);
    if (si < 0) break;
    const Segment& s = segs[si];
    if (d < s.half_width_m + 0.4 || d > s.half_width_m + 1.0) continue;  // at the curb
    ClutterObject pole;
    pole.kind = ClutterKind::kPole;
    pole.position = p;
    // The lamp arm reaches over the road.
    const Vec2 ab = s.b - s.a;
    const double t = std::clamp((p - s.a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
    const Vec2 to_road = s.a + t * ab - p;
    pole.heading_rad = std::atan2(to_road.y(), to_road.x());
    pole.height_m = rng.Uniform(5.0, 8.0);
    pole.length_m = rng.Uniform(1.0, 2.2);
    pole.width_m = rng.Uniform(0.14, 0.2);
    pole.seed = static_cast<uint32_t>(rng.Next());
    if ((p - pose.cam_in_world.head<2>()).norm() < o.min_distance_m) continue;
    if (!free_at(p, 0.3)) continue;
    placed.push_back({p, 0.3});
    objects->clutter.push_back(pole);
    ++i;
  }
  for (int i = 0, tries = 0; i < people && tries < 60; ++tries) {
    const Vec2 p = ground_point();
    const auto [si, d] = NearestCarriageway(segs, p);
    if (si >= 0 && d < segs[si].half_width_m - 1.0 && !rng.Chance(0.15)) continue;
    ClutterObject person;
    person.kind = ClutterKind::kPerson;
    person.position = p;
    person.heading_rad = rng.Uniform(0, 2 * std::numbers::pi);
    person.height_m = rng.Uniform(1.55, 1.92);
    person.length_m = rng.Uniform(0.25, 0.35);
    person.width_m = rng.Uniform(0.42, 0.52);
    person.seed = static_cast<uint32_t>(rng.Next());
    if (!free_at(p, 0.4)) continue;
    placed.push_back({p, 0.4});
    objects->clutter.push_back(person);
    ++i;
  }
}

}  // namespace

bool CameraSamplerOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* m) {
    if (error != nullptr) *error = m;
    return false;
  };
  if (!(camera_height_m > 0.1 && camera_height_m < 100)) return fail("camera height out of range");
  if (!(min_wall_clearance_m >= 0)) return fail("min_wall_clearance_m must be >= 0");
  if (!(sidewalk_margin_m >= 0)) return fail("sidewalk_margin_m must be >= 0");
  if (!(min_hfov_deg > 1 && max_hfov_deg >= min_hfov_deg && max_hfov_deg < 170)) {
    return fail("bad field-of-view range");
  }
  if (long_side_px < 16 || short_side_px < 16 || short_side_px > long_side_px ||
      long_side_px > 8192) {
    return fail("bad image size");
  }
  if (!(portrait_probability >= 0 && portrait_probability <= 1))
    return fail("bad portrait probability");
  if (!(min_pitch_deg >= -89 && max_pitch_deg >= min_pitch_deg && max_pitch_deg <= 89)) {
    return fail("bad pitch range");
  }
  if (!(max_abs_roll_deg >= 0 && max_abs_roll_deg < 90)) return fail("bad roll range");
  if (!(across_street_probability >= 0 && across_street_probability <= 1)) {
    return fail("bad across-street probability");
  }
  if (!(min_facade_fraction >= 0 && max_facade_fraction >= min_facade_fraction &&
        max_facade_fraction <= 1)) {
    return fail("bad façade fraction range");
  }
  if (!(min_median_facade_depth_m >= 0)) return fail("bad façade depth");
  if (min_visible_corners < 0) return fail("min_visible_corners must be >= 0");
  if (check_width_px < 16 || check_width_px > long_side_px) return fail("bad check width");
  if (max_attempts < 1) return fail("max_attempts must be >= 1");
  return true;
}

bool SensorNoiseOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* m) {
    if (error != nullptr) *error = m;
    return false;
  };
  if (!(position_error_mean_m >= 0 && position_error_max_m >= 0)) return fail("bad position error");
  if (position_error_mean_m > 0 && position_error_max_m < 0.5 * position_error_mean_m) {
    return fail("position_error_max_m too small for the mean");
  }
  if (!(heading_error_sigma_deg >= 0 && heading_error_max_deg >= 0 &&
        heading_error_max_deg <= 180)) {
    return fail("bad heading error");
  }
  if (!(tilt_error_sigma_deg >= 0 && tilt_error_max_deg >= 0 && tilt_error_max_deg < 45)) {
    return fail("bad tilt error");
  }
  if (!(reported_horizontal_accuracy_m > 0 && reported_heading_accuracy_deg > 0)) {
    return fail("reported accuracies must be positive");
  }
  return true;
}

bool ClutterOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* m) {
    if (error != nullptr) *error = m;
    return false;
  };
  if (max_trees < 0 || max_people < 0 || max_cars < 0 || max_poles < 0) {
    return fail("counts must be >= 0");
  }
  if (!(empty_probability >= 0 && empty_probability <= 1)) return fail("bad empty probability");
  if (!(min_distance_m >= 0 && max_distance_m > min_distance_m)) return fail("bad distance range");
  return true;
}

StatusOr<SampledView> SampleView(const SceneGeometry& geometry, const CameraSamplerOptions& co,
                                 const SensorNoiseOptions& no, const ClutterOptions& clo,
                                 uint64_t seed) {
  std::string error;
  if (!co.IsValid(&error)) return InvalidArgumentError("CameraSamplerOptions: " + error);
  if (!no.IsValid(&error)) return InvalidArgumentError("SensorNoiseOptions: " + error);
  if (!clo.IsValid(&error)) return InvalidArgumentError("ClutterOptions: " + error);
  const std::vector<Segment> segs = Segments(geometry.model());
  if (segs.empty()) return FailedPreconditionError("the map has no streets to stand on");
  std::vector<double> cumulative;
  double total = 0;
  for (const Segment& s : segs) {
    total += (s.b - s.a).norm();
    cumulative.push_back(total);
  }
  Rng rng(seed);
  RenderOptions check;
  check.shade = false;
  check.draw_objects = false;
  check.max_distance_m = 400;
  for (int attempt = 1; attempt <= co.max_attempts; ++attempt) {
    const double pick = rng.Uniform(0, total);
    const size_t si =
        std::min(segs.size() - 1,
                 static_cast<size_t>(std::lower_bound(cumulative.begin(), cumulative.end(), pick) -
                                     cumulative.begin()));
    const Segment& s = segs[si];
    const Vec2 dir = (s.b - s.a).normalized();
    const Vec2 perp(-dir.y(), dir.x());
    const double lateral = rng.Uniform(-(s.half_width_m + co.sidewalk_margin_m),
                                       s.half_width_m + co.sidewalk_margin_m);
    const Vec2 p = s.a + rng.Uniform() * (s.b - s.a) + lateral * perp;
    // Draw every random number of the attempt before any rejection so attempts stay aligned.
    const bool across = rng.Chance(co.across_street_probability);
    const double sign = rng.Chance(0.5) ? 1.0 : -1.0;
    const double off =
        across ? rng.Uniform(-co.max_yaw_off_perpendicular_deg, co.max_yaw_off_perpendicular_deg)
               : rng.Uniform(-30.0, 30.0);
    const double pitch = rng.Uniform(co.min_pitch_deg, co.max_pitch_deg);
    const double roll = rng.Uniform(-co.max_abs_roll_deg, co.max_abs_roll_deg);
    const double hfov = rng.Uniform(co.min_hfov_deg, co.max_hfov_deg);
    const bool portrait = rng.Chance(co.portrait_probability);
    if (geometry.InsideBuilding(p, co.camera_height_m)) continue;
    if (geometry.DistanceToNearestWall(p, co.min_wall_clearance_m) < co.min_wall_clearance_m)
      continue;

    const Vec2 base = (across ? perp : dir) * sign;
    const double heading = WrapDeg360(HeadingOf(base) + off);
    SampledView view;
    view.truth_hpr = {heading, pitch, roll};
    view.truth.world_from_cam = WorldFromCamFromHeadingPitchRoll(view.truth_hpr);
    view.truth.cam_in_world = Vec3(p.x(), p.y(), co.camera_height_m);
    const int w = portrait ? co.short_side_px : co.long_side_px;
    const int h = portrait ? co.long_side_px : co.short_side_px;
    view.camera = PinholeCamera::FromHorizontalFov(w, h, hfov);
    const PinholeCamera small =
        view.camera.Scaled(static_cast<double>(co.check_width_px) / co.long_side_px);
    const StatusOr<RenderedScene> r =
        RenderScene(geometry, {}, view.truth, small, check, nullptr, 0);
    if (!r.ok()) return r.status();
    int facade = 0;
    std::vector<float> depths;
    for (int y = 0; y < small.height; ++y) {
      for (int x = 0; x < small.width; ++x) {
        const uint8_t c = r->label.at<uint8_t>(y, x);
        if (c == kClassFacade || c == kClassWindow || c == kClassRoof) {
          ++facade;
          depths.push_back(r->depth.at<float>(y, x));
        }
      }
    }
    view.facade_fraction = static_cast<double>(facade) / (small.width * small.height);
    if (view.facade_fraction < co.min_facade_fraction ||
        view.facade_fraction > co.max_facade_fraction) {
      continue;
    }
    std::nth_element(depths.begin(), depths.begin() + depths.size() / 2, depths.end());
    if (depths[depths.size() / 2] < co.min_median_facade_depth_m) continue;
    view.visible_corners = CountVisibleCorners(geometry, view.truth, small, r->depth);
    if (view.visible_corners < co.min_visible_corners) continue;
    view.attempts = attempt;

    // The phone's sensor pose.
    const double sigma = no.position_error_mean_m / std::sqrt(std::numbers::pi / 2.0);
    const double dist = TruncatedRayleigh(rng, sigma, no.position_error_max_m);
    const double angle = rng.Uniform(0, 2 * std::numbers::pi);
    view.sensor_position =
        view.truth.cam_in_world + Vec3(dist * std::cos(angle), dist * std::sin(angle), 0.0);
    view.sensor_position_error_m = dist;
    view.sensor_hpr.heading_deg = WrapDeg360(
        heading + TruncatedNormal(rng, no.heading_error_sigma_deg, no.heading_error_max_deg));
    view.sensor_hpr.pitch_deg =
        pitch + TruncatedNormal(rng, no.tilt_error_sigma_deg, no.tilt_error_max_deg);
    view.sensor_hpr.roll_deg =
        roll + TruncatedNormal(rng, no.tilt_error_sigma_deg, no.tilt_error_max_deg);
    view.sensor_rotation_error_deg = RotationAngleBetweenDeg(
        WorldFromCamFromHeadingPitchRoll(view.sensor_hpr), view.truth.world_from_cam);

    PlaceClutter(geometry, segs, clo, view.truth, view.camera, rng, &view.objects);
    return view;
  }
  return FailedPreconditionError("no acceptable view in " + std::to_string(co.max_attempts) +
                                 " attempts (streets without façades in view?)");
}

}  // namespace citypose
