// citypose-server: the localisation service. See --help for every flag and its default.

#include <signal.h>

#include <boost/program_options.hpp>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <thread>

#include "core/base/allocator.h"
#include "core/vision/cnn_segmenter.h"
#include "server/api_keys.h"
#include "server/city_map_backend.h"
#include "server/http_server.h"
#include "server/metrics.h"
#include "server/server_options.h"
#include "server/service.h"
#include "server/worker_pool.h"

namespace po = boost::program_options;
using citypose::server::ServerOptions;

namespace {

void Log(const nlohmann::json& line) {
  const std::string text =
      line.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
  std::fwrite(text.data(), 1, text.size(), stderr);
}

int Fail(const std::string& message) {
  Log({{"event", "fatal"}, {"message", message}});
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  const bool arena_buffers = citypose::KeepLargeBuffersInHeap();
  ServerOptions options;
  size_t cache_mb = 256;
  std::string facade_model = "auto";
  int64_t header_ms = 0, body_ms = 0, write_ms = 0, idle_ms = 0;
  std::string port_file;
  bool no_access_log = false;
  po::options_description flags(
      "citypose-server: 6-DoF camera pose from a photo and a 2.5D city map, over HTTP/JSON.\n"
      "TLS is left to a reverse proxy. Flags");
  // clang-format off
  flags.add_options()
      ("help,h", "print this help and exit")
      ("map", po::value(&options.map_path)->default_value("data/demo-city.osm"),
       "map to serve: .osm / .osm.pbf / .geojson (imported into memory at start) or a map pack "
       "from citypose-mapbuild (read per tile through the cache)")
      ("cache-mb", po::value(&cache_mb)->default_value(cache_mb), "tile cache budget, MiB")
      ("facade-model", po::value(&facade_model)->default_value(facade_model),
       "segmenter for p(facade), which the translation stage needs to correct the position: a "
       "model file (.onnx: the CNN segmenter, else the patch classifier, e.g. "
       "models/patch_segmenter.yml.gz), 'auto' (models/cnn_segmenter.onnx under the working "
       "directory, like --map's default; none if it is not there) or 'none' (positions are kept "
       "and POSE requests answer ORIENTATION_ONLY, about 90 ms less CPU per request)")
      ("listen", po::value(&options.listen_address)->default_value(options.listen_address),
       "address to bind")
      ("port", po::value(&options.port)->default_value(options.port), "TCP port (0: ephemeral)")
      ("port-file", po::value(&port_file), "write the bound port to this file once listening")
      ("io-threads", po::value(&options.io_threads)->default_value(options.io_threads),
       "HTTP I/O threads (parse, route, /healthz; never the estimator)")
      ("workers", po::value(&options.workers)->default_value(0),
       "estimator worker threads (0: one per core)")
      ("queue-capacity", po::value(&options.queue_capacity)->default_value(options.queue_capacity),
       "localize requests that may wait for a worker; beyond: 503 + Retry-After")
      ("max-header-bytes", po::value(&options.max_header_bytes)->default_value(options.max_header_bytes),
       "request header limit (431 beyond)")
      ("max-body-bytes", po::value(&options.max_body_bytes)->default_value(options.max_body_bytes),
       "request body limit (413 from Content-Length, before the body is read)")
      ("max-image-pixels", po::value(&options.max_image_pixels)->default_value(options.max_image_pixels),
       "decoded width*height limit, checked from the JPEG/PNG header before decoding (400)")
      ("max-image-side", po::value(&options.max_image_side)->default_value(options.max_image_side),
       "either image side limit, pixels (400)")
      ("header-timeout-ms", po::value(&header_ms)->default_value(options.header_timeout.count()),
       "first byte to end of headers")
      ("body-timeout-ms", po::value(&body_ms)->default_value(options.body_timeout.count()),
       "end of headers to end of body")
      ("write-timeout-ms", po::value(&write_ms)->default_value(options.write_timeout.count()),
       "writing one response")
      ("idle-timeout-ms", po::value(&idle_ms)->default_value(options.idle_timeout.count()),
       "keep-alive wait for the next request")
      ("default-deadline-ms", po::value(&options.default_deadline_ms)->default_value(options.default_deadline_ms),
       "per-request deadline when options.deadlineMs is absent (504 past it)")
      ("max-deadline-ms", po::value(&options.max_deadline_ms)->default_value(options.max_deadline_ms),
       "largest options.deadlineMs accepted")
      ("retry-after-seconds", po::value(&options.retry_after_seconds)->default_value(options.retry_after_seconds),
       "Retry-After of 503 answers")
      ("drain-seconds", po::value(&options.drain_seconds)->default_value(options.drain_seconds),
       "on SIGTERM/SIGINT: time in-flight requests get to finish")
      ("max-connections", po::value(&options.max_connections)->default_value(options.max_connections),
       "open connections; more are answered 503 and closed")
      ("max-buildings-radius-m", po::value(&options.max_buildings_radius_m)->default_value(options.max_buildings_radius_m),
       "largest radiusM of /v1/buildings")
      ("api-keys", po::value(&options.api_keys_file),
       "file of API keys, one per line; when given, /v1/* needs Authorization: Bearer KEY or "
       "X-API-Key: KEY (health, readiness and metrics stay open)")
      ("no-access-log", po::bool_switch(&no_access_log), "no per-request JSON lines on stderr");
  // clang-format on
  po::variables_map vm;
  try {
    po::store(po::parse_command_line(argc, argv, flags), vm);
    po::notify(vm);
  } catch (const po::error& e) {
    std::cerr << "citypose-server: " << e.what() << "\n\n" << flags << "\n";
    return 2;
  }
  if (vm.count("help")) {
    std::cout << flags << "\n";
    return 0;
  }
  options.header_timeout = std::chrono::milliseconds(header_ms);
  options.body_timeout = std::chrono::milliseconds(body_ms);
  options.write_timeout = std::chrono::milliseconds(write_ms);
  options.idle_timeout = std::chrono::milliseconds(idle_ms);
  options.access_log = !no_access_log;
  if (options.workers <= 0) {
    options.workers = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  }
  if (options.io_threads < 1 || options.default_deadline_ms < 1 ||
      options.max_deadline_ms < options.default_deadline_ms || options.drain_seconds < 0 ||
      header_ms <= 0 || body_ms <= 0 || write_ms <= 0 || idle_ms <= 0) {
    return Fail(
        "invalid flags: thread counts, timeouts and deadlines must be positive, and "
        "--max-deadline-ms >= --default-deadline-ms");
  }

  // SIGTERM/SIGINT are taken synchronously by sigwait below; blocking them before any thread
  // starts makes every thread inherit the mask, so no thread is interrupted by them.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGTERM);
  sigaddset(&stop_signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);
  signal(SIGPIPE, SIG_IGN);

  citypose::server::ApiKeys api_keys;
  if (!options.api_keys_file.empty()) {
    auto loaded = citypose::server::ApiKeys::LoadFile(options.api_keys_file);
    if (!loaded.ok()) return Fail(loaded.status().ToString());
    api_keys = std::move(loaded).value();
  }

  const auto load_start = std::chrono::steady_clock::now();
  citypose::server::CityMapBackendOptions backend_options;
  backend_options.cache_bytes = cache_mb << 20;
  backend_options.facade_model = citypose::server::ResolveFacadeModel(facade_model, {""});
  if (facade_model == "auto" && backend_options.facade_model.empty()) {
    Log({{"event", "facade_model_not_found"},
         {"looked_for", citypose::kDefaultCnnModelRelativePath},
         {"effect", "positions are not corrected (ORIENTATION_ONLY); pass --facade-model FILE"}});
  }
  facade_model = backend_options.facade_model.empty() ? "none" : backend_options.facade_model;
  auto backend = citypose::server::CityMapBackend::Load(options.map_path, backend_options);
  if (!backend.ok()) return Fail("cannot load --map: " + backend.status().ToString());
  const auto map = (*backend)->map_info();
  Log({{"event", "map_loaded"},
       {"map", options.map_path},
       {"buildings", map.buildings},
       {"facadeModel", facade_model},
       {"tiles", map.tiles},
       {"seconds",
        std::chrono::duration<double>(std::chrono::steady_clock::now() - load_start).count()}});

  citypose::server::Metrics metrics;
  citypose::server::WorkerPool pool(options.workers, options.queue_capacity);
  citypose::server::Service service(options, backend->get(), &pool, &metrics, std::move(api_keys));
  citypose::server::HttpServer server(options, &service, &metrics);
  if (citypose::Status started = server.Start(); !started.ok()) return Fail(started.ToString());
  Log({{"event", "listening"},
       {"address", options.listen_address},
       {"port", server.port()},
       {"workers", options.workers},
       {"ioThreads", options.io_threads},
       {"queueCapacity", options.queue_capacity},
       {"apiKeys", !options.api_keys_file.empty()},
       {"arenaBuffers", arena_buffers}});
  if (!port_file.empty()) {
    std::ofstream out(port_file + ".tmp");
    out << server.port() << "\n";
    out.close();
    std::rename((port_file + ".tmp").c_str(), port_file.c_str());
  }

  int signal_number = 0;
  sigwait(&stop_signals, &signal_number);
  Log({{"event", "draining"},
       {"signal", signal_number == SIGTERM ? "SIGTERM" : "SIGINT"},
       {"drainSeconds", options.drain_seconds}});
  const auto drain_start = std::chrono::steady_clock::now();
  const bool drained = server.Shutdown(
      std::chrono::milliseconds(static_cast<int64_t>(options.drain_seconds * 1000.0)));
  // Workers may still be finishing cancelled jobs; their results post to the stopped I/O
  // context, which lives until `server` is destroyed after this.
  pool.Shutdown();
  Log({{"event", "stopped"},
       {"drained", drained},
       {"seconds",
        std::chrono::duration<double>(std::chrono::steady_clock::now() - drain_start).count()}});
  return 0;
}
