#include "core/estimate/yaw_from_facades.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <numbers>

#include "core/estimate/vertical_vanishing_point.h"
#include "core/geo/rotation.h"

namespace citypose {
namespace {

using Normals = std::vector<std::vector<Eigen::Vector2d>>;
// Fills the candidate façade normals of every line for a yaw hypothesis phi.
using AssignFn = std::function<void(double phi, Normals* normals)>;

constexpr double kPi = std::numbers::pi;

double WrapPi(double a) {
  a = std::remainder(a, 2.0 * kPi);
  return a <= -kPi ? a + 2.0 * kPi : a;
}

// The façade's horizontal direction h = n x z for an outward normal n = (nx, ny, 0).
Eigen::Vector2d FacadeDirection(const Eigen::Vector2d& normal) {
  return Eigen::Vector2d(normal.y(), -normal.x()).normalized();
}

// Eq. 6 coefficients: m . Rz(-phi) h = A cos(phi) + B sin(phi).
void Coefficients(const Eigen::Vector3d& m, const Eigen::Vector2d& h, double* a, double* b) {
  *a = m.x() * h.x() + m.y() * h.y();
  *b = m.x() * h.y() - m.y() * h.x();
}

bool Faces(const HorizontalLine& line, const Eigen::Vector2d& normal, double phi) {
  const double c = std::cos(phi);
  const double s = std::sin(phi);
  const Eigen::Vector2d ray(c * line.ray_mid.x() - s * line.ray_mid.y(),
                            s * line.ray_mid.x() + c * line.ray_mid.y());
  return ray.dot(normal) < 0.0;
}

// sin of the residual angle.
double SinResidual(const HorizontalLine& line, const Eigen::Vector2d& normal, double phi) {
  double a = 0.0;
  double b = 0.0;
  Coefficients(line.plane_normal, FacadeDirection(normal), &a, &b);
  return std::abs(a * std::cos(phi) + b * std::sin(phi));
}

struct Evaluation {
  double phi = 0.0;
  double score = 0.0;
  std::vector<int> inliers;               // into lines
  std::vector<Eigen::Vector2d> assigned;  // the façade normal each inlier was explained by
  double sum_sq_deg = 0.0;
};

double ScoreWeight(const HorizontalLine& line, double weight_power) {
  return std::pow(line.weight, weight_power);
}

Evaluation Evaluate(const std::vector<HorizontalLine>& lines, const Normals& normals, double phi,
                    double sin_sigma, double weight_power) {
  Evaluation e;
  e.phi = phi;
  for (int i = 0; i < static_cast<int>(lines.size()); ++i) {
    double best = sin_sigma;
    const Eigen::Vector2d* best_normal = nullptr;
    for (const Eigen::Vector2d& n : normals[i]) {
      if (!Faces(lines[i], n, phi)) continue;
      const double r = SinResidual(lines[i], n, phi);
      if (r < best) {
        best = r;
        best_normal = &n;
      }
    }
    if (best_normal == nullptr) continue;
    const double u = best / sin_sigma;
    // MSAC: truncated quadratic, length^power-weighted.
    e.score += ScoreWeight(lines[i], weight_power) * (1.0 - u * u);
    e.inliers.push_back(i);
    e.assigned.push_back(*best_normal);
    const double deg = RadToDeg(std::asin(std::min(1.0, best)));
    e.sum_sq_deg += deg * deg;
  }
  return e;
}

// Least squares over the inliers: minimise sum w (A c + B s)^2 over unit (c, s), the smallest
// eigenvector of a 2x2 scatter matrix; of phi and phi + pi the one nearer `near`.
double RefinePhi(const std::vector<HorizontalLine>& lines, const Evaluation& e, double near) {
  Eigen::Matrix2d scatter = Eigen::Matrix2d::Zero();
  for (size_t k = 0; k < e.inliers.size(); ++k) {
    const HorizontalLine& line = lines[e.inliers[k]];
    double a = 0.0;
    double b = 0.0;
    Coefficients(line.plane_normal, FacadeDirection(e.assigned[k]), &a, &b);
    const Eigen::Vector2d v(a, b);
    // Endpoint noise tilts the plane by about sigma_px / length: weight by length^2 (inverse
    // variance).
    scatter += line.weight * line.weight * v * v.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> solver(scatter);
  const Eigen::Vector2d cs = solver.eigenvectors().col(0);
  const double phi = std::atan2(cs.y(), cs.x());
  const double other = WrapPi(phi + kPi);
  return std::abs(WrapPi(phi - near)) <= std::abs(WrapPi(other - near)) ? phi : other;
}

struct Hypothesis {
  double phi;
  double weight;
};

// Peaks of the length-weighted hypothesis density (window +-sigma), non-maximum suppressed.
std::vector<double> HypothesisPeaks(std::vector<Hypothesis> hypotheses, double sigma_rad,
                                    int max_peaks) {
  std::vector<double> peaks;
  if (hypotheses.empty()) return peaks;
  std::sort(hypotheses.begin(), hypotheses.end(),
            [](const Hypothesis& x, const Hypothesis& y) { return x.phi < y.phi; });
  const int n = static_cast<int>(hypotheses.size());
  // Window sums by two pointers over the sorted angles (the range is within (-pi/2, pi/2), so
  // no wrap-around is needed).
  std::vector<double> density(n, 0.0);
  std::vector<double> mean(n, 0.0);
  int lo = 0;
  int hi = 0;
  double sum_w = 0.0;
  double sum_wphi = 0.0;
  for (int i = 0; i < n; ++i) {
    while (hi < n && hypotheses[hi].phi <= hypotheses[i].phi + sigma_rad) {
      sum_w += hypotheses[hi].weight;
      sum_wphi += hypotheses[hi].weight * hypotheses[hi].phi;
      ++hi;
    }
    while (hypotheses[lo].phi < hypotheses[i].phi - sigma_rad) {
      sum_w -= hypotheses[lo].weight;
      sum_wphi -= hypotheses[lo].weight * hypotheses[lo].phi;
      ++lo;
    }
    density[i] = sum_w;
    mean[i] = sum_w > 0.0 ? sum_wphi / sum_w : hypotheses[i].phi;
  }
  std::vector<int> order(n);
  for (int i = 0; i < n; ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](int x, int y) { return density[x] > density[y]; });
  const double suppress = std::max(4.0 * sigma_rad, DegToRad(2.0));
  for (int i : order) {
    if (static_cast<int>(peaks.size()) >= max_peaks) break;
    bool near_existing = false;
    for (double p : peaks) near_existing |= std::abs(p - mean[i]) < suppress;
    if (!near_existing) peaks.push_back(mean[i]);
  }
  return peaks;
}

// The compass's say in the choice between peaks: a Gaussian in the correction, 1 when off.
double HeadingPrior(double phi, const YawOptions& options) {
  if (!(options.heading_prior_sigma_deg > 0.0)) return 1.0;
  const double z = RadToDeg(phi) / options.heading_prior_sigma_deg;
  return std::exp(-0.5 * z * z);
}

// Hypotheses from all pairs, the peaks refined with re-assignment; shared by SolveYaw and the
// ray-cast version.
YawEstimate Solve(const std::vector<HorizontalLine>& lines, const std::vector<Hypothesis>& hyps,
                  const AssignFn& assign, const Eigen::Matrix3d& world_from_cam_v,
                  const YawOptions& options) {
  YawEstimate estimate;
  estimate.world_from_cam = world_from_cam_v;
  estimate.candidates = static_cast<int>(lines.size());
  estimate.hypotheses = static_cast<int>(hyps.size());
  if (hyps.empty()) {
    estimate.reason = "no horizontal segment could be paired with a visible façade";
    return estimate;
  }
  const double sigma = DegToRad(options.sigma_deg);
  const double sin_sigma = std::sin(sigma);
  const double max_correction = DegToRad(options.max_correction_deg);

  Evaluation best;
  double best_posterior = -1.0;
  Normals normals(lines.size());
  estimate.lines = lines;
  estimate.world_from_cam_v = world_from_cam_v;
  for (double peak : HypothesisPeaks(hyps, sigma, options.max_peaks)) {
    assign(peak, &normals);
    Evaluation e = Evaluate(lines, normals, peak, sin_sigma, options.score_weight_power);
    Normals e_normals = normals;
    // Least squares is not robust: a few long lines explained by the wrong façade can pull the
    // yaw away from the consensus (LES scene: from -3.5 to -10.3 degrees, losing 23 of 63
    // inliers). A step is kept only when the re-assigned consensus score improves.
    for (int iteration = 0; iteration < options.refine_iterations && e.inliers.size() >= 2;
         ++iteration) {
      const double refined = RefinePhi(lines, e, e.phi);
      if (!(std::abs(refined) <= max_correction)) break;
      assign(refined, &normals);
      Evaluation next = Evaluate(lines, normals, refined, sin_sigma, options.score_weight_power);
      if (!(next.score > e.score)) break;
      e = std::move(next);
      e_normals = normals;
    }
    const double prior = HeadingPrior(e.phi, options);
    estimate.peaks.push_back(
        {e.phi, e.score, static_cast<int>(e.inliers.size()), std::move(e_normals), prior});
    if (e.score * prior > best_posterior) {
      best_posterior = e.score * prior;
      best = std::move(e);
    }
  }
  std::stable_sort(
      estimate.peaks.begin(), estimate.peaks.end(),
      [](const YawPeak& x, const YawPeak& y) { return x.score * x.prior > y.score * y.prior; });
  if (static_cast<int>(best.inliers.size()) < options.min_inliers) {
    estimate.reason = "too few horizontal segments agree with the façades (" +
                      std::to_string(best.inliers.size()) + " inliers, need " +
                      std::to_string(options.min_inliers) + ")";
    return estimate;
  }
  estimate.found = true;
  estimate.correction_rad = best.phi;
  estimate.world_from_cam = RotationZ(best.phi) * world_from_cam_v;
  estimate.inliers = static_cast<int>(best.inliers.size());
  estimate.inlier_rms_deg = std::sqrt(best.sum_sq_deg / best.inliers.size());
  for (size_t k = 0; k < best.inliers.size(); ++k) {
    estimate.inlier_indices.push_back(lines[best.inliers[k]].index);
    estimate.inlier_facade_normals.push_back(best.assigned[k]);
  }
  return estimate;
}

void AddHypotheses(const std::vector<HorizontalLine>& lines, const Normals& normals,
                   double max_correction, double weight_power, std::vector<Hypothesis>* hyps) {
  for (size_t i = 0; i < lines.size(); ++i) {
    for (const Eigen::Vector2d& n : normals[i]) {
      const std::optional<double> phi = YawFromLineAndFacade(lines[i], n);
      if (phi.has_value() && std::abs(*phi) <= max_correction) {
        hyps->push_back({*phi, ScoreWeight(lines[i], weight_power)});
      }
    }
  }
}

Status CheckInputs(const Eigen::Matrix3d& world_from_cam_v, const YawOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) return InvalidArgumentError(error);
  if (!world_from_cam_v.allFinite()) return InvalidArgumentError("R_v is not finite");
  return Status::Ok();
}

}  // namespace

bool YawOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* message) {
    if (error != nullptr) *error = message;
    return false;
  };
  if (!(min_length_px >= 0.0 && std::isfinite(min_length_px))) {
    return fail("yaw min_length_px must be finite and >= 0");
  }
  if (!(vertical_exclusion_deg >= 0.0 && vertical_exclusion_deg < 90.0)) {
    return fail("yaw vertical_exclusion_deg must be in [0, 90)");
  }
  if (!(min_plane_tilt_deg >= 0.0 && min_plane_tilt_deg < 90.0)) {
    return fail("yaw min_plane_tilt_deg must be in [0, 90)");
  }
  if (!(horizon_margin_deg >= 0.0 && horizon_margin_deg <= 90.0)) {
    return fail("yaw horizon_margin_deg must be in [0, 90]");
  }
  if (!(sigma_deg > 0.0 && sigma_deg <= 10.0)) return fail("yaw sigma_deg must be in (0, 10]");
  if (!(max_correction_deg > 0.0 && max_correction_deg < 90.0)) {
    return fail("yaw max_correction_deg must be in (0, 90)");
  }
  if (!(start_range_deg >= 0.0 && start_range_deg <= max_correction_deg)) {
    return fail("yaw start_range_deg must be in [0, max_correction_deg]");
  }
  if (!(start_step_deg > 0.0 && start_step_deg <= 90.0)) {
    return fail("yaw start_step_deg must be in (0, 90]");
  }
  if (max_lines < 1) return fail("yaw max_lines must be >= 1");
  if (max_peaks < 1) return fail("yaw max_peaks must be >= 1");
  if (min_inliers < 1) return fail("yaw min_inliers must be >= 1");
  if (!(score_weight_power >= 0.0 && score_weight_power <= 4.0)) {
    return fail("yaw score_weight_power must be in [0, 4]");
  }
  if (refine_iterations < 0 || refine_iterations > 100) {
    return fail("yaw refine_iterations must be in [0, 100]");
  }
  if (!(heading_prior_sigma_deg >= 0.0 && heading_prior_sigma_deg <= 180.0)) {
    return fail("yaw heading_prior_sigma_deg must be in [0, 180]");
  }
  return true;
}

std::optional<double> YawFromLineAndFacade(const HorizontalLine& line,
                                           const Eigen::Vector2d& facade_normal) {
  const Eigen::Vector2d h = FacadeDirection(facade_normal);
  double a = 0.0;
  double b = 0.0;
  Coefficients(line.plane_normal, h, &a, &b);
  const double r = std::hypot(a, b);
  if (!(r > 1e-9)) return std::nullopt;
  // A q^2 - 2 B q - A = 0. The root away from zero division: t = B + sign(B) r, q1 = t / A and
  // q2 = -A / t (q1 q2 = -1); phi = 2 atan(q) for each, written with atan2 so A = 0 (phi = pi)
  // needs no special case.
  const double t = b + std::copysign(r, b);
  const double phi1 = WrapPi(2.0 * std::atan2(t, a));
  const double phi2 = WrapPi(2.0 * std::atan2(-a, t));
  if (Faces(line, facade_normal, phi1)) return phi1;
  if (Faces(line, facade_normal, phi2)) return phi2;
  return std::nullopt;  // the viewing ray is parallel to the façade
}

double YawResidualDeg(const HorizontalLine& line, const Eigen::Vector2d& facade_normal,
                      double phi) {
  return RadToDeg(std::asin(std::min(1.0, SinResidual(line, facade_normal, phi))));
}

std::vector<HorizontalLine> HorizontalLines(const std::vector<LineSegment>& segments,
                                            const PinholeCamera& camera,
                                            const Eigen::Matrix3d& world_from_cam_v,
                                            const YawOptions& options) {
  std::vector<HorizontalLine> lines;
  const Eigen::Vector3d up_in_cam = world_from_cam_v.transpose() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d vp = camera.K() * up_in_cam;
  const double sin_tilt = std::sin(DegToRad(options.min_plane_tilt_deg));
  const double sin_horizon = std::sin(DegToRad(options.horizon_margin_deg));
  const double cos_vertical = std::cos(DegToRad(options.vertical_exclusion_deg));
  for (int i = 0; i < static_cast<int>(segments.size()); ++i) {
    const LineSegment& s = segments[i];
    const double length = s.Length();
    if (!(length >= options.min_length_px)) continue;
    HorizontalLine line;
    line.index = i;
    line.weight = length;
    line.ray_a = (world_from_cam_v * camera.BackProject(s.a)).normalized();
    line.ray_b = (world_from_cam_v * camera.BackProject(s.b)).normalized();
    line.ray_mid = (world_from_cam_v * camera.BackProject(0.5 * (s.a + s.b))).normalized();
    if (options.drop_below_horizon && line.ray_a.z() < -sin_horizon &&
        line.ray_b.z() < -sin_horizon) {
      continue;
    }
    // Near-vertical in the image (towards the vertical vanishing point): a vertical line.
    const Eigen::Vector2d mid = 0.5 * (s.a + s.b);
    const Eigen::Vector2d to_vp(vp.x() - vp.z() * mid.x(), vp.y() - vp.z() * mid.y());
    const Eigen::Vector2d dir = s.b - s.a;
    if (to_vp.norm() > 0.0 && std::abs(to_vp.dot(dir)) > cos_vertical * to_vp.norm() * length) {
      continue;
    }
    const Eigen::Vector3d n = InterpretationPlaneNormal(s, camera);
    if (n.isZero()) continue;
    line.plane_normal = world_from_cam_v * n;
    if (line.plane_normal.head<2>().norm() < sin_tilt) continue;  // plane nearly horizontal
    lines.push_back(line);
  }
  if (static_cast<int>(lines.size()) > options.max_lines) {
    std::partial_sort(
        lines.begin(), lines.begin() + options.max_lines, lines.end(),
        [](const HorizontalLine& x, const HorizontalLine& y) { return x.weight > y.weight; });
    lines.resize(options.max_lines);
  }
  return lines;
}

StatusOr<YawEstimate> SolveYaw(const std::vector<HorizontalLine>& lines,
                               const Normals& facade_normals,
                               const Eigen::Matrix3d& world_from_cam_v, const YawOptions& options) {
  if (Status status = CheckInputs(world_from_cam_v, options); !status.ok()) return status;
  if (facade_normals.size() != lines.size()) {
    return InvalidArgumentError("one list of façade normals per line is required");
  }
  std::vector<Hypothesis> hyps;
  AddHypotheses(lines, facade_normals, DegToRad(options.max_correction_deg),
                options.score_weight_power, &hyps);
  const AssignFn fixed = [&facade_normals](double, Normals* normals) { *normals = facade_normals; };
  return Solve(lines, hyps, fixed, world_from_cam_v, options);
}

StatusOr<YawEstimate> EstimateYawFromFacades(const std::vector<LineSegment>& segments,
                                             const PinholeCamera& camera,
                                             const Eigen::Matrix3d& world_from_cam_v,
                                             const FacadeRayCast& cast, const YawOptions& options) {
  return EstimateYawFromFacades(segments, camera, world_from_cam_v,
                                std::vector<FacadeRayCast>{cast}, options);
}

StatusOr<YawEstimate> EstimateYawFromFacades(const std::vector<LineSegment>& segments,
                                             const PinholeCamera& camera,
                                             const Eigen::Matrix3d& world_from_cam_v,
                                             const std::vector<FacadeRayCast>& casts,
                                             const YawOptions& options) {
  if (Status status = CheckInputs(world_from_cam_v, options); !status.ok()) return status;
  std::string error;
  if (!camera.IsValid(&error)) return InvalidArgumentError("camera: " + error);
  if (casts.empty()) return InvalidArgumentError("no façade ray cast given");
  for (const FacadeRayCast& cast : casts) {
    if (!cast) return InvalidArgumentError("an empty façade ray cast was given");
  }
  const std::vector<HorizontalLine> lines =
      HorizontalLines(segments, camera, world_from_cam_v, options);

  // Ray casts through the endpoints and the midpoint, rotated by phi; the distinct façades hit
  // from any of the viewpoints.
  const auto cast_from = [&lines](const std::vector<FacadeRayCast>& from, double phi,
                                  Normals* normals) {
    normals->assign(lines.size(), {});
    const double c = std::cos(phi);
    const double s = std::sin(phi);
    for (size_t i = 0; i < lines.size(); ++i) {
      for (const Eigen::Vector3d* ray : {&lines[i].ray_a, &lines[i].ray_mid, &lines[i].ray_b}) {
        const Eigen::Vector3d dir(c * ray->x() - s * ray->y(), s * ray->x() + c * ray->y(),
                                  ray->z());
        if (!(dir.head<2>().norm() > 1e-9)) continue;  // straight up or down: no façade
        for (const FacadeRayCast& cast : from) {
          const std::optional<Eigen::Vector2d> normal = cast(dir);
          if (!normal.has_value()) continue;
          bool seen = false;
          for (const Eigen::Vector2d& n : (*normals)[i]) seen |= n.dot(*normal) > 0.99999;
          if (!seen) (*normals)[i].push_back(normal->normalized());
        }
      }
    }
  };
  // Scoring re-assigns every line from every viewpoint. The heading starts that only seed
  // hypotheses use the first cast (the sensor position) away from the sensor heading: with all
  // of them the stage took 15 instead of 12 ms (6 viewpoints, 100 Heidelberg scenes) for the
  // same errors.
  const std::vector<FacadeRayCast> first(casts.begin(), casts.begin() + 1);
  const AssignFn by_ray_cast = [&](double phi, Normals* normals) {
    cast_from(casts, phi, normals);
  };
  const double max_correction = DegToRad(options.max_correction_deg);
  std::vector<Hypothesis> hyps;
  Normals normals;
  const int steps = static_cast<int>(std::floor(options.start_range_deg / options.start_step_deg));
  for (int k = -steps; k <= steps; ++k) {
    cast_from(k == 0 ? casts : first, DegToRad(k * options.start_step_deg), &normals);
    AddHypotheses(lines, normals, max_correction, options.score_weight_power, &hyps);
  }
  return Solve(lines, hyps, by_ray_cast, world_from_cam_v, options);
}

}  // namespace citypose
