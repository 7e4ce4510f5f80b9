// The translation stage (issue 6) on exact synthetic cases: eq. 9 recovers a known translation,
// the eq. 10 scorer prefers the true pose over shifted ones on a rendered scene, and the whole
// stage (label-derived p(façade), true then estimated rotation) recovers seeded poses.

#include "core/estimate/translation.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <memory>
#include <numbers>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <random>
#include <span>
#include <string>

#include "core/estimate/column_evidence.h"
#include "core/estimate/localizer.h"
#include "core/estimate/pose_scorer.h"
#include "core/estimate/position_uncertainty.h"
#include "core/estimate/segmenter_probability.h"
#include "core/estimate/translation_from_two_corners.h"
#include "core/estimate/translation_hypotheses.h"
#include "core/estimate/upright_rectification.h"
#include "core/geo/local_frame.h"
#include "core/geo/rotation.h"
#include "core/map/city_map.h"
#include "core/map/in_memory_tile_source.h"
#include "core/map/tile_test_util.h"
#include "core/synth/camera_sampler.h"
#include "core/synth/osm_scene_loader.h"
#include "core/synth/scene_geometry.h"
#include "core/synth/scene_renderer.h"
#include "core/vision/patch_classifier_segmenter.h"

namespace citypose {
namespace {

constexpr double kLat = 40.7203;
constexpr double kLon = -73.9890;

Building MakeBuilding(uint32_t index, const std::vector<Eigen::Vector2d>& footprint,
                      double height_m) {
  return testing::MakeEnuBuilding(LocalEnuFrame(kLat, kLon), index, footprint, height_m);
}

// An irregular grid of blocks (so no two street views look alike within the search radius),
// each block two or three buildings of different heights, set back by different amounts.
std::vector<Building> City() {
  std::vector<Building> out;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> height(9.0, 30.0);
  std::uniform_real_distribution<double> jitter(-3.0, 3.0);
  const double xs[] = {-130, -82, -40, 6, 50, 98};
  const double ys[] = {-125, -76, -30, 14, 60, 104};
  for (int i = 0; i + 1 < 6; ++i) {
    for (int j = 0; j + 1 < 6; ++j) {
      const double x0 = xs[i] + 7 + jitter(rng), x1 = xs[i + 1] - 7 + jitter(rng);
      const double y0 = ys[j] + 7 + jitter(rng), y1 = ys[j + 1] - 7 + jitter(rng);
      // Split along x into parts with their own front line (set-backs make corners).
      const int parts = 2 + (i + j) % 2;
      for (int k = 0; k < parts; ++k) {
        const double a = x0 + (x1 - x0) * k / parts + (k > 0 ? 1.0 : 0.0);
        const double b = x0 + (x1 - x0) * (k + 1) / parts;
        const double inset = (k % 2) * 2.5;
        out.push_back(MakeBuilding(
            static_cast<uint32_t>(out.size()),
            {{a, y0 + inset}, {b, y0 + inset}, {b, y1 - inset}, {a, y1 - inset}}, height(rng)));
      }
    }
  }
  return out;
}

const CityMap& TestMap() {
  static const CityMap* map = [] {
    StatusOr<std::shared_ptr<InMemoryTileSource>> source = InMemoryTileSource::Create(City());
    EXPECT_TRUE(source.ok()) << source.status().ToString();
    StatusOr<CityMap> city = CityMap::Create(*source);
    EXPECT_TRUE(city.ok()) << city.status().ToString();
    return new CityMap(std::move(city).value());
  }();
  return *map;
}

// The city for the renderer, with its streets (where the camera sampler stands people).
const SceneGeometry& Geometry() {
  static const SceneGeometry* geometry = [] {
    SceneModel model = SceneModelFromBuildings(LocalEnuFrame(kLat, kLon), City());
    for (double x : {-130.0, -82.0, -40.0, 6.0, 50.0, 98.0}) {
      model.streets.push_back({{{x, -140.0}, {x, 120.0}}, 4.0, true});
    }
    for (double y : {-125.0, -76.0, -30.0, 14.0, 60.0, 104.0}) {
      model.streets.push_back({{{-145.0, y}, {115.0, y}}, 4.0, true});
    }
    StatusOr<SceneGeometry> g = SceneGeometry::Build(std::move(model));
    EXPECT_TRUE(g.ok()) << g.status().ToString();
    return new SceneGeometry(std::move(g).value());
  }();
  return *geometry;
}

struct Scene {
  PinholeCamera camera;
  CameraPose truth;  // in the ENU frame at (kLat, kLon)
  RenderedScene render;
};

// A camera-sampler view (the paper's sensor noise) rendered without clutter.
struct SampledScene {
  Scene scene;
  SampledView view;
};
SampledScene Sample(uint64_t seed) {
  CameraSamplerOptions camera;
  camera.long_side_px = 640;
  camera.short_side_px = 480;
  camera.portrait_probability = 0.0;
  StatusOr<SampledView> v = SampleView(Geometry(), camera, {}, {}, seed);
  EXPECT_TRUE(v.ok()) << v.status().ToString();
  SampledScene out;
  out.view = *v;
  out.scene.camera = v->camera;
  out.scene.truth = v->truth;
  RenderOptions options;
  options.photometric.enabled = false;
  StatusOr<RenderedScene> r =
      RenderScene(Geometry(), {}, v->truth, v->camera, options, nullptr, seed);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  out.scene.render = std::move(r).value();
  return out;
}

LatLon ToLatLon(const Eigen::Vector2d& p) {
  const Wgs84Point w = LocalEnuFrame(kLat, kLon).Wgs84FromEnu({p.x(), p.y(), 0.0});
  return {w.lat, w.lon};
}

TEST(TranslationFromTwoCornersTest, RecoversAKnownTranslationExactly) {
  const Eigen::Vector2d t(3.25, -7.5);
  const double heading = DegToRad(37.0);
  const double fx = 800.0, cx = 511.5;
  // Corners placed on the rays of columns 200 and 850 at depths 14 and 31.
  const Eigen::Vector2d d1 = ColumnBearing(heading, 200.0, fx, cx);
  const Eigen::Vector2d d2 = ColumnBearing(heading, 850.0, fx, cx);
  const Eigen::Vector2d c1 = t + 14.0 * d1;
  const Eigen::Vector2d c2 = t + 31.0 * d2;
  const std::optional<TwoCornerSolution> s = TranslationFromTwoCorners(d1, c1, d2, c2);
  ASSERT_TRUE(s.has_value());
  EXPECT_NEAR(s->position.x(), t.x(), 1e-9);
  EXPECT_NEAR(s->position.y(), t.y(), 1e-9);
  EXPECT_NEAR(s->depth1, 14.0, 1e-9);
  EXPECT_NEAR(s->depth2, 31.0, 1e-9);
}

TEST(TranslationFromTwoCornersTest, RejectsDegenerateAndBehindCases) {
  const Eigen::Vector2d d(0.2, 1.0);
  // Parallel bearings: singular.
  EXPECT_FALSE(TranslationFromTwoCorners(d, {2, 10}, d, {4, 20}).has_value());
  // Coincident corners.
  EXPECT_FALSE(TranslationFromTwoCorners(d, {2, 10}, {-0.3, 1.0}, {2, 10}).has_value());
  // Swapped corners (left-right order violated): the solution puts a corner behind.
  const Eigen::Vector2d d1(-0.3, 1.0), d2(0.3, 1.0);
  const Eigen::Vector2d c1 = 10.0 * d1, c2 = 10.0 * d2;
  ASSERT_TRUE(TranslationFromTwoCorners(d1, c1, d2, c2).has_value());
  EXPECT_FALSE(TranslationFromTwoCorners(d1, c2, d2, c1).has_value());
  // Non-finite.
  EXPECT_FALSE(TranslationFromTwoCorners({NAN, 1.0}, c1, d2, c2).has_value());
}

TEST(UprightViewTest, VerticalLinesBecomeColumns) {
  const PinholeCamera camera = PinholeCamera::FromHorizontalFov(640, 480, 60.0);
  const Eigen::Matrix3d r = WorldFromCamFromHeadingPitchRoll({75.0, 12.0, -3.0});
  StatusOr<UprightView> view = MakeUprightView(camera, r);
  ASSERT_TRUE(view.ok()) << view.status().ToString();
  EXPECT_NEAR(RadToDeg(view->heading_rad), 75.0, 1e-9);
  // A vertical 3D line 20 m ahead: its photo projections map to one upright column.
  const Eigen::Vector3d base =
      20.0 * Eigen::Vector3d(std::sin(DegToRad(80.0)), std::cos(DegToRad(80.0)), 0.0);
  double u0 = NAN;
  for (double z = -1.0; z <= 12.0; z += 1.3) {
    const Eigen::Vector3d x_cam = r.transpose() * (base + Eigen::Vector3d(0, 0, z - 1.6));
    const std::optional<Eigen::Vector2d> px = camera.Project(x_cam);
    ASSERT_TRUE(px.has_value());
    const Eigen::Vector3d h = view->upright_from_photo * Eigen::Vector3d(px->x(), px->y(), 1.0);
    if (std::isnan(u0)) u0 = h.x() / h.z();
    EXPECT_NEAR(h.x() / h.z(), u0, 1e-6);
  }
  // That column's bearing is the line's direction.
  const Eigen::Vector2d d = ColumnBearing(view->heading_rad, u0, view->camera.fx, view->camera.cx);
  EXPECT_NEAR(std::atan2(d.x(), d.y()), DegToRad(80.0), 1e-9);
}

TEST(ColumnEvidenceTest, FindsTheVerticalEdgesOfASyntheticFacade) {
  // Two bright façade bands on a dark background, windows in between with strong edges.
  cv::Mat grey(200, 300, CV_8U, cv::Scalar(40));
  cv::Mat p(200, 300, CV_32F, cv::Scalar(0.1));
  cv::Mat windows(200, 300, CV_8U, cv::Scalar(0));
  cv::rectangle(grey, cv::Rect(50, 40, 80, 160), cv::Scalar(170), cv::FILLED);
  cv::rectangle(grey, cv::Rect(180, 70, 70, 130), cv::Scalar(120), cv::FILLED);
  cv::rectangle(p, cv::Rect(50, 40, 80, 160), cv::Scalar(0.9), cv::FILLED);
  cv::rectangle(p, cv::Rect(180, 70, 70, 130), cv::Scalar(0.9), cv::FILLED);
  for (int x = 60; x < 120; x += 20) {
    cv::rectangle(grey, cv::Rect(x, 60, 8, 20), cv::Scalar(0), cv::FILLED);
    cv::rectangle(windows, cv::Rect(x - 1, 59, 10, 22), cv::Scalar(255), cv::FILLED);
  }
  // Texture noise so the Gamma fit sees a spread of column sums.
  cv::Mat noise(200, 300, CV_8U);
  cv::randu(noise, 0, 12);
  grey += noise;
  StatusOr<ColumnEvidence> e = ComputeColumnEvidence(grey, p, windows, cv::Mat());
  ASSERT_TRUE(e.ok()) << e.status().ToString();
  std::vector<int> expected = {50, 129, 180, 249};
  for (int u : expected) {
    bool found = false;
    for (int c : e->columns) found |= std::abs(c - u) <= 1;
    EXPECT_TRUE(found) << "edge at column " << u << " missed";
  }
  for (int c : e->columns) {
    EXPECT_FALSE(c > 58 && c < 122) << "window edge at column " << c << " selected";
  }
  EXPECT_GT(e->gamma_shape, 0.0);
  EXPECT_GT(e->threshold, 0.0);
}

// A seeded scene seen from its true pose: the map about the camera (at the ENU origin), the
// upright view and the label oracle's p(façade) warped into it.
struct UprightTruth {
  LocalMap local;
  UprightView view;
  cv::Mat probability;
  cv::Mat valid;
};

std::optional<UprightTruth> MakeUprightTruth(uint64_t seed) {
  const SampledScene sampled = Sample(seed);
  const Scene& scene = sampled.scene;
  const Eigen::Vector2d position = scene.truth.cam_in_world.head<2>();
  StatusOr<LocalMap> local = TestMap().QueryNeighbourhood(ToLatLon(position), 200.0);
  StatusOr<UprightView> view = MakeUprightView(scene.camera, scene.truth.world_from_cam);
  if (!local.ok() || !view.ok()) return std::nullopt;
  const FacadeProbabilityMap prob = FacadeProbabilityFromLabels(scene.render.label);
  UprightTruth t{std::move(local).value(), std::move(view).value(), cv::Mat(), cv::Mat()};
  t.probability = WarpToUpright(prob.facade, t.view, cv::INTER_LINEAR);
  t.valid = UprightValidMask(prob.facade.size(), t.view);
  return t;
}

TEST(PoseScorerTest, PrefersTheTruePoseOverShiftedOnes) {
  std::optional<UprightTruth> t = MakeUprightTruth(1);
  ASSERT_TRUE(t.has_value());
  const LocalMap* local = &t->local;
  const UprightView* view = &t->view;
  StatusOr<PoseScorer> scorer = PoseScorer::Create(t->probability, t->valid, view->camera, 1.6);
  ASSERT_TRUE(scorer.ok()) << scorer.status().ToString();
  const double truth = scorer->Score(local->index, {0.0, 0.0}, view->heading_rad);
  for (double shift : {0.5, 1.0, 2.0, 5.0}) {
    for (int k = 0; k < 8; ++k) {
      const double a = k * std::numbers::pi / 4;
      const Eigen::Vector2d p = shift * Eigen::Vector2d(std::cos(a), std::sin(a));
      if (local->index.BuildingContaining(p).has_value()) continue;
      EXPECT_LT(scorer->Score(local->index, p, view->heading_rad), truth)
          << "shift " << shift << " m at " << k * 45 << " deg";
    }
  }
  for (double dyaw : {-1.0, -0.3, 0.3, 1.0}) {
    EXPECT_LT(scorer->Score(local->index, {0.0, 0.0}, view->heading_rad + DegToRad(dyaw)), truth);
  }
  // The coarse screen agrees with the full score's ranking of truth vs a 5 m shift.
  EXPECT_GT(scorer->Score(local->index, {0.0, 0.0}, view->heading_rad, 4),
            scorer->Score(local->index, {5.0, 0.0}, view->heading_rad, 4));
}

// below_horizon_weight scales exactly the rows under the horizon: at 0 what the photo shows
// there cannot change the score, at 1 it does; out-of-range weights are refused.
TEST(PoseScorerTest, BelowHorizonWeightScalesOnlyTheRowsUnderTheHorizon) {
  std::optional<UprightTruth> t = MakeUprightTruth(1);
  ASSERT_TRUE(t.has_value());
  const LocalMap* local = &t->local;
  const UprightView* view = &t->view;
  const cv::Mat& up = t->probability;
  cv::Mat flipped_below = up.clone();
  const int horizon = static_cast<int>(std::ceil(view->camera.cy + 1e-9));
  cv::Mat lower = flipped_below.rowRange(horizon, up.rows);
  lower = 1.0 - lower;
  const auto score = [&](const cv::Mat& p, double weight) {
    PoseScorerOptions options;
    options.below_horizon_weight = weight;
    StatusOr<PoseScorer> scorer = PoseScorer::Create(p, cv::Mat(), view->camera, 1.6, options);
    EXPECT_TRUE(scorer.ok()) << scorer.status().ToString();
    return scorer.ok() ? scorer->Score(local->index, {0.0, 0.0}, view->heading_rad) : 0.0;
  };
  EXPECT_NEAR(score(up, 0.0), score(flipped_below, 0.0), 1e-6);
  EXPECT_GT(std::abs(score(up, 1.0) - score(flipped_below, 1.0)), 1.0);
  PoseScorerOptions bad;
  bad.below_horizon_weight = 1.5;
  EXPECT_FALSE(PoseScorer::Create(up, cv::Mat(), view->camera, 1.6, bad).ok());
}

// Eq. 9 on the detected columns and the map's corners puts a hypothesis next to the truth
// whenever the photo shows two building corners; most sampled views do.
TEST(TranslationHypothesesTest, TheTruePositionIsAmongTheHypotheses) {
  constexpr int kScenes = 6;
  int found = 0;
  for (int k = 0; k < kScenes; ++k) {
    const SampledScene sampled = Sample(300 + k);
    const Scene& scene = sampled.scene;
    const Eigen::Vector2d sensor = sampled.view.sensor_position.head<2>();
    StatusOr<LocalMap> local = TestMap().QueryNeighbourhood(ToLatLon(sensor), 150.0);
    ASSERT_TRUE(local.ok());
    const Eigen::Vector2d truth =
        local->frame.EnuFromWgs84(ToLatLon(scene.truth.cam_in_world.head<2>())).head<2>();
    StatusOr<UprightView> view = MakeUprightView(scene.camera, scene.truth.world_from_cam);
    ASSERT_TRUE(view.ok());
    cv::Mat grey;
    cv::cvtColor(scene.render.photo, grey, cv::COLOR_BGR2GRAY);
    const FacadeProbabilityMap prob = FacadeProbabilityFromLabels(scene.render.label);
    StatusOr<ColumnEvidence> e =
        ComputeColumnEvidence(WarpToUpright(grey, *view, cv::INTER_LINEAR, true),
                              WarpToUpright(prob.facade, *view, cv::INTER_LINEAR, true),
                              WarpToUpright(prob.window_mask, *view, cv::INTER_NEAREST),
                              UprightValidMask(grey.size(), *view));
    ASSERT_TRUE(e.ok());
    std::vector<TranslationHypothesis> hyps;
    HypothesisStats stats;
    for (const Eigen::Vector2d& start :
         {Eigen::Vector2d(0, 0), Eigen::Vector2d(12.5, 0), Eigen::Vector2d(-12.5, 0),
          Eigen::Vector2d(0, 12.5), Eigen::Vector2d(0, -12.5)}) {
      GenerateTranslationHypotheses(*local, start, {0.0, 0.0}, view->heading_rad, view->camera,
                                    e->columns, {}, 0, &hyps, &stats);
    }
    double nearest = 1e9;
    for (const TranslationHypothesis& h : hyps) {
      nearest = std::min(nearest, (h.position - truth).norm());
      EXPECT_LE(h.position.norm(), 28.0 + 1e-9);
      EXPECT_FALSE(local->index.BuildingContaining(h.position).has_value());
    }
    std::printf("scene %d: %zu columns, %d corners, %zu hypotheses, nearest %.2f m\n", k,
                e->columns.size(), stats.corners, hyps.size(), nearest);
    if (nearest < 0.5) ++found;
  }
  EXPECT_GE(found, kScenes / 2);
}

// A sampled scene ready for the translation stage at the true rotation: the map about the
// sensor position (the ENU origin), the true position in it, p(façade) from the label image.
struct TrueRotationCase {
  SampledScene s;
  LocalMap local;
  Eigen::Vector2d truth;
  FacadeProbabilityMap prob;

  // At the true rotation, or at `world_from_cam` when given, with `alternatives` headings.
  StatusOr<TranslationEstimate> Run(const TranslationOptions& options,
                                    const Eigen::Matrix3d* world_from_cam = nullptr,
                                    std::span<const double> alternatives = {}) const {
    return EstimateTranslation(
        s.scene.render.photo, prob, s.scene.camera,
        world_from_cam != nullptr ? *world_from_cam : s.scene.truth.world_from_cam, 1.6,
        Eigen::Vector2d::Zero(), local, options, nullptr, alternatives);
  }
};

StatusOr<TrueRotationCase> MakeTrueRotationCase(uint64_t seed) {
  SampledScene sampled = Sample(seed);
  StatusOr<LocalMap> local =
      TestMap().QueryNeighbourhood(ToLatLon(sampled.view.sensor_position.head<2>()), 150.0);
  if (!local.ok()) return local.status();
  const Eigen::Vector2d truth =
      local->frame.EnuFromWgs84(ToLatLon(sampled.scene.truth.cam_in_world.head<2>())).head<2>();
  FacadeProbabilityMap prob = FacadeProbabilityFromLabels(sampled.scene.render.label);
  return TrueRotationCase{std::move(sampled), std::move(local).value(), truth, std::move(prob)};
}

// The whole stage on seeded camera-sampler scenes (sensor noise like the paper's phone), with
// the true rotation. Not every view shows two building corners, so the bar is on the share
// recovered, and on confident answers being right.
TEST(TranslationTest, RecoversSeededPosesWithTheTrueRotation) {
  constexpr int kScenes = 8;
  int within_half_m = 0;
  int localized = 0;
  for (int k = 0; k < kScenes; ++k) {
    StatusOr<TrueRotationCase> c = MakeTrueRotationCase(100 + k);
    ASSERT_TRUE(c.ok()) << c.status().ToString();
    const SampledScene& s = c->s;
    const Eigen::Vector2d& truth = c->truth;
    StatusOr<TranslationEstimate> est = c->Run({});
    ASSERT_TRUE(est.ok()) << est.status().ToString();
    const double error = (est->position - truth).norm();
    if (error < 0.5) ++within_half_m;
    if (est->localized) {
      ++localized;
      EXPECT_LT(error, 1.0) << "scene " << k << " confident but wrong: " << est->message;
      // A confident answer is pinned in both directions, far inside the fix's 10 m.
      EXPECT_LT(EllipseFromCovariance(est->position_covariance).semi_major_m, 2.0) << "scene " << k;
    }
    EXPECT_LT(std::abs(RadToDeg(est->yaw_correction_rad)), 1.0) << "scene " << k;
    std::printf("scene %d: sensor %.1f m off, error %.2f m, %s\n", k,
                s.view.sensor_position_error_m, error, est->message.c_str());
  }
  EXPECT_GE(within_half_m, kScenes * 5 / 8);
  EXPECT_GE(localized, kScenes / 2);
}

// Merging the eq. 9 hypotheses that solve to nearly the same place (hypothesis_merge_m) leaves
// fewer to screen and the same answers: the refinement moves farther than the merge square.
TEST(TranslationTest, MergedHypothesesKeepTheAnswers) {
  constexpr int kScenes = 8;
  double merged = 0.0;
  for (int k = 0; k < kScenes; ++k) {
    StatusOr<TrueRotationCase> c = MakeTrueRotationCase(100 + k);
    ASSERT_TRUE(c.ok()) << c.status().ToString();
    // Odd scenes with the cuts this change is for: the merge runs before max_screened and the
    // pre-screen's keep, so there it changes which hypotheses survive them.
    TranslationOptions on;
    if (k % 2 == 1) {
      on.max_screened = 150;
      on.prescreen_keep = 60;
    }
    TranslationOptions off = on;
    off.hypothesis_merge_m = 0.0;
    StatusOr<TranslationEstimate> all = c->Run(off);
    StatusOr<TranslationEstimate> fewer = c->Run(on);
    ASSERT_TRUE(all.ok() && fewer.ok());
    EXPECT_EQ(all->counters.at("mergedHypotheses"), 0.0);
    EXPECT_EQ(fewer->counters.at("translationHypotheses") + fewer->counters.at("mergedHypotheses"),
              all->counters.at("translationHypotheses"))
        << "scene " << k;
    merged += fewer->counters.at("mergedHypotheses");
    const double error_all = (all->position - c->truth).norm();
    const double error_fewer = (fewer->position - c->truth).norm();
    // Within a few nats and centimetres (measured: at most 4 nats and 3 cm; merging 5 m
    // squares loses up to 2600 nats and 28 cm on these scenes).
    EXPECT_GT(fewer->log_likelihood, all->log_likelihood - 10.0) << "scene " << k;
    EXPECT_LT(error_fewer, error_all + 0.05) << "scene " << k;
    EXPECT_EQ(fewer->localized, all->localized) << "scene " << k;
  }
  EXPECT_GT(merged, 0.0);
  TranslationOptions negative;
  negative.hypothesis_merge_m = -0.1;
  std::string why;
  EXPECT_FALSE(negative.IsValid(&why));
  EXPECT_NE(why.find("hypothesis_merge_m"), std::string::npos) << why;
}

// The grid starts alone find the place: with every eq. 9 solution rejected (no corner can be
// a kilometre deep) and no circle starts, without the grid only the sensor position is scored.
TEST(TranslationTest, GridStartsFindThePoseWithoutCornerHypotheses) {
  constexpr int kScenes = 8;
  int with_grid = 0;
  int without_grid = 0;
  for (int k = 0; k < kScenes; ++k) {
    StatusOr<TrueRotationCase> c = MakeTrueRotationCase(100 + k);
    ASSERT_TRUE(c.ok()) << c.status().ToString();
    const Eigen::Vector2d& truth = c->truth;
    for (double spacing : {2.0, 0.0}) {
      TranslationOptions options;
      options.hypotheses.min_depth_m = 1000.0;
      options.num_circle_starts = 0;
      options.grid_spacing_m = spacing;
      options.restart_directions = 0;  // they would walk from the sensor position too
      StatusOr<TranslationEstimate> est = c->Run(options);
      ASSERT_TRUE(est.ok()) << est.status().ToString();
      EXPECT_EQ(est->counters.at("translationHypotheses"), 0.0);
      const int within_1m = (est->position - truth).norm() < 1.0 ? 1 : 0;
      if (spacing > 0.0) {
        with_grid += within_1m;
        EXPECT_GT(est->counters.at("gridStarts"), 100.0);
      } else {
        without_grid += within_1m;
      }
    }
  }
  std::printf("within 1 m: %d of %d with the grid, %d without\n", with_grid, kScenes, without_grid);
  EXPECT_GE(with_grid, kScenes / 2);
  EXPECT_LE(without_grid, 1);
}

// The error ellipse says what the photo decides: facing the middle of one long, uniform wall
// 20 m away, the distance to the wall is fixed to centimetres and the position along it not at
// all (no corner in view), so the ellipse is long along the wall (east-west), short across it,
// and its long axis is bounded by the fix's accuracy.
TEST(TranslationTest, ErrorEllipseIsLongAlongASingleWall) {
  const LocalEnuFrame frame(kLat, kLon);
  const std::vector<Building> wall = {
      MakeBuilding(0, {{-300.0, 20.0}, {300.0, 20.0}, {300.0, 40.0}, {-300.0, 40.0}}, 15.0)};
  StatusOr<std::shared_ptr<InMemoryTileSource>> source = InMemoryTileSource::Create(wall);
  ASSERT_TRUE(source.ok()) << source.status().ToString();
  StatusOr<CityMap> city = CityMap::Create(*source);
  ASSERT_TRUE(city.ok()) << city.status().ToString();
  StatusOr<SceneGeometry> geometry = SceneGeometry::Build(SceneModelFromBuildings(frame, wall));
  ASSERT_TRUE(geometry.ok()) << geometry.status().ToString();

  const PinholeCamera camera = PinholeCamera::FromHorizontalFov(640, 480, 60.0);
  CameraPose truth;
  truth.world_from_cam = WorldFromCamFromHeadingPitchRoll({0.0, 0.0, 0.0});  // facing north
  truth.cam_in_world = {0.0, 0.0, 1.6};
  RenderOptions render;
  render.photometric.enabled = false;
  StatusOr<RenderedScene> r = RenderScene(*geometry, {}, truth, camera, render, nullptr, 5);
  ASSERT_TRUE(r.ok()) << r.status().ToString();

  // The sensor 3 m east and 2 m south of the truth; the map in the sensor's frame.
  const Eigen::Vector2d sensor_in_truth(3.0, -2.0);
  StatusOr<LocalMap> local = city->QueryNeighbourhood(ToLatLon(sensor_in_truth), 400.0);
  ASSERT_TRUE(local.ok()) << local.status().ToString();
  const Eigen::Vector2d truth_in_local =
      local->frame.EnuFromWgs84(ToLatLon(Eigen::Vector2d::Zero())).head<2>();
  TranslationOptions options;
  options.sensor_accuracy_m = 8.0;
  // Pitch against distance is a flat valley of one wall's likelihood (both move its top and
  // foot rows); the test is about the ellipse, so the tilt stays the true one.
  options.refine_tilt_step_deg = 0.0;
  StatusOr<TranslationEstimate> est =
      EstimateTranslation(r->photo, FacadeProbabilityFromLabels(r->label), camera,
                          truth.world_from_cam, 1.6, Eigen::Vector2d::Zero(), *local, options);
  ASSERT_TRUE(est.ok()) << est.status().ToString();
  const ErrorEllipse e = EllipseFromCovariance(est->position_covariance);
  std::printf(
      "one wall: answer %+.2f %+.2f m off (east, north), ellipse %.2f x %.2f m at %.1f "
      "deg, %s\n",
      est->position.x() - truth_in_local.x(), est->position.y() - truth_in_local.y(),
      e.semi_major_m, e.semi_minor_m, e.major_axis_heading_deg, est->message.c_str());
  EXPECT_LT(std::abs(est->position.y() - truth_in_local.y()), 0.3);  // the distance is seen
  EXPECT_NEAR(e.major_axis_heading_deg, 90.0, 5.0);
  EXPECT_LT(e.semi_minor_m, 0.6);
  EXPECT_GT(e.semi_major_m, 4.0);
  EXPECT_LE(e.semi_major_m, std::hypot(8.0, options.uncertainty.floor_m) + 1e-9);
  EXPECT_EQ(est->counters.count("curvatureEE"), 1u);
}

// Restarts around the winner only ever replace it by a pose that scores better on all columns,
// and on seeded scenes they find such poses: the axis-aligned search had stopped in a local
// optimum (a clear escape: much likelier and nearer the truth). A small gain may also move the
// answer along a flat direction of the likelihood, so the bar is on the likelihood.
TEST(TranslationTest, RestartsAroundTheWinnerOnlyImproveTheLikelihood) {
  constexpr int kScenes = 12;
  int improved_scenes = 0;
  int clear_escapes = 0;
  for (int k = 0; k < kScenes; ++k) {
    StatusOr<TrueRotationCase> c = MakeTrueRotationCase(100 + k);
    ASSERT_TRUE(c.ok()) << c.status().ToString();
    TranslationOptions without;
    without.restart_directions = 0;
    StatusOr<TranslationEstimate> a = c->Run(without);
    StatusOr<TranslationEstimate> b = c->Run({});
    ASSERT_TRUE(a.ok() && b.ok());
    EXPECT_EQ(a->counters.count("restartsImproved"), 0u);
    ASSERT_EQ(b->counters.count("restartsImproved"), 1u);
    EXPECT_GE(b->log_likelihood, a->log_likelihood - 1e-6) << "scene " << k;
    // Restarts stay where the search may go: inside the disc, outside the buildings.
    EXPECT_LE(b->position.norm(), TranslationOptions().hypotheses.search_radius_m + 1e-9);
    EXPECT_FALSE(c->local.index.BuildingContaining(b->position).has_value()) << "scene " << k;
    const double error_without = (a->position - c->truth).norm();
    const double error_with = (b->position - c->truth).norm();
    if (b->counters.at("restartsImproved") > 0.0) {
      ++improved_scenes;
      EXPECT_GT(b->log_likelihood, a->log_likelihood) << "scene " << k;
    }
    if (b->log_likelihood - a->log_likelihood > 50.0 && error_with < error_without - 0.1) {
      ++clear_escapes;
    }
    std::printf("scene %d: %.2f m without restarts, %.2f m with, log-likelihood %+.1f\n", k,
                error_without, error_with, b->log_likelihood - a->log_likelihood);
  }
  std::printf("restarts improved %d of %d scenes, %d clearly\n", improved_scenes, kScenes,
              clear_escapes);
  EXPECT_GE(improved_scenes, 1);
  EXPECT_GE(clear_escapes, 1);
}

// A heading 15 degrees off is outside the refinement's yaw range: only an alternative heading
// hypothesis at the true one lets the stage find the pose (and turn the rotation back). A decoy
// alternative 30 degrees the other way must not win, and alternatives inside the refinement's
// range of one already searched, or not finite, are dropped.
TEST(TranslationTest, AlternativeHeadingsRecoverAYawOutsideTheRefinementRange) {
  constexpr int kScenes = 8;
  int with_alternatives = 0;
  int without_alternatives = 0;
  for (int k = 0; k < kScenes; ++k) {
    StatusOr<TrueRotationCase> c = MakeTrueRotationCase(100 + k);
    ASSERT_TRUE(c.ok()) << c.status().ToString();
    const Eigen::Matrix3d& truth_r = c->s.scene.truth.world_from_cam;
    const Eigen::Matrix3d wrong_r = RotationZ(DegToRad(15.0)) * truth_r;
    const double to_truth =
        DegToRad(std::remainder(HeadingPitchRollFromWorldFromCam(truth_r).heading_deg -
                                    HeadingPitchRollFromWorldFromCam(wrong_r).heading_deg,
                                360.0));
    ASSERT_NEAR(std::abs(RadToDeg(to_truth)), 15.0, 1e-6);
    const std::vector<double> alternatives = {to_truth, -2.0 * to_truth, to_truth + 0.01,
                                              std::nan("")};
    int within_1m[2] = {0, 0};
    for (const bool use : {false, true}) {
      StatusOr<TranslationEstimate> est = c->Run(
          {}, &wrong_r, use ? std::span<const double>(alternatives) : std::span<const double>());
      ASSERT_TRUE(est.ok()) << est.status().ToString();
      EXPECT_EQ(est->counters.at("headingHypotheses"), use ? 3.0 : 1.0);
      const double error = (est->position - c->truth).norm();
      within_1m[use] = error < 1.0 ? 1 : 0;
      const double rotation_error = RotationAngleBetweenDeg(est->world_from_cam, truth_r);
      if (use && error < 1.0) {
        EXPECT_LT(rotation_error, 1.0) << "scene " << k;
        EXPECT_NEAR(est->yaw_correction_rad, to_truth, DegToRad(1.0)) << "scene " << k;
      }
      std::printf("scene %d, %s alternatives: error %.2f m, rotation %.2f deg\n", k,
                  use ? "with" : "without", error, rotation_error);
    }
    without_alternatives += within_1m[0];
    with_alternatives += within_1m[1];
  }
  EXPECT_GE(with_alternatives, kScenes * 5 / 8);
  EXPECT_LE(without_alternatives, kScenes / 4);
}

// Alternatives that are all dropped (inside twice the yaw range, not finite, more than 45
// degrees off) leave the stage exactly as with none; offsets are wrapped.
TEST(TranslationTest, DroppedAlternativeHeadingsChangeNothing) {
  StatusOr<TrueRotationCase> c = MakeTrueRotationCase(100);
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  const auto run = [&](std::vector<double> alternatives) {
    return c->Run({}, nullptr, alternatives);
  };
  StatusOr<TranslationEstimate> none = run({});
  StatusOr<TranslationEstimate> dropped =
      run({0.01, -0.05, std::nan(""), DegToRad(60.0), DegToRad(-170.0)});
  ASSERT_TRUE(none.ok() && dropped.ok());
  EXPECT_EQ(dropped->counters.at("headingHypotheses"), 1.0);
  EXPECT_EQ(dropped->position, none->position);
  EXPECT_EQ(dropped->log_likelihood, none->log_likelihood);
  EXPECT_EQ(dropped->runner_up_log_likelihood, none->runner_up_log_likelihood);
  EXPECT_EQ(dropped->confidence, none->confidence);
  EXPECT_EQ(dropped->counters, none->counters);
  // 400 degrees is 40 (offsets are wrapped before the 45-degree cut), 10 from 30; -25 is within
  // twice the yaw range of -20.
  StatusOr<TranslationEstimate> wrapped =
      run({DegToRad(30.0), DegToRad(400.0), DegToRad(-20.0), DegToRad(-25.0)});
  ASSERT_TRUE(wrapped.ok());
  EXPECT_EQ(wrapped->counters.at("headingHypotheses"), 4.0);
}

// A seeded scene as a Localize() request from its noisy sensor, with its label image as the
// p(façade) oracle.
struct LocalizeCase {
  SampledScene s;
  LocalizeQuery query;
  LocalizerOptions options;
};

LocalizeCase MakeLocalizeCase(uint64_t seed) {
  LocalizeCase c{Sample(seed), {}, {}};
  c.query.image = c.s.scene.render.photo;
  c.query.camera = c.s.scene.camera;
  c.query.sensor.position = ToLatLon(c.s.view.sensor_position.head<2>());
  c.query.sensor.world_from_cam = WorldFromCamFromHeadingPitchRoll(c.s.view.sensor_hpr);
  const cv::Mat label = c.s.scene.render.label;
  c.options.facade_probability = [label](const cv::Mat&) -> StatusOr<FacadeProbabilityMap> {
    return FacadeProbabilityFromLabels(label);
  };
  return c;
}

// The same through Localize(): the estimated rotation (orientation stage), then translation.
TEST(TranslationTest, LocalizeRecoversSeededPosesWithTheEstimatedRotation) {
  constexpr int kScenes = 8;
  int good = 0;
  int localized = 0;
  for (int k = 0; k < kScenes; ++k) {
    const LocalizeCase c = MakeLocalizeCase(200 + k);
    const SampledScene& s = c.s;
    const LocalizeQuery& query = c.query;
    LocalizerOptions options = c.options;
    StatusOr<LocalizeResult> result = Localize(query, TestMap(), options);
    ASSERT_TRUE(result.ok()) << result.status().ToString();
    const double error =
        GeodesicDistanceM(result->position, ToLatLon(s.scene.truth.cam_in_world.head<2>()));
    const double rotation_error =
        RotationAngleBetweenDeg(result->world_from_cam, s.scene.truth.world_from_cam);
    if (result->status == LocalizeStatus::kLocalized) {
      ++localized;
      if (result->position_correction == PositionCorrection::kAcrossFacade) {
        // Unsure of the place, corrected across the one façade it pins: nearer than the fix,
        // and the fix's sigma left along the façade.
        EXPECT_LT(error, s.view.sensor_position_error_m)
            << "scene " << k << ": " << result->message;
        EXPECT_GT(EllipseFromCovariance(result->position_covariance).semi_major_m, 5.0);
      } else {
        EXPECT_LT(error, 1.5) << "scene " << k << " localized but wrong: " << result->message;
      }
      EXPECT_GT(result->counters.at("translationHypotheses"), 0.0);
    }
    if (error < 1.0 && rotation_error < 1.0) ++good;
    std::printf("scene %d: sensor %.1f m / %.1f deg off, error %.2f m / %.2f deg, %s\n", k,
                s.view.sensor_position_error_m, s.view.sensor_rotation_error_deg, error,
                rotation_error, result->message.c_str());
  }
  EXPECT_GE(good, kScenes / 2);
  EXPECT_GE(localized, kScenes / 2);
}

// The ridge path through Localize(): with the gate closed (no answer may replace the sensor
// position) and the ridge correction allowed at any confidence, the answers whose likelihood
// is a ridge are LOCALIZED across one façade: the same rotation as with the ridge off, the
// sensor position moved along one direction to the most likely position's coordinate, and the
// fix's sigma along it.
TEST(TranslationTest, LocalizeCorrectsAcrossOneFacadeWhenUnsure) {
  int across = 0;
  for (int k = 0; k < 8; ++k) {
    const LocalizeCase c = MakeLocalizeCase(200 + k);
    const LocalizeQuery& query = c.query;
    LocalizerOptions options = c.options;
    options.translation.confidence.min_margin_per_column = 1e9;  // the gate never opens
    options.translation.ridge.min_confidence = 0.0;
    StatusOr<LocalizeResult> with = Localize(query, TestMap(), options);
    options.translation.ridge.enabled = false;
    StatusOr<LocalizeResult> without = Localize(query, TestMap(), options);
    ASSERT_TRUE(with.ok() && without.ok());
    ASSERT_NE(without->status, LocalizeStatus::kLocalized) << "scene " << k;
    EXPECT_EQ(without->position_correction, PositionCorrection::kNotCorrected);
    EXPECT_EQ(without->counters.at("ridgeCorrection"), 0.0);
    EXPECT_EQ(with->world_from_cam, without->world_from_cam) << "scene " << k;
    if (with->position_correction != PositionCorrection::kAcrossFacade) {
      EXPECT_EQ(with->status, without->status) << "scene " << k;
      EXPECT_EQ(with->position.lat, without->position.lat);
      EXPECT_EQ(with->position.lon, without->position.lon);
      continue;
    }
    ++across;
    EXPECT_EQ(with->status, LocalizeStatus::kLocalized) << "scene " << k;
    EXPECT_EQ(with->counters.at("ridgeCorrection"), 1.0);
    ASSERT_TRUE(with->most_likely.has_value());
    // In the sensor's ENU frame: the move is along the ellipse's short axis, and it takes the
    // most likely position's coordinate on it.
    const LocalEnuFrame frame(query.sensor.position);
    const Eigen::Vector2d moved = frame.EnuFromWgs84(with->position).head<2>();
    const Eigen::Vector2d most_likely = frame.EnuFromWgs84(with->most_likely->position).head<2>();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(with->position_covariance);
    const Eigen::Vector2d short_axis = eig.eigenvectors().col(0);
    EXPECT_NEAR(std::abs(moved.normalized().dot(short_axis)), 1.0, 1e-6) << "scene " << k;
    EXPECT_NEAR(moved.dot(short_axis), most_likely.dot(short_axis), 1e-6) << "scene " << k;
    // Along the façade: the fix's variance (the ridge off reports sigma^2 I) plus the floor.
    const double fix_variance = without->position_covariance(0, 0);
    const double floor_m = options.translation.uncertainty.floor_m;
    EXPECT_NEAR(eig.eigenvalues()(1), fix_variance + floor_m * floor_m, 1e-9) << "scene " << k;
  }
  std::printf("%d of 8 scenes corrected across one facade\n", across);
  EXPECT_GE(across, 1);
}

TEST(SegmenterProbabilityTest, OccludersCountHalfAndWindowsFollowTheSegmenterRule) {
  SegmentationResult seg;
  seg.working_size = cv::Size(8, 6);
  seg.input_size = cv::Size(32, 24);
  const float values[kNumSegClasses] = {0.1f, 0.4f, 0.1f, 0.05f, 0.3f, 0.05f};
  for (int c = 0; c < kNumSegClasses; ++c) {
    seg.probabilities[c] = cv::Mat(seg.working_size, CV_32F, cv::Scalar(values[c]));
  }
  seg.window_probability = cv::Mat(seg.working_size, CV_32F, cv::Scalar(0.3f));
  seg.window_probability(cv::Rect(0, 0, 4, 6)).setTo(0.1f);
  StatusOr<FacadeProbabilityMap> p = FacadeProbabilityFromSegmentation(seg, cv::Size(32, 24));
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  ASSERT_EQ(p->facade.size(), cv::Size(32, 24));
  // façade 0.4 + roof 0.05 + half of (vegetation 0.3 + other 0.1).
  EXPECT_NEAR(p->facade.at<float>(12, 16), 0.65f, 1e-5);
  EXPECT_EQ(p->window_mask.at<uint8_t>(12, 30), 255);  // 0.3 > 0.5 * 0.4
  EXPECT_EQ(p->window_mask.at<uint8_t>(12, 2), 0);     // 0.1 < 0.5 * 0.4
}

// Combining at the working size and upsampling once must give what upsampling every class and
// combining at full size gives (bilinear upsampling is linear), on maps that vary per pixel.
TEST(SegmenterProbabilityTest, CombiningBeforeUpsamplingEqualsUpsamplingEachClass) {
  SegmentationResult seg;
  seg.working_size = cv::Size(16, 12);
  seg.input_size = cv::Size(100, 75);
  cv::RNG rng(7);
  for (cv::Mat& m : seg.probabilities) {
    m.create(seg.working_size, CV_32F);
    rng.fill(m, cv::RNG::UNIFORM, 0.0, 0.5);
  }
  seg.window_probability.create(seg.working_size, CV_32F);
  rng.fill(seg.window_probability, cv::RNG::UNIFORM, 0.0, 0.4);
  const SegmenterProbabilityOptions options;
  StatusOr<FacadeProbabilityMap> p = FacadeProbabilityFromSegmentation(seg, seg.input_size);
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  const auto up = [&](SegClass c) { return seg.ProbabilityAt(c, seg.input_size); };
  cv::Mat facade = up(SegClass::kFacade);
  cv::Mat expected = facade + up(SegClass::kRoof) +
                     options.occluder_share * (up(SegClass::kVegetation) + up(SegClass::kOther));
  cv::min(expected, 1.0, expected);
  EXPECT_LT(cv::norm(p->facade, expected, cv::NORM_INF), 1e-5);
  const cv::Mat window = up(SegClass::kWindow);
  int differ = 0;
  for (int v = 0; v < facade.rows; ++v) {
    for (int u = 0; u < facade.cols; ++u) {
      const float f = facade.at<float>(v, u);
      const float w = window.at<float>(v, u);
      const bool want = w > options.window_share * f && f > options.min_facade;
      if ((p->window_mask.at<uint8_t>(v, u) != 0) == want) continue;
      ++differ;  // only where one side equals the other to float rounding
      EXPECT_TRUE(std::abs(w - options.window_share * f) < 1e-5f ||
                  std::abs(f - options.min_facade) < 1e-5f)
          << "pixel (" << u << ", " << v << ")";
    }
  }
  EXPECT_LT(differ, 10);
  EXPECT_GT(cv::countNonZero(p->window_mask), 0);
}

TEST(SegmenterProbabilityTest, MapsOfDifferentSizesAreRejected) {
  SegmentationResult seg;
  seg.working_size = cv::Size(8, 6);
  seg.input_size = cv::Size(32, 24);
  for (cv::Mat& m : seg.probabilities) m = cv::Mat(seg.working_size, CV_32F, cv::Scalar(0.2f));
  seg.probabilities[static_cast<int>(SegClass::kSky)] = cv::Mat(3, 4, CV_32F, cv::Scalar(0.2f));
  EXPECT_EQ(FacadeProbabilityFromSegmentation(seg, seg.input_size).status().code(),
            StatusCode::kInvalidArgument);
  seg.probabilities[static_cast<int>(SegClass::kSky)] =
      cv::Mat(seg.working_size, CV_32F, cv::Scalar(0.2f));
  ASSERT_TRUE(FacadeProbabilityFromSegmentation(seg, seg.input_size).ok());
  seg.window_probability = cv::Mat(5, 5, CV_32F, cv::Scalar(0.1f));
  EXPECT_EQ(FacadeProbabilityFromSegmentation(seg, seg.input_size).status().code(),
            StatusCode::kInvalidArgument);
}

// The shipped model as the translation stage loads it: maps at 4x the 64x48 grid of a 512x384
// photo; a missing model is the loader's NotFound.
TEST(SegmenterProbabilityTest, PatchClassifierForTranslationServesFourTimesTheGrid) {
  StatusOr<std::shared_ptr<const Segmenter>> segmenter = CreatePatchClassifierForTranslation(
      std::string(CITYPOSE_SOURCE_DIR) + "/" + kDefaultPatchModelRelativePath);
  ASSERT_TRUE(segmenter.ok()) << segmenter.status().ToString();
  cv::Mat photo(384, 512, CV_8UC3);
  cv::randu(photo, cv::Scalar::all(0), cv::Scalar::all(255));
  StatusOr<SegmentationResult> result = (*segmenter)->Segment(photo);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_EQ(result->working_size, cv::Size(256, 192));
  // The full sky colour step (the renders' choice), not PatchClassifierOptions' default.
  PatchClassifierOptions full_sky;
  full_sky.model_path = std::string(CITYPOSE_SOURCE_DIR) + "/" + kDefaultPatchModelRelativePath;
  full_sky.edge_refinement_factor = 4;
  full_sky.sky_colour_power = 1.0;
  StatusOr<std::unique_ptr<PatchClassifierSegmenter>> reference =
      PatchClassifierSegmenter::Create(full_sky);
  ASSERT_TRUE(reference.ok()) << reference.status().ToString();
  StatusOr<SegmentationResult> expected = (*reference)->Segment(photo);
  ASSERT_TRUE(expected.ok());
  for (size_t k = 0; k < result->probabilities.size(); ++k) {
    EXPECT_EQ(cv::norm(result->probabilities[k], expected->probabilities[k], cv::NORM_INF), 0.0)
        << "class " << k;
  }
  EXPECT_EQ(CreatePatchClassifierForTranslation("/nonexistent/model.yml.gz").status().code(),
            StatusCode::kNotFound);
}

// A segmenter that answers one flat map: enough to see what UseSegmenter wires per name.
class FlatSegmenter final : public Segmenter {
 public:
  explicit FlatSegmenter(std::string name) : name_(std::move(name)) {}
  StatusOr<SegmentationResult> Segment(const cv::Mat& bgr) const override {
    SegmentationResult r;
    r.working_size = cv::Size(4, 3);
    r.input_size = bgr.size();
    for (cv::Mat& m : r.probabilities) m = cv::Mat(r.working_size, CV_32F, cv::Scalar(0.0f));
    r.probabilities[static_cast<int>(SegClass::kFacade)].setTo(1.0f);
    return r;
  }
  std::string name() const override { return name_; }

 private:
  std::string name_;
};

TEST(SegmenterProbabilityTest, UseSegmenterTunesTheTranslationForTheKnownSegmentersOnly) {
  const LocalizerOptions defaults;
  LocalizerOptions patch;
  UseSegmenter(std::make_shared<FlatSegmenter>("patch"), &patch);
  ASSERT_TRUE(static_cast<bool>(patch.facade_probability));
  EXPECT_EQ(patch.translation.refine_tilt_step_deg, 0.0);
  EXPECT_EQ(patch.translation.scorer.below_horizon_weight, 0.3);
  EXPECT_EQ(patch.translation.confidence.weights, PatchClassifierConfidenceCalibration().weights);
  std::string error;
  EXPECT_TRUE(patch.IsValid(&error)) << error;
  StatusOr<FacadeProbabilityMap> p = patch.facade_probability(cv::Mat(30, 40, CV_8UC3));
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  EXPECT_EQ(p->facade.size(), cv::Size(40, 30));

  LocalizerOptions cnn;
  UseSegmenter(std::make_shared<FlatSegmenter>("cnn"), &cnn);
  ASSERT_TRUE(static_cast<bool>(cnn.facade_probability));
  EXPECT_EQ(cnn.translation.refine_tilt_step_deg, defaults.translation.refine_tilt_step_deg);
  EXPECT_EQ(cnn.translation.scorer.below_horizon_weight,
            defaults.translation.scorer.below_horizon_weight);
  EXPECT_EQ(cnn.translation.confidence.weights, CnnSegmenterConfidenceCalibration().weights);
  EXPECT_NE(cnn.translation.confidence.weights, PatchClassifierConfidenceCalibration().weights);
  EXPECT_EQ(cnn.translation.uncertainty.temperature,
            CnnSegmenterUncertaintyCalibration().temperature);
  EXPECT_TRUE(cnn.IsValid(&error)) << error;

  LocalizerOptions other;
  UseSegmenter(std::make_shared<FlatSegmenter>("enet"), &other);
  ASSERT_TRUE(static_cast<bool>(other.facade_probability));
  EXPECT_EQ(other.translation.refine_tilt_step_deg, defaults.translation.refine_tilt_step_deg);
  EXPECT_EQ(other.translation.confidence.weights, defaults.translation.confidence.weights);
}

}  // namespace
}  // namespace citypose
