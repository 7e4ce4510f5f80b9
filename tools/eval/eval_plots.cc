#include "tools/eval/eval_plots.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "core/synth/scene_renderer.h"

namespace citypose::eval {
namespace {

const cv::Scalar kWhite(255, 255, 255);
const cv::Scalar kBlack(0, 0, 0);
const cv::Scalar kGrid(225, 225, 225);
const cv::Scalar kSensorColour(40, 40, 220);     // red (BGR)
const cv::Scalar kEstimateColour(200, 110, 20);  // blue
const cv::Scalar kTruthColour(40, 170, 40);      // green

std::string Fmt(const char* format, double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), format, v);
  return buf;
}

// The smallest of 1, 2, 2.5, 5 times a power of ten that is >= v, so axis ticks are round.
double NiceCeil(double v) {
  if (!(v > 0.0) || !std::isfinite(v)) return 1.0;
  const double p = std::pow(10.0, std::floor(std::log10(v)));
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0}) {
    if (m * p >= v * (1.0 - 1e-12)) return m * p;
  }
  return 10.0 * p;
}

void Text(cv::Mat* img, const std::string& s, cv::Point p, double scale = 0.45,
          const cv::Scalar& colour = kBlack, int thickness = 1) {
  cv::putText(*img, s, p, cv::FONT_HERSHEY_SIMPLEX, scale, colour, thickness, cv::LINE_AA);
}

void DottedHLine(cv::Mat* img, int x0, int x1, int y, const cv::Scalar& colour) {
  for (int x = x0; x < x1; x += 8) cv::line(*img, {x, y}, {std::min(x + 4, x1), y}, colour, 1);
}

// One panel of the ranked-error plot: both curves over the scene rank, y in [0, y_max]; values
// above y_max are drawn at the top edge (the panel says so).
void DrawRankedPanel(cv::Mat* img, cv::Rect area, const std::string& title, const char* unit,
                     std::vector<double> sensor, std::vector<double> estimate,
                     const std::array<double, 3>& thresholds) {
  std::sort(sensor.begin(), sensor.end());
  std::sort(estimate.begin(), estimate.end());
  const double sensor_max = sensor.empty() ? 0.0 : sensor.back();
  const double estimate_max = estimate.empty() ? 0.0 : estimate.back();
  // A few wild failures must not flatten the sensor curve: the axis stops at three times the
  // sensor's worst error and clipped values sit on the top edge.
  const double y_max = NiceCeil(
      std::max({sensor_max, std::min(estimate_max, 3.0 * sensor_max), thresholds.back() * 1.25}));
  const bool clipped = estimate_max > y_max;
  const int left = area.x + 62, right = area.x + area.width - 18;
  const int top = area.y + 40, bottom = area.y + area.height - 46;
  const size_t n = std::max(sensor.size(), estimate.size());
  auto px = [&](size_t rank) {
    return n <= 1
               ? (left + right) / 2
               : left + static_cast<int>(std::lround(static_cast<double>(rank) /
                                                     static_cast<double>(n - 1) * (right - left)));
  };
  auto py = [&](double v) {
    return bottom - static_cast<int>(std::lround(std::min(v, y_max) / y_max * (bottom - top)));
  };
  // Grid and y ticks.
  const double step = NiceCeil(y_max / 6.0);
  for (double v = 0.0; v <= y_max * (1 + 1e-9); v += step) {
    cv::line(*img, {left, py(v)}, {right, py(v)}, kGrid, 1);
    Text(img, Fmt("%g", v), {area.x + 8, py(v) + 5}, 0.42);
  }
  for (double t : thresholds) {
    if (t >= y_max) continue;
    DottedHLine(img, left, right, py(t), cv::Scalar(150, 150, 150));
    Text(img, Fmt("%g", t), {right - 24, py(t) - 3}, 0.36, cv::Scalar(120, 120, 120));
  }
  cv::rectangle(*img, {left, top}, {right, bottom}, kBlack, 1);
  // x ticks: ranks 1, n and a few between.
  const size_t xstep =
      std::max<size_t>(1, static_cast<size_t>(NiceCeil(static_cast<double>(n) / 5.0)));
  for (size_t r = 0; r < n; r += xstep) {
    Text(img, std::to_string(r + 1), {px(r) - 6, bottom + 18}, 0.42);
  }
  if (n > 1) Text(img, std::to_string(n), {px(n - 1) - 8, bottom + 18}, 0.42);
  Text(img, "scene rank (sorted by error)", {(left + right) / 2 - 100, bottom + 38}, 0.45);
  Text(img, title + " (" + unit + ")" + (clipped ? "  [larger errors drawn at the top]" : ""),
       {left, top - 14}, 0.55, kBlack, 1);
  auto curve = [&](const std::vector<double>& v, const cv::Scalar& colour, int width) {
    std::vector<cv::Point> pts;
    for (size_t i = 0; i < v.size(); ++i) pts.push_back({px(i), py(v[i])});
    if (pts.size() >= 2) cv::polylines(*img, pts, false, colour, width, cv::LINE_AA);
    if (v.size() <= 60) {
      for (const cv::Point& p : pts) cv::circle(*img, p, 3, colour, cv::FILLED, cv::LINE_AA);
    }
  };
  // The sensor curve is wider and underneath: where the estimate keeps the sensor's value (a
  // stage that did not run) both stay visible instead of one hiding the other.
  curve(sensor, kSensorColour, 5);
  curve(estimate, kEstimateColour, 2);
  // Legend.
  const int lx = left + 12, ly = top + 18;
  cv::line(*img, {lx, ly}, {lx + 26, ly}, kSensorColour, 5);
  Text(img, "sensor", {lx + 32, ly + 5});
  cv::line(*img, {lx, ly + 20}, {lx + 26, ly + 20}, kEstimateColour, 2);
  Text(img, "estimate", {lx + 32, ly + 25});
}

// Hershey fonts have ASCII only: multi-byte UTF-8 (e.g. "façade") would print as "??".
std::string Ascii(const std::string& s) {
  std::string out;
  for (size_t i = 0; i < s.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    if (c < 0x80) {
      out += s[i];
    } else if (c == 0xC3 && i + 1 < s.size()) {
      // Latin-1 letters: drop the accent (ç -> c, é -> e), which keeps words readable.
      const unsigned char d = static_cast<unsigned char>(s[++i]);
      static const char kMap[] = "AAAAAAACEEEEIIIIDNOOOOOxOUUUUYPsaaaaaaaceeeeiiiidnooooo/ouuuuypy";
      out += d >= 0x80 && d < 0xC0 ? kMap[d - 0x80] : '?';
    } else if ((c & 0xC0) != 0x80) {
      out += '?';
    }
  }
  return out;
}

// `s` cut (with "...") to fit `width` pixels in the given font scale.
std::string FitText(const std::string& s, int width, double scale) {
  auto w = [&](const std::string& t) {
    int baseline = 0;
    return cv::getTextSize(t, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &baseline).width;
  };
  if (w(s) <= width) return s;
  std::string t = s;
  while (!t.empty() && w(t + "...") > width) t.pop_back();
  return t + "...";
}

cv::Mat FitToHeight(const cv::Mat& img, int height) {
  cv::Mat out;
  const double s = static_cast<double>(height) / img.rows;
  cv::resize(img, out, cv::Size(), s, s, s < 1.0 ? cv::INTER_AREA : cv::INTER_LINEAR);
  return out;
}

cv::Mat WithTitle(const cv::Mat& panel, const std::string& title, const cv::Scalar& colour) {
  constexpr int kBar = 30;
  cv::Mat out(panel.rows + kBar, panel.cols, CV_8UC3, kWhite);
  panel.copyTo(out(cv::Rect(0, kBar, panel.cols, panel.rows)));
  cv::rectangle(out, {0, 0}, {10, kBar - 8}, colour, cv::FILLED);
  Text(&out, title, {16, kBar - 10}, 0.5);
  return out;
}

// Top-down map: footprints near the poses, north up, each pose as a dot with its view wedge.
cv::Mat DrawMapPanel(const TriptychInput& in, int size) {
  cv::Mat img(size, size, CV_8UC3, cv::Scalar(245, 245, 245));
  const Eigen::Vector2d t = in.truth.cam_in_world.head<2>();
  const Eigen::Vector2d s = in.sensor.cam_in_world.head<2>();
  const Eigen::Vector2d e = in.estimate.cam_in_world.head<2>();
  // The map also takes in a point 30 m ahead of the true camera, so the façades it sees are on
  // it even across a square; at least 100 m across, and 20 m margin round the poses.
  const Eigen::Vector3d truth_axis = in.truth.world_from_cam.col(2);
  Eigen::Vector2d ahead(truth_axis.x(), truth_axis.y());
  ahead = ahead.norm() > 1e-6 ? Eigen::Vector2d(t + 30.0 * ahead.normalized()) : t;
  const Eigen::Vector2d lo = t.cwiseMin(s).cwiseMin(e).cwiseMin(ahead);
  const Eigen::Vector2d hi = t.cwiseMax(s).cwiseMax(e).cwiseMax(ahead);
  const Eigen::Vector2d centre = 0.5 * (lo + hi);
  const double extent = std::max(100.0, (hi - lo).maxCoeff() + 40.0);
  const double scale = size / extent;  // pixels per metre
  auto to_px = [&](const Eigen::Vector2d& p) {
    return cv::Point(static_cast<int>(std::lround((p.x() - centre.x()) * scale + size / 2.0)),
                     static_cast<int>(std::lround(size / 2.0 - (p.y() - centre.y()) * scale)));
  };
  if (in.geometry) {
    for (const ExtrudedBuilding& b : in.geometry->model().buildings) {
      std::vector<std::vector<cv::Point>> polys;
      for (const auto& ring : b.rings) {
        std::vector<cv::Point> poly;
        for (const Eigen::Vector2d& p : ring) poly.push_back(to_px(p));
        polys.push_back(std::move(poly));
      }
      if (polys.empty()) continue;
      cv::fillPoly(img, polys, cv::Scalar(200, 200, 200), cv::LINE_AA);
      cv::polylines(img, polys, true, cv::Scalar(110, 110, 110), 1, cv::LINE_AA);
    }
  }
  const double half_fov = std::atan2(0.5 * in.camera.width, in.camera.fx);
  auto pose = [&](const CameraPose& p, const cv::Scalar& colour) {
    const Eigen::Vector3d axis = p.world_from_cam.col(2);
    const double yaw = std::atan2(axis.y(), axis.x());  // counter-clockwise from east
    const cv::Point c = to_px(p.cam_in_world.head<2>());
    constexpr double kWedgeM = 18.0;
    for (double d : {-half_fov, half_fov}) {
      const Eigen::Vector2d tip = p.cam_in_world.head<2>() +
                                  kWedgeM * Eigen::Vector2d(std::cos(yaw + d), std::sin(yaw + d));
      cv::line(img, c, to_px(tip), colour, 2, cv::LINE_AA);
    }
    cv::circle(img, c, 5, colour, cv::FILLED, cv::LINE_AA);
  };
  pose(in.sensor, kSensorColour);
  pose(in.estimate, kEstimateColour);
  pose(in.truth, kTruthColour);
  // Scale bar and legend.
  const int bar = static_cast<int>(std::lround(10.0 * scale));
  cv::line(img, {12, size - 14}, {12 + bar, size - 14}, kBlack, 2);
  Text(&img, "10 m", {16 + bar, size - 10}, 0.42);
  Text(&img, "N up", {size - 46, 18}, 0.42);
  cv::rectangle(img, {4, 4}, {96, 62}, kWhite, cv::FILLED);
  int y = 18;
  for (const auto& [label, colour] :
       {std::pair{"truth", kTruthColour}, std::pair{"sensor", kSensorColour},
        std::pair{"estimate", kEstimateColour}}) {
    cv::circle(img, {16, y - 4}, 5, colour, cv::FILLED, cv::LINE_AA);
    Text(&img, label, {26, y});
    y += 18;
  }
  return img;
}

}  // namespace

cv::Mat DrawRankedErrorPlot(const ErrorList& sensor, const ErrorList& estimate) {
  constexpr int kPanelW = 640, kPanelH = 440;
  cv::Mat img(kPanelH, 2 * kPanelW, CV_8UC3, kWhite);
  const TableThresholds t;
  DrawRankedPanel(&img, {0, 0, kPanelW, kPanelH}, "position error", "m", sensor.position_m,
                  estimate.position_m, t.position_m);
  DrawRankedPanel(&img, {kPanelW, 0, kPanelW, kPanelH}, "rotation error", "deg",
                  sensor.rotation_deg, estimate.rotation_deg, t.rotation_deg);
  return img;
}

StatusOr<cv::Mat> DrawTriptych(const TriptychInput& in) {
  if (in.photo.empty() || in.photo.type() != CV_8UC3) {
    return InvalidArgumentError("triptych needs an 8-bit BGR photo");
  }
  if (in.geometry == nullptr) return InvalidArgumentError("triptych needs the model geometry");
  constexpr int kHeight = 420;
  cv::Mat with_sensor = in.photo.clone(), with_estimate = in.photo.clone();
  Status s = DrawModelOutline(*in.geometry, in.sensor, in.camera, kSensorColour, &with_sensor);
  if (!s.ok()) return s;
  s = DrawModelOutline(*in.geometry, in.estimate, in.camera, kEstimateColour, &with_estimate);
  if (!s.ok()) return s;
  const cv::Mat a = WithTitle(FitToHeight(with_sensor, kHeight), in.sensor_label, kSensorColour);
  const cv::Mat b =
      WithTitle(FitToHeight(with_estimate, kHeight), in.estimate_label, kEstimateColour);
  const cv::Mat c = WithTitle(DrawMapPanel(in, kHeight), "map (truth green)", kTruthColour);
  constexpr int kGap = 8, kHeader = 48;
  cv::Mat out(a.rows + kHeader, a.cols + b.cols + c.cols + 2 * kGap, CV_8UC3, kWhite);
  a.copyTo(out(cv::Rect(0, kHeader, a.cols, a.rows)));
  b.copyTo(out(cv::Rect(a.cols + kGap, kHeader, b.cols, b.rows)));
  c.copyTo(out(cv::Rect(a.cols + b.cols + 2 * kGap, kHeader, c.cols, c.rows)));
  Text(&out, FitText(Ascii(in.title), out.cols - 16, 0.6), {8, 20}, 0.6, kBlack, 1);
  Text(&out, FitText(Ascii(in.subtitle), out.cols - 16, 0.45), {8, 40}, 0.45,
       cv::Scalar(70, 70, 70));
  return out;
}

}  // namespace citypose::eval
