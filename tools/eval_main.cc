// citypose-eval: the estimator's accuracy on a directory of scenes (DESIGN.md §4), in the paper's
// terms (Arth et al., CVPR 2015, §4): share of scenes with rotation error under 1/2/3 degrees and
// position error under 1/2/4 m, side by side with the sensor pose it started from and with the
// paper's own figures.
//
//   citypose-eval --map FILE --scenes DIR [--out DIR] [--limit N] [--worst K] [--threads N]
//                 [--facade none|labels|patch|cnn] [--segmenter-model FILE]
//
// Every scene goes through Localize() in-process, the entry point the server's workers call, so
// what is measured here is what the service answers. Bad scenes (missing files, broken JSON, no
// map coverage) are reported one by one and left out of the table; the run goes on. Writes to
// --out: eval.csv (one row per scene), ranked_errors.png (the paper's Fig. 6) and
// worst_NN_NAME.png (Fig. 7-style triptychs of the K worst scenes).
//
// --facade says where the translation stage's p(façade) comes from: "none" (no classifier, as a
// server started without one: the sensor position is kept) or "labels" (each scene's
// NAME_label.png, an oracle segmenter: the translation stage's accuracy without segmentation
// errors) or "patch" / "cnn" (the repository's patch classifier, models/patch_segmenter.yml.gz,
// or its CNN segmenter, models/cnn_segmenter.onnx, unless --segmenter-model says otherwise; run
// inside Localize as a configured server would).

#include <algorithm>
#include <atomic>
#include <boost/program_options.hpp>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "core/base/allocator.h"
#include "core/base/command_line.h"
#include "core/estimate/localizer.h"
#include "core/estimate/segmenter_probability.h"
#include "core/estimate/translation.h"
#include "core/geo/rotation.h"
#include "core/map/city_map.h"
#include "core/map/in_memory_tile_source.h"
#include "core/map/map_pack.h"
#include "core/synth/osm_scene_loader.h"
#include "core/synth/scene_geometry.h"
#include "core/vision/cnn_segmenter.h"
#include "core/vision/patch_classifier_segmenter.h"
#include "proto/map_file.h"
#include "tools/eval/eval_metrics.h"
#include "tools/eval/eval_plots.h"
#include "tools/eval/scene_loader.h"

namespace citypose {
namespace {

namespace fs = std::filesystem;
namespace po = boost::program_options;
using eval::ErrorList;

struct EvalOptions {
  std::string map_path;
  std::string scenes_dir;
  std::string out_dir;          // empty: print only
  int limit = 0;                // 0: all scenes
  int worst = 6;                // triptychs written
  int threads = 1;              // > 1 runs scenes concurrently (timings then include contention)
  std::string facade = "none";  // "none", "labels", "patch" or "cnn", see the file comment
  std::string segmenter_model;  // --facade patch / cnn; empty: the repository's model

  bool IsValid(std::string* error) const {
    if (map_path.empty() || scenes_dir.empty()) {
      *error = "--map and --scenes are required";
      return false;
    }
    if (limit < 0 || worst < 0) {
      *error = "--limit and --worst must be >= 0";
      return false;
    }
    if (facade != "none" && facade != "labels" && facade != "patch" && facade != "cnn") {
      *error = "--facade must be none, labels, patch or cnn";
      return false;
    }
    if (threads < 1 || threads > 64) {
      *error = "--threads must be in [1, 64]";
      return false;
    }
    return true;
  }
};

// What one scene gave. Images are not kept: the worst scenes are reloaded for their triptychs,
// so memory stays flat however many scenes there are.
struct SceneOutcome {
  std::string name;
  bool evaluated = false;      // loaded, covered by the map, and run through Localize
  std::string status;          // LOCALIZED / ORIENTATION_ONLY / SENSOR_ONLY / ERROR / BAD_SCENE
  bool across_facade = false;  // LOCALIZED across one façade only (PositionCorrection)
  std::string message;         // the estimator's message or the scene's error
  std::string map_name;
  int width = 0;
  int height = 0;
  double sensor_rotation_deg = 0.0;
  double sensor_position_m = 0.0;
  Eigen::Vector2d sensor_error_enu = Eigen::Vector2d::Zero();  // sensor - truth, metres
  double rotation_deg = 0.0;
  double vertical_deg = 0.0;  // the rotation error's tilt part and heading part
  double heading_deg = 0.0;
  double position_m = 0.0;
  double confidence = 0.0;
  double log_likelihood = 0.0;
  double localize_ms = 0.0;
  // The translation's most likely position's error, also when it was unsure (-1: none), and
  // the estimator's counters (what its confidence is made of, among others): what a better
  // confidence gate is fitted on.
  double most_likely_position_m = -1.0;
  Eigen::Vector2d most_likely_error_enu = Eigen::Vector2d::Zero();  // estimate - truth, metres
  // The answer's error (estimate - truth, east/north metres) and the covariance it reported.
  Eigen::Vector2d error_enu = Eigen::Vector2d::Zero();
  std::optional<Eigen::Matrix2d> covariance;  // none for ERROR scenes
  std::map<std::string, double> counters;
  std::vector<std::pair<std::string, double>> timings_ms;
  LatLon position;  // the estimate
  double height_above_ground_m = kDefaultCameraHeightM;
  Eigen::Matrix3d world_from_cam = Eigen::Matrix3d::Identity();
};

bool LooksLikeMapPack(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char magic[5] = {};
  in.read(magic, sizeof(magic));
  return in.gcount() == 5 && std::string_view(magic, 5) == "CPMAP";
}

// A map pack (citypose-mapbuild) is read tile by tile; any other map file is imported whole into
// memory, as the server does for the same file.
StatusOr<CityMap> LoadMap(const std::string& path) {
  std::shared_ptr<const TileSource> source;
  if (LooksLikeMapPack(path)) {
    StatusOr<std::shared_ptr<MapPackReader>> pack = MapPackReader::Open(path);
    if (!pack.ok()) return pack.status();
    source = *pack;
  } else {
    StatusOr<ImportResult> imported = ImportMapFile(path, ImportOptions{});
    if (!imported.ok()) return imported.status();
    StatusOr<std::shared_ptr<InMemoryTileSource>> mem =
        InMemoryTileSource::Create(std::move(imported->buildings));
    if (!mem.ok()) return mem.status();
    source = *mem;
  }
  return CityMap::Create(std::move(source));
}

SceneOutcome EvaluateScene(const std::string& dir, const std::string& name, const CityMap& map,
                           const LocalizerOptions& base_options, bool facade_from_labels) {
  SceneOutcome out;
  out.name = name;
  out.status = "BAD_SCENE";
  StatusOr<eval::EvalScene> scene = eval::LoadScene(dir, name);
  if (!scene.ok()) {
    out.message = scene.status().ToString();
    return out;
  }
  out.map_name = scene->map_name;
  out.width = scene->camera.width;
  out.height = scene->camera.height;
  // A scene the map does not cover is the scene's problem (made from another map), not an
  // estimator failure: it is reported and left out of the table.
  if (Status s = map.CheckCoverage(scene->sensor.position); !s.ok()) {
    out.message = "map does not cover the scene: " + s.ToString();
    return out;
  }
  out.sensor_rotation_deg =
      eval::RotationErrorDeg(scene->sensor.world_from_cam, scene->truth.world_from_cam);
  out.sensor_position_m = eval::PositionErrorM(scene->sensor.position, scene->truth.position);
  out.sensor_error_enu = eval::PositionErrorEnu(scene->sensor.position, scene->truth.position);

  LocalizerOptions localizer = base_options;
  std::string note;
  if (facade_from_labels) {
    const cv::Mat label =
        scene->label_path.empty() ? cv::Mat() : cv::imread(scene->label_path, cv::IMREAD_UNCHANGED);
    if (label.type() == CV_8UC1 && label.size() == scene->image.size()) {
      const FacadeProbabilityMap probability = FacadeProbabilityFromLabels(label);
      localizer.facade_probability = [probability](const cv::Mat&) {
        return StatusOr<FacadeProbabilityMap>(probability);
      };
    } else {
      note = " [--facade labels: no usable NAME_label.png]";
    }
  }
  LocalizeQuery query;
  query.image = scene->image;
  query.camera = scene->camera;
  query.sensor = scene->sensor;
  query.mode = scene->mode;
  const auto t0 = std::chrono::steady_clock::now();
  StatusOr<LocalizeResult> result = Localize(query, map, localizer);
  out.localize_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  if (!result.ok() && result.status().code() == StatusCode::kFailedPrecondition) {
    out.message = "map does not cover the scene: " + result.status().ToString();
    return out;
  }
  out.evaluated = true;
  if (!result.ok()) {
    // The server would answer with an error; the client keeps its sensor pose, so the
    // estimate's row counts the sensor's errors for this scene.
    out.status = "ERROR";
    out.message = result.status().ToString();
    out.position = scene->sensor.position;
    out.height_above_ground_m = scene->sensor.height_above_ground_m;
    out.world_from_cam = scene->sensor.world_from_cam;
  } else {
    out.status = LocalizeStatusName(result->status);
    out.across_facade = result->position_correction == PositionCorrection::kAcrossFacade;
    out.message = result->message + note;
    out.position = result->position;
    out.height_above_ground_m = result->height_above_ground_m;
    out.world_from_cam = result->world_from_cam;
    out.confidence = result->confidence;
    out.log_likelihood = result->log_likelihood;
    out.timings_ms = result->timings_ms;
    if (result->most_likely.has_value()) {
      out.most_likely_position_m =
          eval::PositionErrorM(result->most_likely->position, scene->truth.position);
      out.most_likely_error_enu =
          eval::PositionErrorEnu(result->most_likely->position, scene->truth.position);
    }
    out.covariance = result->position_covariance;
    out.counters = result->counters;
  }
  out.rotation_deg = eval::RotationErrorDeg(out.world_from_cam, scene->truth.world_from_cam);
  out.vertical_deg = eval::VerticalErrorDeg(out.world_from_cam, scene->truth.world_from_cam);
  out.heading_deg = eval::HeadingErrorDeg(out.world_from_cam, scene->truth.world_from_cam);
  out.position_m = eval::PositionErrorM(out.position, scene->truth.position);
  out.error_enu = eval::PositionErrorEnu(out.position, scene->truth.position);
  return out;
}

std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) {
    q += c;
    if (c == '"') q += '"';
  }
  return q + "\"";
}

std::string Num(double v, const char* format = "%.4f") {
  char buf[64];
  std::snprintf(buf, sizeof(buf), format, v);
  return buf;
}

bool WriteCsv(const std::string& path, const std::vector<SceneOutcome>& outcomes,
              const std::vector<std::string>& stages) {
  std::ofstream csv(path);
  csv << "scene,status,sensor_rotation_error_deg,sensor_position_error_m,rotation_error_deg,"
         "position_error_m,confidence,log_likelihood,localize_ms,width,height,"
         "most_likely_position_error_m,vertical_error_deg,heading_error_deg,"
         "most_likely_error_east_m,most_likely_error_north_m,error_east_m,error_north_m,"
         "covariance_ee,covariance_en,covariance_nn,sensor_error_east_m,sensor_error_north_m";
  for (const std::string& s : stages) csv << "," << CsvField("ms_" + s);
  // One column per counter any scene reported (empty where a scene did not).
  std::set<std::string> counters;
  for (const SceneOutcome& o : outcomes) {
    for (const auto& [name, value] : o.counters) counters.insert(name);
  }
  for (const std::string& c : counters) csv << "," << CsvField(c);
  csv << ",message\n";
  for (const SceneOutcome& o : outcomes) {
    csv << CsvField(o.name) << "," << o.status;
    if (o.evaluated) {
      csv << "," << Num(o.sensor_rotation_deg) << "," << Num(o.sensor_position_m) << ","
          << Num(o.rotation_deg) << "," << Num(o.position_m) << "," << Num(o.confidence) << ","
          << Num(o.log_likelihood, "%.3f") << "," << Num(o.localize_ms, "%.2f") << "," << o.width
          << "," << o.height << "," << Num(o.most_likely_position_m) << "," << Num(o.vertical_deg)
          << "," << Num(o.heading_deg) << ",";
      // Empty, not zeros, where there is nothing: no most likely pose, no covariance.
      if (o.most_likely_position_m >= 0.0) {
        csv << Num(o.most_likely_error_enu.x()) << "," << Num(o.most_likely_error_enu.y());
      } else {
        csv << ",";
      }
      csv << "," << Num(o.error_enu.x()) << "," << Num(o.error_enu.y()) << ",";
      if (o.covariance.has_value()) {
        csv << Num((*o.covariance)(0, 0), "%.6g") << "," << Num((*o.covariance)(0, 1), "%.6g")
            << "," << Num((*o.covariance)(1, 1), "%.6g");
      } else {
        csv << ",,";
      }
      csv << "," << Num(o.sensor_error_enu.x()) << "," << Num(o.sensor_error_enu.y());
    } else {
      csv << ",,,,,,,,,,,,,,,,,,,,,";
    }
    for (const std::string& s : stages) {
      csv << ",";
      for (const auto& [stage, ms] : o.timings_ms) {
        if (stage == s) {
          csv << Num(ms, "%.2f");
          break;
        }
      }
    }
    for (const std::string& c : counters) {
      csv << ",";
      if (const auto it = o.counters.find(c); it != o.counters.end()) csv << Num(it->second);
    }
    csv << "," << CsvField(o.message) << "\n";
  }
  return static_cast<bool>(csv);
}

// How far a scene is beyond the paper's widest thresholds (4 m, 3 degrees): the ranking of the
// worst cases weighs a position miss and a rotation miss alike.
double Badness(const SceneOutcome& o) { return std::max(o.position_m / 4.0, o.rotation_deg / 3.0); }

Status WriteTriptych(const EvalOptions& opt, const CityMap& map, const SceneOutcome& o,
                     const std::string& path) {
  StatusOr<eval::EvalScene> scene = eval::LoadScene(opt.scenes_dir, o.name);
  if (!scene.ok()) return scene.status();
  // The model in an ENU frame at the truth; the outline is drawn up to 400 m away.
  StatusOr<std::vector<Building>> buildings = map.BuildingsWithin(scene->truth.position, 450.0);
  if (!buildings.ok()) return buildings.status();
  const LocalEnuFrame frame(scene->truth.position);
  StatusOr<SceneGeometry> geometry =
      SceneGeometry::Build(SceneModelFromBuildings(frame, *buildings));
  if (!geometry.ok()) return geometry.status();
  auto pose = [&](const LatLon& p, double h, const Eigen::Matrix3d& r) {
    CameraPose c;
    c.world_from_cam = r;
    c.cam_in_world = frame.EnuFromWgs84(p);
    c.cam_in_world.z() = h;  // ground is z = 0; earth curvature over metres is negligible
    return c;
  };
  eval::TriptychInput in;
  in.photo = scene->image;
  in.camera = scene->camera;
  in.geometry = &*geometry;
  in.truth =
      pose(scene->truth.position, scene->truth.height_above_ground_m, scene->truth.world_from_cam);
  in.sensor = pose(scene->sensor.position, scene->sensor.height_above_ground_m,
                   scene->sensor.world_from_cam);
  in.estimate = pose(o.position, o.height_above_ground_m, o.world_from_cam);
  in.title = o.name + "   " + o.status + "   confidence " + Num(o.confidence, "%.2f");
  in.subtitle = o.message;
  in.sensor_label = "sensor: " + Num(o.sensor_rotation_deg, "%.2f") + " deg, " +
                    Num(o.sensor_position_m, "%.2f") + " m";
  in.estimate_label =
      "estimate: " + Num(o.rotation_deg, "%.2f") + " deg, " + Num(o.position_m, "%.2f") + " m";
  StatusOr<cv::Mat> img = eval::DrawTriptych(in);
  if (!img.ok()) return img.status();
  if (!cv::imwrite(path, *img)) return InternalError("cannot write " + path);
  return Status::Ok();
}

int Run(int argc, char** argv) {
  EvalOptions opt;
  po::options_description desc("citypose-eval options");
  auto add = desc.add_options();
  add("help,h", "this help");
  add("map", po::value(&opt.map_path), "map: .osm/.osm.pbf/.geojson or a citypose map pack");
  add("scenes", po::value(&opt.scenes_dir), "directory of scenes (NAME.json + NAME.jpg|png)");
  add("out", po::value(&opt.out_dir), "output directory for eval.csv and the plots (created)");
  add("limit", po::value(&opt.limit)->default_value(opt.limit), "evaluate the first N (0: all)");
  add("worst", po::value(&opt.worst)->default_value(opt.worst), "triptychs of the K worst scenes");
  add("threads", po::value(&opt.threads)->default_value(opt.threads),
      "scenes run concurrently (timings are per call, so > 1 inflates them)");
  add("facade", po::value(&opt.facade)->default_value(opt.facade),
      "p(facade) for the translation stage: none (sensor position kept) or labels "
      "(NAME_label.png as an oracle segmenter) or patch (the patch classifier) or cnn (the CNN "
      "segmenter)");
  add("segmenter-model", po::value(&opt.segmenter_model),
      "segmenter model, .onnx for the CNN (default: the repository's "
      "models/patch_segmenter.yml.gz or models/cnn_segmenter.onnx)");
  po::variables_map vm;
  if (auto exit_code = citypose::ParseCommandLine("citypose-eval", argc, argv, desc, &vm)) {
    return *exit_code;
  }
  std::string error;
  if (!opt.IsValid(&error)) {
    std::cerr << "citypose-eval: " << error << "\n" << desc << "\n";
    return 2;
  }
  StatusOr<std::vector<std::string>> names = eval::ListScenes(opt.scenes_dir);
  if (!names.ok()) {
    std::cerr << "citypose-eval: " << names.status().ToString() << "\n";
    return 2;
  }
  if (opt.limit > 0 && names->size() > static_cast<size_t>(opt.limit)) {
    names->resize(static_cast<size_t>(opt.limit));
  }
  if (!opt.out_dir.empty()) {
    std::error_code ec;
    fs::create_directories(opt.out_dir, ec);
    if (ec) {
      std::cerr << "citypose-eval: cannot create " << opt.out_dir << ": " << ec.message() << "\n";
      return 2;
    }
  }
  const auto t_load = std::chrono::steady_clock::now();
  StatusOr<CityMap> map = LoadMap(opt.map_path);
  if (!map.ok()) {
    std::cerr << "citypose-eval: cannot load map " << opt.map_path << ": "
              << map.status().ToString() << "\n";
    return 1;
  }
  std::fprintf(stderr, "map %s: %zu buildings, loaded in %.1f s; %zu scenes in %s\n",
               opt.map_path.c_str(), map->summary().num_buildings,
               std::chrono::duration<double>(std::chrono::steady_clock::now() - t_load).count(),
               names->size(), opt.scenes_dir.c_str());

  LocalizerOptions localizer;
  if (opt.facade == "patch" || opt.facade == "cnn") {
    const char* shipped =
        opt.facade == "patch" ? kDefaultPatchModelRelativePath : kDefaultCnnModelRelativePath;
    StatusOr<std::shared_ptr<const Segmenter>> segmenter = CreateSegmenterForTranslation(
        opt.segmenter_model.empty() ? std::string(CITYPOSE_SOURCE_DIR) + "/" + shipped
                                    : opt.segmenter_model);
    if (!segmenter.ok()) {
      std::cerr << "citypose-eval: " << segmenter.status().ToString() << "\n";
      return 1;
    }
    // The model file decides the backend (CreateSegmenterForTranslation): one that is not the
    // --facade asked for would be run, and labelled, as the wrong one.
    if ((*segmenter)->name() != opt.facade) {
      std::cerr << "citypose-eval: --facade " << opt.facade << " but " << opt.segmenter_model
                << " is a " << (*segmenter)->name() << " model\n";
      return 2;
    }
    UseSegmenter(std::move(segmenter).value(), &localizer);
  }
  std::vector<SceneOutcome> outcomes(names->size());
  std::atomic<size_t> next{0};
  std::mutex print_mutex;
  size_t done = 0;
  auto worker = [&] {
    for (size_t i = next++; i < names->size(); i = next++) {
      outcomes[i] =
          EvaluateScene(opt.scenes_dir, (*names)[i], *map, localizer, opt.facade == "labels");
      const SceneOutcome& o = outcomes[i];
      std::lock_guard<std::mutex> lock(print_mutex);
      ++done;
      if (o.evaluated) {
        std::fprintf(stderr,
                     "[%3zu/%zu] %-16s %-16s rot %6.2f -> %6.2f deg  pos %6.2f -> %6.2f m  "
                     "conf %.2f  %6.0f ms\n",
                     done, names->size(), o.name.c_str(), o.status.c_str(), o.sensor_rotation_deg,
                     o.rotation_deg, o.sensor_position_m, o.position_m, o.confidence,
                     o.localize_ms);
      } else {
        std::fprintf(stderr, "[%3zu/%zu] %-16s BAD SCENE: %s\n", done, names->size(),
                     o.name.c_str(), o.message.c_str());
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < opt.threads; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();

  ErrorList sensor, estimate;
  eval::TimingCollector timings;
  eval::TimingCollector totals;
  size_t bad = 0, errors = 0, other_map = 0;
  std::map<std::string, size_t> statuses;
  const std::string map_file = fs::path(opt.map_path).filename().string();
  for (const SceneOutcome& o : outcomes) {
    if (!o.evaluated) {
      ++bad;
      continue;
    }
    sensor.rotation_deg.push_back(o.sensor_rotation_deg);
    sensor.position_m.push_back(o.sensor_position_m);
    estimate.rotation_deg.push_back(o.rotation_deg);
    estimate.position_m.push_back(o.position_m);
    timings.Add(o.timings_ms);
    totals.Add({{"Localize() total", o.localize_ms}});
    ++statuses[o.status];
    errors += o.status == "ERROR";
    if (!o.map_name.empty() && o.map_name != map_file) ++other_map;
  }
  const size_t evaluated = sensor.rotation_deg.size();
  std::printf("\ncitypose-eval: %zu scenes, %zu evaluated, %zu bad (left out); p(facade): %s\n",
              names->size(), evaluated, bad,
              opt.facade == "labels"  ? "label images (oracle)"
              : opt.facade == "patch" ? "patch classifier"
              : opt.facade == "cnn"   ? "CNN segmenter"
                                      : "none (no classifier)");
  if (other_map > 0) {
    std::printf("note: %zu scenes name another map file than %s (fine for a pack built from it)\n",
                other_map, map_file.c_str());
  }
  if (evaluated == 0) {
    std::printf("no scene could be evaluated\n");
    return 1;
  }
  const eval::TableThresholds thresholds;
  std::printf("\n%s", eval::FormatAccuracyTable(
                          {{"sensor", eval::ComputeAccuracyRow(sensor, thresholds), true},
                           {"estimate", eval::ComputeAccuracyRow(estimate, thresholds), true},
                           {"paper", eval::PaperRow(), false}},
                          thresholds)
                          .c_str());
  const eval::WorseThanSensor worse = eval::ComputeWorseThanSensor(sensor, estimate);
  std::printf("%-22s%12s%12s%12s\n", "worse than sensor", "-",
              Num(100.0 * worse.either_share, "%.1f %%").c_str(), "-");
  std::printf("  (rotation worse %.1f %%, position worse %.1f %%)\n", 100.0 * worse.rotation_share,
              100.0 * worse.position_share);
  // The error ellipses the answers reported (quality.errorEllipse), against their errors.
  {
    std::vector<double> localized, right;
    std::vector<double> reported, actual;
    for (const SceneOutcome& o : outcomes) {
      // The ellipses calibrated on answers the photo pins in both directions; one corrected
      // across a façade reports the fix's sigma along it.
      if (!o.evaluated || o.status != "LOCALIZED" || o.across_facade) continue;
      if (!o.covariance.has_value()) continue;
      const double d2 = MahalanobisSquared(o.error_enu, *o.covariance);
      localized.push_back(d2);
      if (o.position_m < 2.0) right.push_back(d2);
      reported.push_back(EllipseFromCovariance(*o.covariance).semi_major_m);
      actual.push_back(o.position_m);
    }
    if (!localized.empty()) {
      const std::array<double, 3> gauss = eval::GaussianEllipseShares();
      std::printf(
          "\nerror ellipses of the LOCALIZED answers (corrected fully) | within 1 / 2 / 3 sigma\n");
      const auto row = [](const char* what, const eval::EllipseCoverage& c) {
        std::printf("  %-36s | %5.1f / %5.1f / %5.1f %%  (%zu)\n", what, 100.0 * c.share[0],
                    100.0 * c.share[1], 100.0 * c.share[2], c.count);
      };
      row("all", eval::ComputeEllipseCoverage(localized));
      row("the answers within 2 m", eval::ComputeEllipseCoverage(right));
      std::printf("  %-36s | %5.1f / %5.1f / %5.1f %%\n", "a right ellipse", 100.0 * gauss[0],
                  100.0 * gauss[1], 100.0 * gauss[2]);
      std::printf("  reported horizontal accuracy median %.2f m; error median %.2f m\n",
                  eval::Median(reported), eval::Median(actual));
    }
  }
  std::printf("\nstatus:");
  for (const auto& [status, n] : statuses) std::printf("  %s %zu", status.c_str(), n);
  const auto across = std::count_if(outcomes.begin(), outcomes.end(),
                                    [](const SceneOutcome& o) { return o.across_facade; });
  if (across > 0) std::printf("  (LOCALIZED across one façade only: %td)", across);
  std::printf("%s\n", errors > 0 ? "  (ERROR scenes count with the sensor pose)" : "");
  std::vector<eval::TimingCollector::StageSummary> stage_rows = timings.Summaries();
  for (auto& s : totals.Summaries()) stage_rows.push_back(s);
  std::printf("\ntimings per stage (%d thread%s):\n%s", opt.threads, opt.threads > 1 ? "s" : "",
              eval::FormatTimingTable(stage_rows).c_str());

  if (opt.out_dir.empty()) return 0;
  int rc = 0;
  const std::string csv_path = (fs::path(opt.out_dir) / "eval.csv").string();
  if (!WriteCsv(csv_path, outcomes, timings.stages())) {
    std::cerr << "citypose-eval: cannot write " << csv_path << "\n";
    rc = 1;
  }
  const std::string plot_path = (fs::path(opt.out_dir) / "ranked_errors.png").string();
  if (!cv::imwrite(plot_path, eval::DrawRankedErrorPlot(sensor, estimate))) {
    std::cerr << "citypose-eval: cannot write " << plot_path << "\n";
    rc = 1;
  }
  std::vector<const SceneOutcome*> ranked;
  for (const SceneOutcome& o : outcomes) {
    if (o.evaluated) ranked.push_back(&o);
  }
  std::stable_sort(ranked.begin(), ranked.end(), [](const SceneOutcome* a, const SceneOutcome* b) {
    return Badness(*a) > Badness(*b);
  });
  std::vector<std::string> written;
  for (size_t k = 0; k < ranked.size() && k < static_cast<size_t>(opt.worst); ++k) {
    char file[96];
    std::snprintf(file, sizeof(file), "worst_%02zu_%s.png", k + 1, ranked[k]->name.c_str());
    const std::string path = (fs::path(opt.out_dir) / file).string();
    if (Status s = WriteTriptych(opt, *map, *ranked[k], path); !s.ok()) {
      std::fprintf(stderr, "%s: triptych: %s\n", ranked[k]->name.c_str(), s.ToString().c_str());
      continue;
    }
    written.push_back(path);
  }
  std::printf("\nwrote %s, %s and %zu triptych%s in %s\n", csv_path.c_str(), plot_path.c_str(),
              written.size(), written.size() == 1 ? "" : "s", opt.out_dir.c_str());
  return rc;
}

}  // namespace
}  // namespace citypose

int main(int argc, char** argv) {
  citypose::KeepLargeBuffersInHeap();
  return citypose::Run(argc, argv);
}
