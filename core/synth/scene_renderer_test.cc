#include "core/synth/scene_renderer.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/geo/planar.h"
#include "core/geo/rotation.h"
#include "core/synth/camera_sampler.h"
#include "core/synth/osm_scene_loader.h"
#include "core/synth/random.h"
#include "core/synth/scene_geometry.h"
#include "core/synth/texture_library.h"

namespace citypose {
namespace {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;

ExtrudedBuilding Box(double x0, double y0, double x1, double y1, double h, double min_h = 0.0,
                     uint32_t seed = 1) {
  ExtrudedBuilding b;
  b.rings = {{{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}}};
  b.height_m = h;
  b.min_height_m = min_h;
  b.appearance_seed = seed;
  return b;
}

// A street along x with blocks on both sides, a courtyard building, and a raised part (an
// overhang from 6 to 14 m) so undersides are exercised too.
SceneModel SmallCity() {
  SceneModel m;
  m.buildings.push_back(Box(-60, 8, -22, 22, 12, 0, 11));
  m.buildings.push_back(Box(-20, 8, 4, 30, 24, 0, 12));
  m.buildings.push_back(Box(6, 9, 40, 20, 9, 0, 13));
  m.buildings.push_back(Box(-40, -24, -5, -8, 15, 0, 14));
  m.buildings.push_back(Box(0, -20, 30, -9, 14, 6, 15));  // raised: street passes below
  ExtrudedBuilding court = Box(45, -40, 90, -8, 18, 0, 16);
  court.rings.push_back({{55, -30}, {80, -30}, {80, -18}, {55, -18}});  // hole, any orientation
  m.buildings.push_back(court);
  StreetPolyline street;
  street.points = {{-100, 0}, {0, 0.5}, {100, 0}};
  street.half_width_m = 5.0;
  m.streets.push_back(street);
  StreetPolyline cross;
  cross.points = {{-2, -60}, {-2, 60}};
  cross.half_width_m = 1.2;
  cross.carriageway = false;
  m.streets.push_back(cross);
  return m;
}

SceneGeometry SmallGeometry() {
  StatusOr<SceneGeometry> g = SceneGeometry::Build(SmallCity());
  EXPECT_TRUE(g.ok()) << g.status().ToString();
  return std::move(g).value();
}

CameraPose PoseAt(const Vec3& c, double heading, double pitch, double roll) {
  CameraPose pose;
  pose.world_from_cam = WorldFromCamFromHeadingPitchRoll({heading, pitch, roll});
  pose.cam_in_world = c;
  return pose;
}

// The model's silhouette computed independently of the renderer's ray casting: every wall
// quad is clipped at the near plane and projected, and a pixel belongs to the model when its
// centre lies inside one of the projected (convex) polygons, tested in the image plane. The
// union of walls is the silhouette of the extruded model for a camera below all roofs.
cv::Mat ProjectedModelMask(const SceneGeometry& g, const CameraPose& pose,
                           const PinholeCamera& cam) {
  cv::Mat mask(cam.height, cam.width, CV_8UC1, cv::Scalar(0));
  const double near = 0.05;
  for (const SceneWall& w : g.walls()) {
    std::vector<Vec3> quad = {
        pose.CamFromWorld({w.a.x(), w.a.y(), w.z0}), pose.CamFromWorld({w.b.x(), w.b.y(), w.z0}),
        pose.CamFromWorld({w.b.x(), w.b.y(), w.z1}), pose.CamFromWorld({w.a.x(), w.a.y(), w.z1})};
    std::vector<Vec2> pts;
    for (size_t i = 0; i < quad.size(); ++i) {
      const Vec3& p = quad[i];
      const Vec3& q = quad[(i + 1) % quad.size()];
      if (p.z() >= near) pts.push_back(*cam.Project(p, near * 0.5));
      if ((p.z() >= near) != (q.z() >= near)) {
        pts.push_back(*cam.Project(p + (q - p) * ((near - p.z()) / (q.z() - p.z())), near * 0.5));
      }
    }
    if (pts.size() < 3) continue;
    double x0 = 1e18, x1 = -1e18, y0 = 1e18, y1 = -1e18;
    for (const Vec2& p : pts) {
      x0 = std::min(x0, p.x());
      x1 = std::max(x1, p.x());
      y0 = std::min(y0, p.y());
      y1 = std::max(y1, p.y());
    }
    const int ix0 = std::max(0, static_cast<int>(std::ceil(x0)));
    const int ix1 = std::min(cam.width - 1, static_cast<int>(std::floor(x1)));
    const int iy0 = std::max(0, static_cast<int>(std::ceil(y0)));
    const int iy1 = std::min(cam.height - 1, static_cast<int>(std::floor(y1)));
    for (int y = iy0; y <= iy1; ++y) {
      for (int x = ix0; x <= ix1; ++x) {
        int pos = 0, neg = 0;
        for (size_t i = 0; i < pts.size(); ++i) {
          const Vec2 e = pts[(i + 1) % pts.size()] - pts[i];
          const Vec2 r = Vec2(x, y) - pts[i];
          const double cross = e.x() * r.y() - e.y() * r.x();
          pos += cross > 0;
          neg += cross < 0;
        }
        if (pos == 0 || neg == 0) mask.at<uint8_t>(y, x) = 255;
      }
    }
  }
  return mask;
}

struct MaskComparison {
  int disagree_outside_band = 0;
  int model_pixels = 0;
  int facade_pixels = 0;
};

// Façade (+window) pixels of the label vs the projected model, ignoring a band of `band_px`
// around the model's outline (pixel-centre vs polygon-fill rounding).
MaskComparison CompareWithModel(const cv::Mat& label, const cv::Mat& model, int band_px) {
  cv::Mat facade = (label == kClassFacade) | (label == kClassWindow);
  cv::Mat kernel =
      cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * band_px + 1, 2 * band_px + 1));
  cv::Mat grown, shrunk;
  cv::dilate(model, grown, kernel);
  cv::erode(model, shrunk, kernel);
  const cv::Mat band = grown & ~shrunk;
  const cv::Mat disagree = (facade ^ model) & ~band;
  MaskComparison c;
  c.disagree_outside_band = cv::countNonZero(disagree);
  c.model_pixels = cv::countNonZero(model);
  c.facade_pixels = cv::countNonZero(facade);
  std::vector<cv::Point> where;
  if (c.disagree_outside_band > 0) cv::findNonZero(disagree, where);
  for (size_t i = 0; i < where.size() && i < 5; ++i) {
    ADD_FAILURE() << "at " << where[i] << " label " << int{label.at<uint8_t>(where[i])} << " model "
                  << int{model.at<uint8_t>(where[i])};
  }
  return c;
}

RenderOptions NoObjects() {
  RenderOptions o;
  o.draw_objects = false;
  return o;
}

TEST(SceneRendererTest, LabelMatchesIndependentlyProjectedModel) {
  const SceneGeometry g = SmallGeometry();
  const PinholeCamera cam = PinholeCamera::FromHorizontalFov(1024, 768, 62);
  for (const CameraPose& pose :
       {PoseAt({-10, 1, 1.6}, 10, 6, 2), PoseAt({-10, 1, 1.6}, 150, 12, -3),
        PoseAt({20, -3, 1.6}, 75, 3, 1), PoseAt({-50, 2, 1.6}, 95, 0, 0)}) {
    const StatusOr<RenderedScene> r = RenderScene(g, {}, pose, cam, NoObjects(), nullptr, 7);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    ASSERT_EQ(r->label.size(), cv::Size(1024, 768));
    ASSERT_EQ(r->photo.type(), CV_8UC3);
    const cv::Mat model = ProjectedModelMask(g, pose, cam);
    const MaskComparison c = CompareWithModel(r->label, model, 1);
    EXPECT_GT(c.model_pixels, 1024 * 768 / 10);
    EXPECT_EQ(c.disagree_outside_band, 0)
        << "façade pixels where the model does not project (or vice versa); model "
        << c.model_pixels << " label " << c.facade_pixels;
    EXPECT_GT(cv::countNonZero(r->label == kClassWindow), 1000) << "windows are labelled";
  }
}

TEST(SceneRendererTest, SkyAboveHorizonGroundBelow) {
  const SceneGeometry g = SmallGeometry();
  const PinholeCamera cam = PinholeCamera::FromHorizontalFov(640, 480, 65);
  const CameraPose pose = PoseAt({-10, 1, 1.6}, 100, 8, 3);  // rolled: the horizon is tilted
  const StatusOr<RenderedScene> r = RenderScene(g, {}, pose, cam, NoObjects(), nullptr, 3);
  ASSERT_TRUE(r.ok());
  int sky = 0, ground = 0, wrong = 0;
  for (int y = 0; y < cam.height; ++y) {
    for (int x = 0; x < cam.width; ++x) {
      const uint8_t c = r->label.at<uint8_t>(y, x);
      if (c == kClassFacade || c == kClassWindow) continue;
      const Vec3 d = pose.world_from_cam * cam.BackProject(Vec2(x, y));
      const double elevation = d.z() / d.norm();
      if (std::abs(elevation) < 2e-3) continue;  // within a pixel of the horizon
      if (elevation > 0) {
        ++sky;
        wrong += c != kClassSky;
      } else {
        ++ground;
        wrong += c != kClassGround;
      }
    }
  }
  EXPECT_GT(sky, 1000);
  EXPECT_GT(ground, 1000);
  EXPECT_EQ(wrong, 0);
}

TEST(SceneRendererTest, UndersideOfRaisedPartIsFacadeAndGroundBelowIsVisible) {
  const SceneGeometry g = SmallGeometry();
  const PinholeCamera cam = PinholeCamera::FromHorizontalFov(320, 240, 60);
  // Standing under the overhang (x 0..30, y -20..-9, from 6 m), looking south at its back.
  const CameraPose pose = PoseAt({15, -14, 1.6}, 180, 15, 0);
  ASSERT_FALSE(g.InsideBuilding({15, -14}, 1.6));
  const StatusOr<RenderedScene> r = RenderScene(g, {}, pose, cam, NoObjects(), nullptr, 3);
  ASSERT_TRUE(r.ok());
  // The image centre row's top looks up at the underside: façade; the bottom sees ground.
  EXPECT_EQ(r->label.at<uint8_t>(0, 160), kClassFacade);
  EXPECT_EQ(r->label.at<uint8_t>(239, 160), kClassGround);
}

TEST(SceneRendererTest, DeterministicForASeed) {
  const SceneGeometry g = SmallGeometry();
  CameraSamplerOptions co;
  co.long_side_px = 512;
  co.short_side_px = 384;
  const StatusOr<SampledView> v1 = SampleView(g, co, {}, {}, 42);
  const StatusOr<SampledView> v2 = SampleView(g, co, {}, {}, 42);
  ASSERT_TRUE(v1.ok()) << v1.status().ToString();
  ASSERT_TRUE(v2.ok());
  EXPECT_EQ(v1->truth.cam_in_world, v2->truth.cam_in_world);
  EXPECT_EQ(v1->truth.world_from_cam, v2->truth.world_from_cam);
  EXPECT_EQ(v1->sensor_position, v2->sensor_position);
  EXPECT_EQ(v1->objects.trees.size(), v2->objects.trees.size());
  EXPECT_EQ(v1->objects.clutter.size(), v2->objects.clutter.size());
  const StatusOr<RenderedScene> a =
      RenderScene(g, v1->objects, v1->truth, v1->camera, {}, nullptr, 9);
  const StatusOr<RenderedScene> b =
      RenderScene(g, v2->objects, v2->truth, v2->camera, {}, nullptr, 9);
  const StatusOr<RenderedScene> c =
      RenderScene(g, v1->objects, v1->truth, v1->camera, {}, nullptr, 10);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_EQ(cv::norm(a->photo, b->photo, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(a->label, b->label, cv::NORM_INF), 0.0);
  EXPECT_EQ(a->jpeg_quality, b->jpeg_quality);
  EXPECT_GT(cv::norm(a->photo, c->photo, cv::NORM_L1), 0.0) << "another seed, another look";
  // A different view seed gives a different camera.
  const StatusOr<SampledView> v3 = SampleView(g, co, {}, {}, 43);
  ASSERT_TRUE(v3.ok());
  EXPECT_NE(v1->truth.cam_in_world, v3->truth.cam_in_world);
}

TEST(CameraSamplerTest, CamerasStandOnStreetsClearOfBuildingsWithPhoneIntrinsics) {
  const SceneGeometry g = SmallGeometry();
  CameraSamplerOptions co;
  co.long_side_px = 256;  // the acceptance check scales with the image
  co.short_side_px = 192;
  co.check_width_px = 96;
  const SensorNoiseOptions noise;
  double error_sum = 0;
  int n = 0, portrait = 0;
  for (uint64_t seed = 0; seed < 200; ++seed) {
    const StatusOr<SampledView> v = SampleView(g, co, noise, {}, synth::SubSeed(5, seed));
    ASSERT_TRUE(v.ok()) << v.status().ToString();
    const Vec3& c = v->truth.cam_in_world;
    EXPECT_DOUBLE_EQ(c.z(), 1.6);
    // Independent check over every building's rings, not the geometry's grid.
    for (const ExtrudedBuilding& b : g.model().buildings) {
      if (c.z() >= b.min_height_m && c.z() <= b.height_m) {
        EXPECT_FALSE(PointInRings(b.rings, c.head<2>()))
            << "camera inside a building at " << c.transpose();
      }
    }
    for (const SceneWall& w : g.walls()) {
      EXPECT_GE(PointSegmentDistance(c.head<2>(), w.a, w.b), 1.5 - 1e-9);
    }
    const double hfov = v->camera.HorizontalFovDeg();
    EXPECT_GE(hfov, 55 - 1e-6);
    EXPECT_LE(hfov, 70 + 1e-6);
    EXPECT_GE(v->truth_hpr.pitch_deg, 0);
    EXPECT_LE(v->truth_hpr.pitch_deg, 15);
    EXPECT_LE(std::abs(v->truth_hpr.roll_deg), 3);
    EXPECT_GE(v->facade_fraction, co.min_facade_fraction);
    EXPECT_GE(v->visible_corners, co.min_visible_corners);
    const HeadingPitchRoll back = HeadingPitchRollFromWorldFromCam(v->truth.world_from_cam);
    EXPECT_NEAR(WrapDeg180(back.heading_deg - v->truth_hpr.heading_deg), 0, 1e-9);
    EXPECT_LE(v->sensor_position_error_m, noise.position_error_max_m);
    EXPECT_NEAR((v->sensor_position - c).norm(), v->sensor_position_error_m, 1e-9);
    EXPECT_LE(std::abs(WrapDeg180(v->sensor_hpr.heading_deg - v->truth_hpr.heading_deg)),
              30 + 1e-9);
    portrait += v->camera.height > v->camera.width;
    for (const TreeObject& t : v->objects.trees) {
      EXPECT_FALSE(g.InsideBuilding(t.position, 0.5));
    }
    for (const ClutterObject& o : v->objects.clutter)
      EXPECT_FALSE(g.InsideBuilding(o.position, 0.5));
    error_sum += v->sensor_position_error_m;
    ++n;
  }
  const double mean = error_sum / n;
  EXPECT_GT(mean, 6.5) << "paper's phone: mean about 8 m";
  EXPECT_LT(mean, 9.0);
  EXPECT_GT(portrait, 20);
  EXPECT_LT(portrait, 110);
}

TEST(CameraSamplerTest, FailsCleanlyWithoutStreets) {
  SceneModel m = SmallCity();
  m.streets.clear();
  const StatusOr<SceneGeometry> g = SceneGeometry::Build(std::move(m));
  ASSERT_TRUE(g.ok());
  const StatusOr<SampledView> v = SampleView(*g, {}, {}, {}, 1);
  EXPECT_FALSE(v.ok());
  EXPECT_EQ(v.status().code(), StatusCode::kFailedPrecondition);
  CameraSamplerOptions bad;
  bad.min_hfov_deg = 80;
  bad.max_hfov_deg = 60;
  EXPECT_EQ(SampleView(*g, bad, {}, {}, 1).status().code(), StatusCode::kInvalidArgument);
}

TEST(SceneRendererTest, RejectsBadInput) {
  const SceneGeometry g = SmallGeometry();
  PinholeCamera cam;  // zero size
  EXPECT_EQ(RenderScene(g, {}, CameraPose{}, cam, {}, nullptr, 1).status().code(),
            StatusCode::kInvalidArgument);
  RenderOptions o;
  o.photometric.blur_sigma_min_px = 0;
  EXPECT_EQ(
      RenderScene(g, {}, CameraPose{}, PinholeCamera::FromHorizontalFov(64, 48, 60), o, nullptr, 1)
          .status()
          .code(),
      StatusCode::kInvalidArgument);
  EXPECT_FALSE(SceneGeometry::Build(SceneModel{}).ok());
}

TEST(SceneRendererTest, TreesAndClutterOccludeFacadesWithTheirOwnClasses) {
  const SceneGeometry g = SmallGeometry();
  const PinholeCamera cam = PinholeCamera::FromHorizontalFov(640, 480, 60);
  const CameraPose pose = PoseAt({-10, -2, 1.6}, 0, 5, 0);  // looking north at y = 8
  SceneObjects objects;
  TreeObject tree;
  tree.position = {-14, 4};
  tree.seed = 3;
  objects.trees.push_back(tree);
  ClutterObject car;
  car.kind = ClutterKind::kCar;
  car.position = {-6, 3};
  car.length_m = 4.5;
  car.width_m = 1.8;
  car.height_m = 1.5;
  objects.clutter.push_back(car);
  const StatusOr<RenderedScene> r = RenderScene(g, objects, pose, cam, {}, nullptr, 1);
  ASSERT_TRUE(r.ok());
  EXPECT_GT(cv::countNonZero(r->label == kClassVegetation), 2000);
  EXPECT_GT(cv::countNonZero(r->label == kClassOther), 2000);
  // Where nothing stands in front, the label still equals the projected model.
  const cv::Mat model = ProjectedModelMask(g, pose, cam);
  const cv::Mat occluded = (r->label == kClassVegetation) | (r->label == kClassOther);
  cv::Mat near_occluder;
  cv::dilate(occluded, near_occluder, cv::Mat::ones(5, 5, CV_8U));
  cv::Mat label = r->label.clone();
  label.setTo(kClassFacade, near_occluder & model);
  EXPECT_EQ(CompareWithModel(label, model, 1).disagree_outside_band, 0);
}

TEST(SceneRendererTest, OverlayDrawsOnTheModelOutline) {
  const SceneGeometry g = SmallGeometry();
  const PinholeCamera cam = PinholeCamera::FromHorizontalFov(640, 480, 60);
  const CameraPose pose = PoseAt({-10, 1, 1.6}, 30, 6, 1);
  const StatusOr<RenderedScene> r = RenderScene(g, {}, pose, cam, NoObjects(), nullptr, 1);
  ASSERT_TRUE(r.ok());
  cv::Mat canvas(cam.height, cam.width, CV_8UC3, cv::Scalar(0, 0, 0));
  ASSERT_TRUE(DrawModelOutline(g, pose, cam, cv::Scalar(0, 255, 0), &canvas).ok());
  std::vector<cv::Mat> ch;
  cv::split(canvas, ch);
  const cv::Mat drawn = ch[1] > 0;
  ASSERT_GT(cv::countNonZero(drawn), 500);
  // Drawn pixels lie on façade boundaries (silhouette or building corners): within a few pixels
  // of a façade pixel and of a non-façade pixel, or of a change of depth along the façade.
  const cv::Mat facade = (r->label == kClassFacade) | (r->label == kClassWindow);
  cv::Mat near_facade, near_other;
  const cv::Mat k = cv::Mat::ones(7, 7, CV_8U);
  cv::dilate(facade, near_facade, k);
  cv::dilate(~facade, near_other, k);
  EXPECT_EQ(cv::countNonZero(drawn & ~near_facade), 0) << "outline drawn away from the model";
  EXPECT_FALSE(DrawModelOutline(g, pose, cam, cv::Scalar(0, 255, 0), nullptr).ok());
}

TEST(TextureLibraryTest, CutsPatchesFromTheListedSplitOnly) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("citypose_synth_lmf_test_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir / "images");
  std::filesystem::create_directories(dir / "labels");
  // One photo: top third sky, middle façade with a window, bottom road. BGR label colours.
  cv::Mat image(384, 512, CV_8UC3, cv::Scalar(90, 120, 150));
  cv::Mat label(384, 512, CV_8UC3, cv::Scalar(0, 0, 128));         // building (R=128)
  label(cv::Rect(0, 0, 512, 128)).setTo(cv::Scalar(128, 128, 0));  // sky (0:128:128)
  label(cv::Rect(0, 300, 512, 84)).setTo(cv::Scalar(0, 64, 128));  // road (128:64:0)
  label(cv::Rect(200, 180, 40, 60)).setTo(cv::Scalar(128, 0, 0));  // window (0:0:128)
  image(cv::Rect(0, 0, 512, 128)).setTo(cv::Scalar(230, 200, 160));
  ASSERT_TRUE(cv::imwrite((dir / "images" / "a.jpg").string(), image));
  ASSERT_TRUE(cv::imwrite((dir / "labels" / "a.png").string(), label));
  ASSERT_TRUE(cv::imwrite((dir / "images" / "b.jpg").string(), image));
  ASSERT_TRUE(cv::imwrite((dir / "labels" / "b.png").string(), label));
  std::ofstream(dir / "train.txt") << "a\n";
  std::ofstream(dir / "val.txt") << "b\n";
  const StatusOr<TextureLibrary> lib = LoadLabelMeFacadeTextures(dir.string());
  ASSERT_TRUE(lib.ok()) << lib.status().ToString();
  EXPECT_EQ(lib->images_read, 1) << "only train.txt is read";
  ASSERT_FALSE(lib->walls.empty());
  ASSERT_EQ(lib->windows.size(), 1u) << "the one window, cut on its own";
  EXPECT_EQ(lib->windows[0].levels[0].cols, 40);
  EXPECT_EQ(lib->windows[0].levels[0].rows, 60);
  EXPECT_FALSE(lib->grounds.empty());
  EXPECT_FALSE(lib->skies.empty());
  EXPECT_EQ(lib->sky_colours.size(), 1u);
  EXPECT_EQ(LoadLabelMeFacadeTextures((dir / "missing").string()).status().code(),
            StatusCode::kNotFound);
  // A textured render still labels its façades exactly where the model projects.
  const SceneGeometry g = SmallGeometry();
  const PinholeCamera cam = PinholeCamera::FromHorizontalFov(640, 480, 60);
  const CameraPose pose = PoseAt({-10, 1, 1.6}, 10, 6, 2);
  RenderOptions o = NoObjects();
  o.photo_facade_probability = 1.0;
  const StatusOr<RenderedScene> r = RenderScene(g, {}, pose, cam, o, &*lib, 5);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(CompareWithModel(r->label, ProjectedModelMask(g, pose, cam), 1).disagree_outside_band,
            0);
  std::filesystem::remove_all(dir);
}

TEST(OsmSceneLoaderTest, DemoCityHasBuildingsStreetsAndTrees) {
  const StatusOr<OsmScene> scene =
      LoadOsmScene(std::string(CITYPOSE_SOURCE_DIR) + "/data/demo-city.osm");
  ASSERT_TRUE(scene.ok()) << scene.status().ToString();
  EXPECT_GT(scene->model.buildings.size(), 100u);
  EXPECT_GT(scene->highways_read, 5);
  EXPECT_GT(scene->trees_read, 5);
  // Towers are modelled as parts on a podium: their outlines are not extruded twice.
  EXPECT_GT(scene->import_report.outlines_with_parts, 0);
  EXPECT_EQ(scene->model.buildings.size(),
            static_cast<size_t>(scene->import_report.imported_buildings -
                                scene->import_report.outlines_with_parts));
  EXPECT_EQ(LoadOsmScene("/nonexistent.osm").status().code(), StatusCode::kNotFound);
}

TEST(RealMapTest, LowerEastSideScenesLineUpWithTheModel) {
  const std::string path =
      std::string(CITYPOSE_SHARED_DATA_DIR) + "/osm/nyc-lower-east-side.osm.pbf";
  if (!std::filesystem::exists(path)) {
    GTEST_SKIP() << "real map not present (" << path << "): skipping the real-data check";
  }
  StatusOr<OsmScene> scene = LoadOsmScene(path);
  ASSERT_TRUE(scene.ok()) << scene.status().ToString();
  EXPECT_GT(scene->model.buildings.size(), 1000u);
  EXPECT_GT(scene->model.streets.size(), 50u);
  StatusOr<SceneGeometry> g = SceneGeometry::Build(std::move(scene->model));
  ASSERT_TRUE(g.ok());
  CameraSamplerOptions co;
  co.long_side_px = 640;
  co.short_side_px = 480;
  co.check_width_px = 96;
  for (uint64_t seed = 0; seed < 3; ++seed) {
    const StatusOr<SampledView> v = SampleView(*g, co, {}, {}, seed);
    ASSERT_TRUE(v.ok()) << v.status().ToString();
    EXPECT_FALSE(g->InsideBuilding(v->truth.cam_in_world.head<2>(), 1.6));
    RenderOptions o = NoObjects();
    o.max_distance_m = 1e4;  // the independent mask projects every wall
    const StatusOr<RenderedScene> r = RenderScene(*g, {}, v->truth, v->camera, o, nullptr, seed);
    ASSERT_TRUE(r.ok());
    // Low roofs (< 1.6 m) would show as roof, not façade; real maps have none this low here.
    cv::Mat label = r->label.clone();
    label.setTo(kClassFacade, label == kClassRoof);
    const MaskComparison c =
        CompareWithModel(label, ProjectedModelMask(*g, v->truth, v->camera), 1);
    EXPECT_EQ(c.disagree_outside_band, 0) << "seed " << seed;
    EXPECT_GT(c.model_pixels, 640 * 480 / 4);
  }
}

}  // namespace
}  // namespace citypose
