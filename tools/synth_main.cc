// citypose-synth: synthetic test scenes with exact ground truth (DESIGN.md §4) from an OSM map.
//
//   citypose-synth --map FILE --count N --seed S --out DIR [--textures DIR] [--overlay]
//                  [--contact-sheet FILE.jpg]
//
// For each scene: NAME.jpg (the photo), NAME.json (the LocalizeRequest without image, with a
// noisy sensor pose; the truth; the map's file name) and NAME_label.png (class ids). --overlay
// also writes NAME_overlay.jpg with the truth model outline drawn into the photo, and
// --contact-sheet puts the first 12 overlays on one page. Scene i depends only on (map, seed, i,
// options), so a run of 100 scenes starts with the same 10 as a run of 10.

#include <boost/program_options.hpp>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "core/base/allocator.h"
#include "core/base/command_line.h"
#include "core/geo/rotation.h"
#include "core/synth/camera_sampler.h"
#include "core/synth/osm_scene_loader.h"
#include "core/synth/random.h"
#include "core/synth/scene_geometry.h"
#include "core/synth/scene_renderer.h"
#include "core/synth/texture_library.h"

namespace po = boost::program_options;
using nlohmann::json;

namespace citypose {
namespace {

// CPU time of this thread: on a shared machine wall time measures the neighbours too.
double ThreadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

// "0.3", not "0.29999999999999999", in --help.
std::string Fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%g", v);
  return buf;
}

json Orientation(const HeadingPitchRoll& hpr) {
  return {{"headingDeg", hpr.heading_deg}, {"pitchDeg", hpr.pitch_deg}, {"rollDeg", hpr.roll_deg}};
}

json SceneJson(const SampledView& v, const LocalEnuFrame& frame, const SensorNoiseOptions& noise,
               const std::string& map_name, const std::string& name, uint64_t seed, int index) {
  const Wgs84Point truth =
      frame.Wgs84FromEnu({v.truth.cam_in_world.x(), v.truth.cam_in_world.y(), 0});
  const Wgs84Point sensor = frame.Wgs84FromEnu({v.sensor_position.x(), v.sensor_position.y(), 0});
  json j;
  j["request"] = {
      {"intrinsics",
       {{"fx", v.camera.fx}, {"fy", v.camera.fy}, {"cx", v.camera.cx}, {"cy", v.camera.cy}}},
      {"sensor",
       {{"latitude", sensor.lat},
        {"longitude", sensor.lon},
        {"heightAboveGroundM", v.sensor_position.z()},
        {"orientation", Orientation(v.sensor_hpr)},
        {"horizontalAccuracyM", noise.reported_horizontal_accuracy_m},
        {"headingAccuracyDeg", noise.reported_heading_accuracy_deg}}}};
  j["truth"] = {{"latitude", truth.lat},
                {"longitude", truth.lon},
                {"heightAboveGroundM", v.truth.cam_in_world.z()},
                {"orientation", Orientation(v.truth_hpr)}};
  j["map"] = map_name;
  // Not part of §4: provenance and the sensor's true errors, for whoever reads the scene.
  j["synth"] = {
      {"generator", "citypose-synth"},
      {"seed", seed},
      {"index", index},
      {"image", name + ".jpg"},
      {"label", name + "_label.png"},
      {"width", v.camera.width},
      {"height", v.camera.height},
      {"sensorPositionErrorM", v.sensor_position_error_m},
      {"sensorRotationErrorDeg", v.sensor_rotation_error_deg},
      {"facadeFraction", v.facade_fraction},
      {"visibleCorners", v.visible_corners},
      {"enuOrigin", {{"latitude", frame.origin().lat}, {"longitude", frame.origin().lon}}},
      {"truthEnuM", {v.truth.cam_in_world.x(), v.truth.cam_in_world.y(), v.truth.cam_in_world.z()}},
      {"trees", v.objects.trees.size()},
      {"clutter", v.objects.clutter.size()}};
  return j;
}

// 4 x 3 grid of 400 x 300 cells; portrait images are letterboxed.
cv::Mat ContactSheet(const std::vector<std::pair<std::string, cv::Mat>>& images) {
  const int cw = 400, ch = 300, cols = 4, rows = 3;
  cv::Mat sheet(rows * ch, cols * cw, CV_8UC3, cv::Scalar(30, 30, 30));
  for (size_t i = 0; i < images.size() && i < 12; ++i) {
    const cv::Mat& im = images[i].second;
    const double s =
        std::min(static_cast<double>(cw - 4) / im.cols, static_cast<double>(ch - 4) / im.rows);
    cv::Mat small;
    cv::resize(im, small, cv::Size(), s, s, cv::INTER_AREA);
    const int x = static_cast<int>(i % cols) * cw + (cw - small.cols) / 2;
    const int y = static_cast<int>(i / cols) * ch + (ch - small.rows) / 2;
    small.copyTo(sheet(cv::Rect(x, y, small.cols, small.rows)));
    cv::putText(sheet, images[i].first, cv::Point(x + 4, y + 16), cv::FONT_HERSHEY_SIMPLEX, 0.45,
                cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
  }
  return sheet;
}

int Run(int argc, char** argv) {
  std::string map_path, out_dir, textures_dir, contact_sheet, prefix;
  int count = 10;
  uint64_t seed = 1;
  bool overlay = false, no_clutter = false, no_photometric = false;
  CameraSamplerOptions camera_options;
  SensorNoiseOptions noise;
  ClutterOptions clutter;
  RenderOptions render;
  po::options_description desc("citypose-synth options");
  // One statement per option: a chained add_options() call is unreadable once formatted.
  auto add = desc.add_options();
  add("help,h", "this help");
  add("map", po::value(&map_path)->required(), "OSM map file (.osm, .osm.pbf)");
  add("count", po::value(&count)->default_value(count), "number of scenes");
  add("seed", po::value(&seed)->default_value(seed), "random seed (scenes are deterministic)");
  add("out", po::value(&out_dir)->required(), "output directory (created)");
  add("textures", po::value(&textures_dir),
      "LabelMeFacade directory: photo textures from its train split (train.txt)");
  add("overlay", po::bool_switch(&overlay), "also write NAME_overlay.jpg (truth outline)");
  add("contact-sheet", po::value(&contact_sheet), "write a 4x3 grid of the first 12 overlays");
  add("prefix", po::value(&prefix)->default_value("scene"), "scene file name prefix");
  add("no-clutter", po::bool_switch(&no_clutter), "no trees, people, cars or poles");
  add("no-photometric", po::bool_switch(&no_photometric), "no exposure/blur/noise stage");
  add("position-error-mean",
      po::value(&noise.position_error_mean_m)
          ->default_value(noise.position_error_mean_m, Fmt(noise.position_error_mean_m)),
      "sensor position error, mean (m)");
  add("position-error-max",
      po::value(&noise.position_error_max_m)
          ->default_value(noise.position_error_max_m, Fmt(noise.position_error_max_m)),
      "sensor position error, max (m)");
  add("heading-error-sigma",
      po::value(&noise.heading_error_sigma_deg)
          ->default_value(noise.heading_error_sigma_deg, Fmt(noise.heading_error_sigma_deg)),
      "sensor heading error, sigma (deg)");
  add("heading-error-max",
      po::value(&noise.heading_error_max_deg)
          ->default_value(noise.heading_error_max_deg, Fmt(noise.heading_error_max_deg)),
      "sensor heading error, max (deg)");
  add("tilt-error-sigma",
      po::value(&noise.tilt_error_sigma_deg)
          ->default_value(noise.tilt_error_sigma_deg, Fmt(noise.tilt_error_sigma_deg)),
      "sensor pitch/roll error, sigma (deg)");
  add("min-facade",
      po::value(&camera_options.min_facade_fraction)
          ->default_value(camera_options.min_facade_fraction,
                          Fmt(camera_options.min_facade_fraction)),
      "minimum visible facade share of the image");
  add("min-corners",
      po::value(&camera_options.min_visible_corners)
          ->default_value(camera_options.min_visible_corners),
      "minimum visible building corners");
  add("width", po::value(&camera_options.long_side_px)->default_value(camera_options.long_side_px),
      "long image side (px)");
  add("height",
      po::value(&camera_options.short_side_px)->default_value(camera_options.short_side_px),
      "short image side (px)");
  add("portrait-probability",
      po::value(&camera_options.portrait_probability)
          ->default_value(camera_options.portrait_probability,
                          Fmt(camera_options.portrait_probability)),
      "share of portrait images");
  po::variables_map vm;
  if (auto exit_code = citypose::ParseCommandLine("citypose-synth", argc, argv, desc, &vm)) {
    return *exit_code;
  }
  if (count < 0) {
    std::cerr << "citypose-synth: --count must be >= 0\n";
    return 2;
  }
  if (no_clutter) clutter.empty_probability = 1.0;
  render.photometric.enabled = !no_photometric;
  std::string error;
  if (!camera_options.IsValid(&error) || !noise.IsValid(&error) || !clutter.IsValid(&error) ||
      !render.IsValid(&error)) {
    std::cerr << "citypose-synth: " << error << "\n";
    return 2;
  }

  const auto t0 = std::chrono::steady_clock::now();
  StatusOr<OsmScene> scene = LoadOsmScene(map_path);
  if (!scene.ok()) {
    std::cerr << "citypose-synth: " << scene.status().ToString() << "\n";
    return 1;
  }
  const LocalEnuFrame frame = scene->frame;
  const size_t buildings = scene->model.buildings.size(), streets = scene->model.streets.size();
  StatusOr<SceneGeometry> geometry = SceneGeometry::Build(std::move(scene->model));
  if (!geometry.ok()) {
    std::cerr << "citypose-synth: " << geometry.status().ToString() << "\n";
    return 1;
  }
  std::optional<TextureLibrary> textures;
  if (!textures_dir.empty()) {
    StatusOr<TextureLibrary> lib = LoadLabelMeFacadeTextures(textures_dir);
    if (!lib.ok()) {
      std::cerr << "citypose-synth: " << lib.status().ToString() << "\n";
      return 1;
    }
    textures = std::move(lib).value();
    std::fprintf(stderr,
                 "textures: %d photos -> %zu wall, %zu window, %zu ground, %zu vegetation, %zu sky "
                 "patches\n",
                 textures->images_read, textures->walls.size(), textures->windows.size(),
                 textures->grounds.size(), textures->vegetation.size(), textures->skies.size());
  }
  const double load_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::fprintf(stderr, "map %s: %zu buildings (%zu walls), %zu streets, loaded in %.1f s\n",
               map_path.c_str(), buildings, geometry->walls().size(), streets, load_s);

  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec) {
    std::cerr << "citypose-synth: cannot create " << out_dir << ": " << ec.message() << "\n";
    return 1;
  }
  const std::string map_name = std::filesystem::path(map_path).filename().string();
  std::vector<std::pair<std::string, cv::Mat>> sheet_images;
  double render_ms_total = 0, render_cpu_ms_total = 0;
  int written = 0, failed = 0;
  for (int i = 0; i < count; ++i) {
    char name_buf[64];
    std::snprintf(name_buf, sizeof(name_buf), "%s_%04d", prefix.c_str(), i);
    const std::string name = name_buf;
    const uint64_t scene_seed = synth::SubSeed(seed, static_cast<uint64_t>(i));
    const auto ts = std::chrono::steady_clock::now();
    StatusOr<SampledView> view = SampleView(*geometry, camera_options, noise, clutter, scene_seed);
    if (!view.ok()) {
      std::fprintf(stderr, "\n%s: %s\n", name.c_str(), view.status().ToString().c_str());
      ++failed;
      continue;
    }
    const auto tr = std::chrono::steady_clock::now();
    const double cpu0 = ThreadCpuMs();
    StatusOr<RenderedScene> r =
        RenderScene(*geometry, view->objects, view->truth, view->camera, render,
                    textures ? &*textures : nullptr, synth::SubSeed(scene_seed, 1));
    const auto te = std::chrono::steady_clock::now();
    const double render_cpu_ms = ThreadCpuMs() - cpu0;
    if (!r.ok()) {
      std::fprintf(stderr, "\n%s: %s\n", name.c_str(), r.status().ToString().c_str());
      ++failed;
      continue;
    }
    const double render_ms = std::chrono::duration<double, std::milli>(te - tr).count();
    const double sample_ms = std::chrono::duration<double, std::milli>(tr - ts).count();
    render_ms_total += render_ms;
    render_cpu_ms_total += render_cpu_ms;
    const std::filesystem::path base = std::filesystem::path(out_dir) / name;
    bool ok =
        cv::imwrite(base.string() + ".jpg", r->photo, {cv::IMWRITE_JPEG_QUALITY, r->jpeg_quality});
    ok = ok && cv::imwrite(base.string() + "_label.png", r->label);
    {
      std::ofstream js(base.string() + ".json");
      js << SceneJson(*view, frame, noise, map_name, name, seed, i).dump(2) << "\n";
      ok = ok && static_cast<bool>(js);
    }
    if (overlay || (!contact_sheet.empty() && sheet_images.size() < 12)) {
      cv::Mat over = r->photo.clone();
      const Status s =
          DrawModelOutline(*geometry, view->truth, view->camera, cv::Scalar(0, 255, 0), &over);
      if (!s.ok()) std::fprintf(stderr, "\n%s: overlay: %s\n", name.c_str(), s.ToString().c_str());
      if (overlay)
        ok =
            ok && cv::imwrite(base.string() + "_overlay.jpg", over, {cv::IMWRITE_JPEG_QUALITY, 90});
      if (sheet_images.size() < 12) sheet_images.push_back({name, over});
    }
    if (!ok) {
      std::fprintf(stderr, "\n%s: cannot write files under %s\n", name.c_str(), out_dir.c_str());
      return 1;
    }
    ++written;
    std::fprintf(stderr,
                 "\r[%d/%d] %s  %dx%d  render %.0f ms (cpu %.0f)  sampling %.0f ms (%d tries)   ",
                 i + 1, count, name.c_str(), view->camera.width, view->camera.height, render_ms,
                 render_cpu_ms, sample_ms, view->attempts);
    std::fflush(stderr);
  }
  std::fprintf(stderr,
               "\n%d scenes written to %s (%d failed), mean render %.0f ms wall, %.0f ms cpu\n",
               written, out_dir.c_str(), failed, written > 0 ? render_ms_total / written : 0.0,
               written > 0 ? render_cpu_ms_total / written : 0.0);
  if (!contact_sheet.empty() && !sheet_images.empty()) {
    if (!cv::imwrite(contact_sheet, ContactSheet(sheet_images), {cv::IMWRITE_JPEG_QUALITY, 90})) {
      std::cerr << "citypose-synth: cannot write " << contact_sheet << "\n";
      return 1;
    }
    std::fprintf(stderr, "contact sheet: %s\n", contact_sheet.c_str());
  }
  return failed > 0 && written == 0 ? 1 : 0;
}

}  // namespace
}  // namespace citypose

int main(int argc, char** argv) {
  citypose::KeepLargeBuffersInHeap();
  return citypose::Run(argc, argv);
}
