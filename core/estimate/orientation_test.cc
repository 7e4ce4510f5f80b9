// Exact synthetic lines: a street canyon (a block front ahead, two side walls) with window rows
// and vertical edges, projected with a known camera. Checks eqs. 1-3 (vertical), 4-8 (yaw) and
// the combined stage, exactly and under noise and outliers.

#include "core/estimate/orientation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/geo/rotation.h"

namespace citypose {
namespace {

struct Wall {
  Eigen::Vector2d a, b;  // ENU, material on the left of a->b
  Eigen::Vector2d normal() const {
    const Eigen::Vector2d e = (b - a).normalized();
    return {e.y(), -e.x()};
  }
  double height = 18.0;
};

// Camera at the origin, 1.6 m up; walls: a block front 25 m ahead (north), side walls at
// x = -10 and x = +12 running north, all facing the street.
std::vector<Wall> Canyon() {
  return {
      {{-20.0, 25.0}, {20.0, 25.0}},  // front: normal (0, -1), facing south to the camera
      {{-10.0, 2.0}, {-10.0, 24.0}},  // west side wall: normal (+1, 0)
      {{12.0, 24.0}, {12.0, 2.0}},    // east side wall: normal (-1, 0)
  };
}

const Eigen::Vector3d kCamInWorld(0.0, 0.0, 1.6);

PinholeCamera Camera() {
  PinholeCamera c;
  c.width = 1024;
  c.height = 768;
  c.fx = c.fy = 880.0;
  c.cx = 511.5;
  c.cy = 383.5;
  return c;
}

// Projects a 3D segment, clipped to the front of the camera and to the image; false if nothing
// of it is visible.
bool ProjectSegment(const Eigen::Vector3d& p, const Eigen::Vector3d& q, const CameraPose& pose,
                    const PinholeCamera& camera, LineSegment* out) {
  Eigen::Vector3d a = pose.CamFromWorld(p);
  Eigen::Vector3d b = pose.CamFromWorld(q);
  constexpr double kNear = 0.5;
  if (a.z() < kNear && b.z() < kNear) return false;
  if (a.z() < kNear) a = a + (b - a) * ((kNear - a.z()) / (b.z() - a.z()));
  if (b.z() < kNear) b = b + (a - b) * ((kNear - b.z()) / (a.z() - b.z()));
  Eigen::Vector2d u = *camera.Project(a);
  Eigen::Vector2d v = *camera.Project(b);
  // Liang-Barsky clip to the image rectangle.
  double t0 = 0.0, t1 = 1.0;
  const Eigen::Vector2d d = v - u;
  const double lo[2] = {0.0, 0.0};
  const double hi[2] = {camera.width - 1.0, camera.height - 1.0};
  for (int k = 0; k < 2; ++k) {
    for (int side = 0; side < 2; ++side) {
      const double pk = side == 0 ? -d[k] : d[k];
      const double qk = side == 0 ? u[k] - lo[k] : hi[k] - u[k];
      if (pk == 0.0) {
        if (qk < 0.0) return false;
        continue;
      }
      const double r = qk / pk;
      if (pk < 0.0)
        t0 = std::max(t0, r);
      else
        t1 = std::min(t1, r);
    }
  }
  if (t0 >= t1) return false;
  out->a = u + t0 * d;
  out->b = u + t1 * d;
  return out->Length() > 25.0;
}

// Vertical edges every 3 m, window sills every 3 m up and storey bands on every wall.
std::vector<LineSegment> SceneSegments(const CameraPose& pose, const PinholeCamera& camera) {
  std::vector<LineSegment> segments;
  LineSegment s;
  for (const Wall& w : Canyon()) {
    const double length = (w.b - w.a).norm();
    const Eigen::Vector2d e = (w.b - w.a) / length;
    for (double x = 1.0; x < length; x += 3.0) {
      const Eigen::Vector2d p = w.a + x * e;
      if (ProjectSegment({p.x(), p.y(), 0.3}, {p.x(), p.y(), w.height}, pose, camera, &s)) {
        segments.push_back(s);
      }
    }
    for (double z : {6.0, 12.0, w.height}) {  // storey bands and the roof line: long lines
      if (ProjectSegment({w.a.x(), w.a.y(), z}, {w.b.x(), w.b.y(), z}, pose, camera, &s)) {
        segments.push_back(s);
      }
    }
    for (double z = 3.0; z < w.height; z += 3.0) {
      for (double x = 0.5; x + 2.0 < length; x += 4.0) {  // window sills, 2 m wide
        const Eigen::Vector2d p = w.a + x * e;
        const Eigen::Vector2d q = w.a + (x + 2.0) * e;
        if (ProjectSegment({p.x(), p.y(), z}, {q.x(), q.y(), z}, pose, camera, &s)) {
          segments.push_back(s);
        }
      }
    }
  }
  return segments;
}

// First wall a ray from the camera meets (brute force), front faces only.
FacadeRayCast CanyonCaster() {
  return [](const Eigen::Vector3d& ray) -> std::optional<Eigen::Vector2d> {
    const Eigen::Vector2d o(kCamInWorld.x(), kCamInWorld.y());
    const Eigen::Vector2d d = ray.head<2>();
    double best_t = std::numeric_limits<double>::infinity();
    std::optional<Eigen::Vector2d> best;
    for (const Wall& w : Canyon()) {
      const Eigen::Vector2d e = w.b - w.a;
      const double denom = d.x() * e.y() - d.y() * e.x();
      if (std::abs(denom) < 1e-12) continue;
      const Eigen::Vector2d ao = w.a - o;
      const double t = (ao.x() * e.y() - ao.y() * e.x()) / denom;
      const double s = (ao.x() * d.y() - ao.y() * d.x()) / denom;
      if (t > 0.0 && s >= 0.0 && s <= 1.0 && t < best_t && d.dot(w.normal()) < 0.0) {
        best_t = t;
        best = w.normal();
      }
    }
    return best;
  };
}

CameraPose TruePose() {
  CameraPose pose;
  pose.world_from_cam = WorldFromCamFromHeadingPitchRoll({28.0, 6.0, -2.5});
  pose.cam_in_world = kCamInWorld;
  return pose;
}

Eigen::Matrix3d Perturbed(const HeadingPitchRoll& truth, double dh, double dp, double dr) {
  return WorldFromCamFromHeadingPitchRoll(
      {truth.heading_deg + dh, truth.pitch_deg + dp, truth.roll_deg + dr});
}

double UpErrorDeg(const Eigen::Matrix3d& estimated, const Eigen::Matrix3d& truth) {
  const Eigen::Vector3d a = estimated.transpose() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d b = truth.transpose() * Eigen::Vector3d::UnitZ();
  return AngleBetweenDirectionsDeg(a, b);
}

TEST(VerticalVanishingPointTest, ExactLinesRecoverPitchAndRoll) {
  const CameraPose pose = TruePose();
  const std::vector<LineSegment> segments = SceneSegments(pose, Camera());
  ASSERT_GT(segments.size(), 40u);
  const HeadingPitchRoll truth = HeadingPitchRollFromWorldFromCam(pose.world_from_cam);
  for (auto [dp, dr] : {std::pair{3.0, -2.0}, {-5.0, 4.0}, {0.0, 0.0}, {8.0, 8.0}}) {
    StatusOr<VerticalEstimate> v = EstimateVerticalVanishingPoint(
        segments, Camera(), Perturbed(truth, 4.0, dp, dr), VerticalOptions());
    ASSERT_TRUE(v.ok()) << v.status().ToString();
    ASSERT_TRUE(v->found) << v->reason;
    EXPECT_LT(UpErrorDeg(v->world_from_cam, pose.world_from_cam), 0.01);
    const HeadingPitchRoll hpr = HeadingPitchRollFromWorldFromCam(v->world_from_cam);
    EXPECT_NEAR(hpr.pitch_deg, truth.pitch_deg, 0.01);
    EXPECT_NEAR(hpr.roll_deg, truth.roll_deg, 0.01);
    EXPECT_LT(v->inlier_rms_deg, 1e-6);
  }
}

TEST(VerticalVanishingPointTest, TooFewLinesKeepsTheSensorAndSaysWhy) {
  const Eigen::Matrix3d sensor = WorldFromCamFromHeadingPitchRoll({30.0, 2.0, 1.0});
  StatusOr<VerticalEstimate> v =
      EstimateVerticalVanishingPoint({}, Camera(), sensor, VerticalOptions());
  ASSERT_TRUE(v.ok());
  EXPECT_FALSE(v->found);
  EXPECT_NE(v->reason.find("too few"), std::string::npos) << v->reason;
  EXPECT_TRUE(v->world_from_cam.isApprox(sensor));
}

TEST(VerticalVanishingPointTest, RejectsInvalidOptions) {
  VerticalOptions options;
  options.sigma_deg = 0.0;
  EXPECT_EQ(EstimateVerticalVanishingPoint({}, Camera(), Eigen::Matrix3d::Identity(), options)
                .status()
                .code(),
            StatusCode::kInvalidArgument);
}

TEST(YawFromFacadesTest, PairRootIsExactAndFacesTheFacade) {
  // A sill on the front wall, seen with the true rotation: the root must be phi = 0 for the
  // front's normal, and applying a known yaw error must give it back.
  const CameraPose pose = TruePose();
  LineSegment s;
  ASSERT_TRUE(ProjectSegment({-3.0, 25.0, 6.0}, {1.0, 25.0, 6.0}, pose, Camera(), &s));
  for (double error_deg : {0.0, 17.0, -29.0}) {
    const Eigen::Matrix3d r_v = RotationZ(DegToRad(error_deg)) * pose.world_from_cam;
    std::vector<HorizontalLine> lines = HorizontalLines({s}, Camera(), r_v, YawOptions());
    ASSERT_EQ(lines.size(), 1u);
    const std::optional<double> phi = YawFromLineAndFacade(lines[0], {0.0, -1.0});
    ASSERT_TRUE(phi.has_value());
    EXPECT_NEAR(RadToDeg(*phi), -error_deg, 1e-9);
    EXPECT_NEAR(YawResidualDeg(lines[0], {0.0, -1.0}, *phi), 0.0, 1e-9);
    // The back of the same wall is never the answer: its facing root is pi away.
    const std::optional<double> back = YawFromLineAndFacade(lines[0], {0.0, 1.0});
    ASSERT_TRUE(back.has_value());
    EXPECT_GT(std::abs(RadToDeg(*back) + error_deg), 179.0);
  }
}

TEST(YawFromFacadesTest, MapFreeCoreRecoversYaw) {
  const CameraPose pose = TruePose();
  const std::vector<LineSegment> segments = SceneSegments(pose, Camera());
  const Eigen::Matrix3d r_v = RotationZ(DegToRad(-12.0)) * pose.world_from_cam;
  const std::vector<HorizontalLine> lines = HorizontalLines(segments, Camera(), r_v, YawOptions());
  ASSERT_GT(lines.size(), 20u);
  // Every line may lie on any of the canyon's three walls: the consensus must sort it out.
  const std::vector<std::vector<Eigen::Vector2d>> normals(lines.size(),
                                                          {{0.0, -1.0}, {1.0, 0.0}, {-1.0, 0.0}});
  StatusOr<YawEstimate> yaw = SolveYaw(lines, normals, r_v, YawOptions());
  ASSERT_TRUE(yaw.ok()) << yaw.status().ToString();
  ASSERT_TRUE(yaw->found) << yaw->reason;
  EXPECT_NEAR(RadToDeg(yaw->correction_rad), 12.0, 0.01);
  EXPECT_LT(RotationAngleBetweenDeg(yaw->world_from_cam, pose.world_from_cam), 0.01);
}

Eigen::Vector2d Rotated(const Eigen::Vector2d& v, double deg) {
  const double c = std::cos(DegToRad(deg));
  const double s = std::sin(DegToRad(deg));
  return {c * v.x() - s * v.y(), s * v.x() + c * v.y()};
}

TEST(YawFromFacadesTest, HeadingPriorPicksBetweenEquallyGoodAssignments) {
  // Every line may lie on the canyon's walls or on the same walls turned by 30 degrees (a map
  // with two street grids in view): two exact consensuses, 30 degrees apart. The compass must
  // decide, whichever of the two it is nearer to.
  const CameraPose pose = TruePose();
  const std::vector<LineSegment> segments = SceneSegments(pose, Camera());
  std::vector<Eigen::Vector2d> walls;
  for (const Wall& w : Canyon()) {
    walls.push_back(w.normal());
    walls.push_back(Rotated(w.normal(), 30.0));
  }
  YawOptions options;
  options.heading_prior_sigma_deg = 10.0;
  // Sensor 8 deg off the truth: the true assignment (correction -8) beats the turned one (+22).
  // Sensor 24 deg off: the turned one (correction +6) is nearer and wins, as a prior should.
  for (const auto& [sensor_error_deg, expected_correction_deg] :
       {std::pair{8.0, -8.0}, std::pair{24.0, 6.0}}) {
    const Eigen::Matrix3d r_v = RotationZ(DegToRad(sensor_error_deg)) * pose.world_from_cam;
    const std::vector<HorizontalLine> lines = HorizontalLines(segments, Camera(), r_v, options);
    const std::vector<std::vector<Eigen::Vector2d>> normals(lines.size(), walls);
    StatusOr<YawEstimate> yaw = SolveYaw(lines, normals, r_v, options);
    ASSERT_TRUE(yaw.ok()) << yaw.status().ToString();
    ASSERT_TRUE(yaw->found) << yaw->reason;
    EXPECT_NEAR(RadToDeg(yaw->correction_rad), expected_correction_deg, 0.01)
        << "sensor " << sensor_error_deg << " deg off";
    ASSERT_GE(yaw->peaks.size(), 2u);
    EXPECT_LT(yaw->peaks[1].prior, yaw->peaks[0].prior);
  }
}

TEST(YawFromFacadesTest, ViewpointsAroundTheSensorOfferTheFacadesItReallySees) {
  // From a wrong sensor position the map shows walls turned by 30 degrees. Alone, that view
  // locks the yaw 30 degrees off; with a second viewpoint that sees the real walls, the line
  // consensus ties and the compass (4 deg off) picks the real walls.
  const CameraPose pose = TruePose();
  const std::vector<LineSegment> segments = SceneSegments(pose, Camera());
  const FacadeRayCast right = CanyonCaster();
  const FacadeRayCast wrong = [right](const Eigen::Vector3d& ray) {
    const Eigen::Vector2d h = Rotated(ray.head<2>(), -30.0);
    const std::optional<Eigen::Vector2d> n = right({h.x(), h.y(), ray.z()});
    return n.has_value() ? std::optional<Eigen::Vector2d>(Rotated(*n, 30.0)) : std::nullopt;
  };
  YawOptions options;
  options.heading_prior_sigma_deg = 15.0;
  const Eigen::Matrix3d r_v = RotationZ(DegToRad(4.0)) * pose.world_from_cam;
  StatusOr<YawEstimate> alone = EstimateYawFromFacades(segments, Camera(), r_v, wrong, options);
  ASSERT_TRUE(alone.ok()) << alone.status().ToString();
  ASSERT_TRUE(alone->found) << alone->reason;
  EXPECT_NEAR(RadToDeg(alone->correction_rad), 26.0, 0.01);
  StatusOr<YawEstimate> both =
      EstimateYawFromFacades(segments, Camera(), r_v, {wrong, right}, options);
  ASSERT_TRUE(both.ok()) << both.status().ToString();
  ASSERT_TRUE(both->found) << both->reason;
  EXPECT_NEAR(RadToDeg(both->correction_rad), -4.0, 0.01);
  EXPECT_EQ(EstimateYawFromFacades(segments, Camera(), r_v, std::vector<FacadeRayCast>{}, options)
                .status()
                .code(),
            StatusCode::kInvalidArgument);
}

TEST(OrientationTest, ExactLinesRecoverTheRotationFromThirtyDegreesOff) {
  const CameraPose pose = TruePose();
  const std::vector<LineSegment> segments = SceneSegments(pose, Camera());
  const HeadingPitchRoll truth = HeadingPitchRollFromWorldFromCam(pose.world_from_cam);
  for (double dh : {-30.0, -20.0, -7.0, 0.0, 11.0, 25.0, 30.0}) {
    const Eigen::Matrix3d sensor = Perturbed(truth, dh, 2.5, -3.0);
    StatusOr<OrientationEstimate> o =
        EstimateOrientation(segments, Camera(), sensor, CanyonCaster(), OrientationOptions());
    ASSERT_TRUE(o.ok()) << o.status().ToString();
    ASSERT_TRUE(o->vertical_corrected && o->yaw_corrected) << o->message;
    const HeadingPitchRoll hpr = HeadingPitchRollFromWorldFromCam(o->world_from_cam);
    EXPECT_NEAR(WrapDeg180(hpr.heading_deg - truth.heading_deg), 0.0, 0.01) << "dh " << dh;
    EXPECT_NEAR(hpr.pitch_deg, truth.pitch_deg, 0.01);
    EXPECT_NEAR(hpr.roll_deg, truth.roll_deg, 0.01);
    EXPECT_LT(RotationAngleBetweenDeg(o->world_from_cam, pose.world_from_cam), 0.01);
  }
}

TEST(OrientationTest, NoisyLinesWithOutliers) {
  const CameraPose pose = TruePose();
  const HeadingPitchRoll truth = HeadingPitchRollFromWorldFromCam(pose.world_from_cam);
  std::mt19937 rng(4);
  std::normal_distribution<double> pixel_noise(0.0, 0.5);
  std::uniform_real_distribution<double> ux(0.0, 1023.0), uy(0.0, 767.0);
  std::normal_distribution<double> heading_error(0.0, 15.0), tilt_error(0.0, 3.0);
  // Pure pixel noise: inverse-variance (length^2) line weights are the right ones here; the
  // default (length^1, chosen on real photos where the errors are not pixel noise) is checked
  // against a looser bound.
  OrientationOptions pixel_noise_options;
  pixel_noise_options.joint_line_weight_power = 2.0;
  std::vector<double> errors;
  std::vector<double> default_errors;
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<LineSegment> segments = SceneSegments(pose, Camera());
    for (LineSegment& s : segments) {
      s.a += Eigen::Vector2d(pixel_noise(rng), pixel_noise(rng));
      s.b += Eigen::Vector2d(pixel_noise(rng), pixel_noise(rng));
    }
    const size_t inliers = segments.size();
    for (size_t k = 0; k < inliers / 3; ++k) {  // 25% clutter: random segments
      LineSegment s;
      s.a = {ux(rng), uy(rng)};
      s.b = s.a + Eigen::Vector2d(ux(rng) - 511.5, uy(rng) - 383.5) * 0.2;
      segments.push_back(s);
    }
    const double dh = std::clamp(heading_error(rng), -30.0, 30.0);
    const Eigen::Matrix3d sensor = Perturbed(truth, dh, tilt_error(rng), tilt_error(rng));
    StatusOr<OrientationEstimate> o =
        EstimateOrientation(segments, Camera(), sensor, CanyonCaster(), pixel_noise_options);
    ASSERT_TRUE(o.ok());
    ASSERT_TRUE(o->vertical_corrected && o->yaw_corrected) << o->message;
    errors.push_back(RotationAngleBetweenDeg(o->world_from_cam, pose.world_from_cam));
    o = EstimateOrientation(segments, Camera(), sensor, CanyonCaster(), OrientationOptions());
    ASSERT_TRUE(o.ok());
    ASSERT_TRUE(o->vertical_corrected && o->yaw_corrected) << o->message;
    default_errors.push_back(RotationAngleBetweenDeg(o->world_from_cam, pose.world_from_cam));
  }
  std::sort(errors.begin(), errors.end());
  EXPECT_LT(errors[errors.size() / 2], 0.15) << "median rotation error";
  EXPECT_LT(errors.back(), 0.75) << "worst rotation error";
  std::sort(default_errors.begin(), default_errors.end());
  EXPECT_LT(default_errors[default_errors.size() / 2], 0.4) << "median, default options";
  EXPECT_LT(default_errors.back(), 1.0) << "worst, default options";
}

TEST(OrientationTest, JointRefinementUndoesAVerticalTwoDegreesOff) {
  // R_v two degrees off in roll: the yaw stage, solved with that vertical, compensates with a
  // wrong yaw; the joint refinement re-selects the lines under each refined rotation and must
  // recover all three angles, with either method.
  const CameraPose pose = TruePose();
  const std::vector<LineSegment> segments = SceneSegments(pose, Camera());
  const HeadingPitchRoll truth = HeadingPitchRollFromWorldFromCam(pose.world_from_cam);
  VerticalEstimate vertical;
  vertical.found = true;
  vertical.world_from_cam = Perturbed(truth, 8.0, 0.0, 2.0);
  for (OrientationOptions::JointMethod method :
       {OrientationOptions::JointMethod::kVanishingDirections,
        OrientationOptions::JointMethod::kLineLeastSquares}) {
    OrientationOptions options;
    options.joint_method = method;
    StatusOr<YawEstimate> yaw = EstimateYawFromFacades(segments, Camera(), vertical.world_from_cam,
                                                       CanyonCaster(), options.yaw);
    ASSERT_TRUE(yaw.ok() && yaw->found);
    ASSERT_FALSE(yaw->peaks.empty());
    Eigen::Matrix3d r = yaw->world_from_cam;
    const double two_stage_error = RotationAngleBetweenDeg(r, pose.world_from_cam);
    EXPECT_GT(two_stage_error, 1.5);
    double change = 0.0;
    ASSERT_TRUE(RefineOrientationJointly(segments, Camera(), vertical, *yaw, options, &r, &change));
    EXPECT_LT(RotationAngleBetweenDeg(r, pose.world_from_cam), 0.05);
    EXPECT_NEAR(change, two_stage_error, 0.1);
    // Without re-selection the two-stage inliers (selected under the wrong vertical) are all
    // there is; it must still not get worse.
    options.joint_reselect = false;
    r = yaw->world_from_cam;
    if (RefineOrientationJointly(segments, Camera(), vertical, *yaw, options, &r, &change)) {
      EXPECT_LT(RotationAngleBetweenDeg(r, pose.world_from_cam), two_stage_error);
    }
  }
}

TEST(OrientationTest, RejectsInvalidJointOptions) {
  std::string error;
  OrientationOptions options;
  EXPECT_TRUE(options.IsValid(&error)) << error;
  options.joint_peaks = 0;
  EXPECT_FALSE(options.IsValid(&error));
  options = OrientationOptions();
  options.joint_loss_scale_deg = 0.0;
  EXPECT_FALSE(options.IsValid(&error));
  options = OrientationOptions();
  options.joint_line_weight_power = -1.0;
  EXPECT_FALSE(options.IsValid(&error));
  options = OrientationOptions();
  options.joint_min_group_lines = 1;
  EXPECT_FALSE(options.IsValid(&error));
}

TEST(VerticalVanishingPointTest, InliersComeFromAllCandidatesNotOnlyThePairSearch) {
  const CameraPose pose = TruePose();
  const std::vector<LineSegment> segments = SceneSegments(pose, Camera());
  const HeadingPitchRoll truth = HeadingPitchRollFromWorldFromCam(pose.world_from_cam);
  const Eigen::Matrix3d sensor = Perturbed(truth, 0.0, 2.0, -2.0);
  VerticalOptions options;
  StatusOr<VerticalEstimate> v =
      EstimateVerticalVanishingPoint(segments, Camera(), sensor, options);
  ASSERT_TRUE(v.ok() && v->found) << v->reason;
  const int all = v->inliers;
  ASSERT_GT(all, 8);
  options.max_candidates = 4;  // the pair search sees 4; the inliers come from all
  v = EstimateVerticalVanishingPoint(segments, Camera(), sensor, options);
  ASSERT_TRUE(v.ok() && v->found) << v->reason;
  EXPECT_EQ(v->inliers, all);
  EXPECT_LT(UpErrorDeg(v->world_from_cam, pose.world_from_cam), 0.01);
  options.refine_on_all_candidates = false;
  v = EstimateVerticalVanishingPoint(segments, Camera(), sensor, options);
  ASSERT_TRUE(v.ok() && v->found) << v->reason;
  EXPECT_LE(v->inliers, 4);
}

TEST(OrientationTest, WithoutMapOnlyPitchAndRollAreCorrected) {
  const CameraPose pose = TruePose();
  const HeadingPitchRoll truth = HeadingPitchRollFromWorldFromCam(pose.world_from_cam);
  const Eigen::Matrix3d sensor = Perturbed(truth, 10.0, 3.0, 3.0);
  StatusOr<OrientationEstimate> o = EstimateOrientation(SceneSegments(pose, Camera()), Camera(),
                                                        sensor, nullptr, OrientationOptions());
  ASSERT_TRUE(o.ok());
  EXPECT_TRUE(o->vertical_corrected);
  EXPECT_FALSE(o->yaw_corrected);
  EXPECT_NE(o->message.find("heading kept"), std::string::npos) << o->message;
  EXPECT_LT(UpErrorDeg(o->world_from_cam, pose.world_from_cam), 0.01);
  EXPECT_TRUE(o->manhattan_refined) << o->message;
  EXPECT_NEAR(HeadingPitchRollFromWorldFromCam(o->world_from_cam).heading_deg,
              truth.heading_deg + 10.0, 1.0);
}

// Without a map, the horizontal lines' own Manhattan frame corrects a vertical that the
// vertical lines alone get wrong: every vertical segment's top end is pushed 8 px to the right
// (a consistent error, as lens distortion or a leaning pole makes), the horizontal ones exact.
TEST(OrientationTest, WithoutMapTheManhattanFrameCorrectsABiasedVertical) {
  const CameraPose pose = TruePose();
  const HeadingPitchRoll truth = HeadingPitchRollFromWorldFromCam(pose.world_from_cam);
  const Eigen::Matrix3d sensor = Perturbed(truth, 10.0, 3.0, 3.0);
  std::vector<LineSegment> segments = SceneSegments(pose, Camera());
  int biased = 0;
  for (LineSegment& s : segments) {
    const Eigen::Vector2d d = s.b - s.a;
    if (std::abs(d.x()) > 0.3 * std::abs(d.y())) continue;  // not a vertical edge
    (s.a.y() < s.b.y() ? s.a : s.b).x() += 8.0;
    ++biased;
  }
  ASSERT_GE(biased, 10);
  OrientationOptions options;
  options.manhattan_without_facades = false;
  StatusOr<OrientationEstimate> alone =
      EstimateOrientation(segments, Camera(), sensor, nullptr, options);
  options.manhattan_without_facades = true;
  StatusOr<OrientationEstimate> manhattan =
      EstimateOrientation(segments, Camera(), sensor, nullptr, options);
  ASSERT_TRUE(alone.ok() && manhattan.ok());
  ASSERT_TRUE(alone->vertical_corrected && manhattan->vertical_corrected);
  EXPECT_FALSE(alone->manhattan_refined);
  EXPECT_TRUE(manhattan->manhattan_refined) << manhattan->message;
  EXPECT_GT(manhattan->manhattan_lines, 10);
  EXPECT_NE(manhattan->message.find("Manhattan"), std::string::npos) << manhattan->message;
  const double alone_error = UpErrorDeg(alone->world_from_cam, pose.world_from_cam);
  const double manhattan_error = UpErrorDeg(manhattan->world_from_cam, pose.world_from_cam);
  std::printf("biased verticals: up error %.3f deg alone, %.3f with the Manhattan frame\n",
              alone_error, manhattan_error);
  // The joint fit shares the disagreement among the three directions (kVanishingDirections):
  // the vertical keeps part of its error, the rest goes to the horizontals' exact lines.
  EXPECT_GT(alone_error, 0.3);
  EXPECT_LT(manhattan_error, 0.75 * alone_error);
  // Only the vertical is taken from the Manhattan fit: the heading stays the sensor's (the
  // lines' own frame says nothing about north), whatever yaw the joint fit found. The camera's
  // forward axis keeps its azimuth: the levelling is the smallest rotation about a horizontal
  // axis, as in the vertical stage (AlignVertical).
  const Eigen::Vector3d forward = manhattan->world_from_cam.col(2);
  const Eigen::Vector3d forward_v = manhattan->vertical.world_from_cam.col(2);
  const Eigen::Matrix3d expected =
      AlignVertical(manhattan->vertical.world_from_cam,
                    manhattan->world_from_cam.transpose() * Eigen::Vector3d::UnitZ());
  EXPECT_LT(RotationAngleBetweenDeg(manhattan->world_from_cam, expected), 1e-6);
  EXPECT_GT(forward.dot(forward_v), std::cos(DegToRad(5.0)));
}

}  // namespace
}  // namespace citypose
