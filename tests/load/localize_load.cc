// citypose-loadgen: a bounded load run against a citypose-server on 127.0.0.1.
//
//   citypose-loadgen --port P --scenes DIR [--concurrency 1,2,4] [--requests 60]
//                    [--seconds 60] [--server-pid PID]
//   citypose-loadgen --make-scenes DIR [--count 8]
//
// The second form writes stand-in scenes (a drawn 1024 x 768 street photo, sensor poses around
// the demo city's centre) for when citypose-synth scenes are not at hand.
//
// DIR holds citypose-synth scenes (NAME.jpg + NAME.json with "request"). For each concurrency
// level, that many clients each keep one connection open and post multipart requests
// (round-robin over the scenes) until the level's request count or time budget is used up.
// Prints throughput and latency percentiles, and the HTTP path's overhead: client latency
// minus what an in-process caller would also pay, as the server reports it
// (diagnostics.timingsMs.decode + .estimate): upload, multipart and JSON parsing, the hop to
// the worker and back, and the response. "queue" (waiting for a worker, which grows once
// clients outnumber workers) is reported apart.
// With --server-pid it samples the server's resident memory (VmRSS) before and after each
// level.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "tests/integration/http_client.h"
#include "tests/integration/test_city.h"

namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

struct Scene {
  std::string name;
  std::string request_json;
  std::string image;
};

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

long RssKb(int pid) {
  if (pid <= 0) return -1;
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  }
  return -1;
}

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double rank = p / 100.0 * static_cast<double>(v.size() - 1);
  const size_t lo = static_cast<size_t>(rank);
  const size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (v[hi] - v[lo]) * (rank - static_cast<double>(lo));
}

}  // namespace

int main(int argc, char** argv) {
  int port = 0, requests = 60, seconds = 60, server_pid = 0, count = 8;
  std::string scenes_dir, levels = "1,2,4", make_dir;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string flag = argv[i], value = argv[i + 1];
    if (flag == "--port") port = std::stoi(value);
    else if (flag == "--scenes") scenes_dir = value;
    else if (flag == "--concurrency") levels = value;
    else if (flag == "--requests") requests = std::stoi(value);
    else if (flag == "--seconds") seconds = std::stoi(value);
    else if (flag == "--server-pid") server_pid = std::stoi(value);
    else if (flag == "--make-scenes") make_dir = value;
    else if (flag == "--count") count = std::stoi(value);
    else {
      std::cerr << "unknown flag " << flag << "\n";
      return 2;
    }
  }
  if (!make_dir.empty()) {
    fs::create_directories(make_dir);
    for (int i = 0; i < count; ++i) {
      const std::string name = make_dir + "/stand_in_" + std::to_string(i);
      json request = {
          {"intrinsics", {{"horizontalFovDeg", 60.0}}},
          {"sensor",
           {{"latitude", citypose::testing::kCenterLat + 0.0001 * (i % 3 - 1)},
            {"longitude", citypose::testing::kCenterLon + 0.0001 * (i % 4 - 1.5)},
            {"orientation", {{"headingDeg", 45.0 * i}, {"pitchDeg", 3.0}, {"rollDeg", -1.0}}}}}};
      std::ofstream(name + ".json") << json{{"request", request}}.dump(2);
      // Sensor-like noise makes the JPEG phone-sized (hundreds of KB), so the upload and the
      // decode cost what they cost for real photos.
      const std::string clean = citypose::testing::TestPhoto(1024 - 16 * i, 768, ".png");
      cv::Mat image = cv::imdecode(cv::Mat(1, static_cast<int>(clean.size()), CV_8UC1,
                                           const_cast<char*>(clean.data())),
                                   cv::IMREAD_COLOR);
      cv::Mat noise(image.size(), CV_16SC3);
      cv::randn(noise, 0, 12);
      image.convertTo(image, CV_16SC3);
      image += noise;
      image.convertTo(image, CV_8UC3);
      std::vector<uchar> jpeg;
      cv::imencode(".jpg", image, jpeg, {cv::IMWRITE_JPEG_QUALITY, 92});
      std::ofstream(name + ".jpg", std::ios::binary)
          .write(reinterpret_cast<const char*>(jpeg.data()), static_cast<std::streamsize>(jpeg.size()));
    }
    return 0;
  }
  if (port <= 0 || scenes_dir.empty()) {
    std::cerr << "usage: citypose-loadgen --port P --scenes DIR [--concurrency 1,2,4] "
                 "[--requests N] [--seconds T] [--server-pid PID]\n";
    return 2;
  }
  std::vector<Scene> scenes;
  for (const auto& entry : fs::directory_iterator(scenes_dir)) {
    if (entry.path().extension() != ".json") continue;
    const fs::path jpg = fs::path(entry.path()).replace_extension(".jpg");
    if (!fs::exists(jpg)) continue;
    json scene = json::parse(ReadFile(entry.path()), nullptr, false);
    if (scene.is_discarded() || !scene.contains("request")) continue;
    json request = scene["request"];
    request["options"]["returnDiagnostics"] = true;
    scenes.push_back({entry.path().stem().string(), request.dump(), ReadFile(jpg)});
  }
  std::sort(scenes.begin(), scenes.end(), [](const Scene& a, const Scene& b) { return a.name < b.name; });
  if (scenes.empty()) {
    std::cerr << "no scenes (NAME.json + NAME.jpg) in " << scenes_dir << "\n";
    return 1;
  }
  const std::string boundary = "citypose-loadgen-boundary-7f3a";
  std::vector<std::string> bodies;
  for (const Scene& s : scenes) {
    bodies.push_back(citypose::testing::MultipartBody(
        {{"request", "", "application/json", s.request_json}, {"image", s.name + ".jpg", "image/jpeg", s.image}},
        boundary));
  }
  std::printf("%zu scenes from %s, mean upload %.0f KB\n", scenes.size(), scenes_dir.c_str(),
              [&] {
                double sum = 0;
                for (const auto& b : bodies) sum += static_cast<double>(b.size());
                return sum / static_cast<double>(bodies.size()) / 1024.0;
              }());
  std::printf("%-7s %8s %8s %9s %9s %9s %9s %11s %11s %11s %9s %9s  %s\n", "clients",
              "requests", "req/s", "p50 ms", "p95 ms", "p99 ms", "max ms", "ovh p50 ms",
              "ovh p95 ms", "queue p50", "RSS0 MB", "RSS1 MB", "statuses");
  std::stringstream level_stream(levels);
  std::string level_text;
  while (std::getline(level_stream, level_text, ',')) {
    const int clients = std::stoi(level_text);
    const long rss_before = RssKb(server_pid);
    std::atomic<int> next{0};
    std::mutex mutex;
    std::vector<double> latencies, overheads, queues;
    std::map<std::string, int> statuses;
    const Clock::time_point start = Clock::now();
    const Clock::time_point until = start + std::chrono::seconds(seconds);
    std::vector<std::thread> threads;
    for (int c = 0; c < clients; ++c) {
      threads.emplace_back([&] {
        citypose::testing::HttpConnection connection;
        while (Clock::now() < until) {
          const int i = next.fetch_add(1);
          if (i >= requests) break;
          if (!connection.connected() && !connection.Connect(static_cast<uint16_t>(port))) break;
          const std::string& body = bodies[static_cast<size_t>(i) % bodies.size()];
          const Clock::time_point t0 = Clock::now();
          const bool sent = connection.Send(citypose::testing::BuildRequest(
              "POST", "/v1/localize", {{"Content-Type", "multipart/form-data; boundary=" + boundary}},
              body));
          auto reply = sent ? connection.Read(120000) : std::nullopt;
          const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
          std::string key = "no-reply";
          double estimate_ms = -1, queue_ms = 0;
          if (reply) {
            key = std::to_string(reply->status);
            if (reply->status == 200) {
              json r = json::parse(reply->body, nullptr, false);
              if (!r.is_discarded()) {
                key = r["quality"]["status"].get<std::string>();
                const json& t = r["diagnostics"]["timingsMs"];
                estimate_ms = t.value("estimate", -1.0) + t.value("decode", 0.0);
                queue_ms = t.value("queue", 0.0);
              }
            }
            if (reply->Header("Connection") == "close") connection.Close();
          } else {
            connection.Close();
          }
          std::lock_guard<std::mutex> lock(mutex);
          ++statuses[key];
          latencies.push_back(ms);
          if (estimate_ms >= 0) {
            overheads.push_back(ms - estimate_ms - queue_ms);
            queues.push_back(queue_ms);
          }
        }
      });
    }
    for (std::thread& t : threads) t.join();
    const double wall = std::chrono::duration<double>(Clock::now() - start).count();
    const long rss_after = RssKb(server_pid);
    std::string status_text;
    for (const auto& [k, v] : statuses) status_text += k + "=" + std::to_string(v) + " ";
    std::printf("%-7d %8zu %8.2f %9.1f %9.1f %9.1f %9.1f %11.2f %11.2f %11.1f %9.1f %9.1f  %s\n",
                clients, latencies.size(), static_cast<double>(latencies.size()) / wall,
                Percentile(latencies, 50), Percentile(latencies, 95), Percentile(latencies, 99),
                latencies.empty() ? 0.0 : *std::max_element(latencies.begin(), latencies.end()),
                Percentile(overheads, 50), Percentile(overheads, 95), Percentile(queues, 50),
                static_cast<double>(rss_before) / 1024.0, static_cast<double>(rss_after) / 1024.0,
                status_text.c_str());
    std::fflush(stdout);
  }
  return 0;
}
