// citypose-server as a real process on an ephemeral port: the README's curl examples (run
// verbatim apart from the port), and SIGTERM / SIGINT draining to exit status 0.

#include <google/protobuf/util/json_util.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <future>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <thread>

#include "citypose/v1/localize.pb.h"
#include "client/exif_test_writer.h"
#include "proto/localize_codec.h"
#include "tests/integration/http_client.h"
#include "tests/integration/test_city.h"

namespace citypose::testing {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using ::testing::HasSubstr;

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

class ServerProcess {
 public:
  // Starts citypose-server on an ephemeral port and waits until it listens.
  bool Start(const std::vector<std::string>& extra_args) {
    dir_ = fs::path(::testing::TempDir()) / ("citypose_process_" + std::to_string(getpid()));
    fs::create_directories(dir_);
    map_ = (dir_ / "city.osm").string();
    WriteTestCityOsm(map_);
    const std::string port_file = (dir_ / "port").string();
    fs::remove(port_file);
    std::vector<std::string> args = {CITYPOSE_SERVER_BINARY, "--map", map_, "--port", "0",
                                     "--listen", "127.0.0.1", "--port-file", port_file};
    args.insert(args.end(), extra_args.begin(), extra_args.end());
    log_ = (dir_ / "server.log").string();
    pid_ = fork();
    if (pid_ == 0) {
      FILE* log = std::freopen(log_.c_str(), "w", stderr);
      (void)log;
      std::vector<char*> argv;
      for (std::string& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      execv(argv[0], argv.data());
      _exit(127);
    }
    for (int i = 0; i < 600; ++i) {
      if (fs::exists(port_file)) {
        port_ = static_cast<uint16_t>(std::stoi(ReadFile(port_file)));
        return true;
      }
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        return false;
      }
      std::this_thread::sleep_for(50ms);
    }
    return false;
  }

  // Sends `signal` and waits for the exit status (-1 on timeout).
  int Stop(int signal_number, std::chrono::seconds timeout = 30s) {
    if (pid_ <= 0) return -1;
    kill(pid_, signal_number);
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < until) {
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      }
      std::this_thread::sleep_for(20ms);
    }
    return -1;
  }

  ~ServerProcess() {
    if (pid_ > 0) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }

  uint16_t port() const { return port_; }
  std::string log() const { return ReadFile(log_); }
  const fs::path& dir() const { return dir_; }

 private:
  fs::path dir_;
  std::string map_;
  std::string log_;
  pid_t pid_ = -1;
  uint16_t port_ = 0;
};

// Runs a shell command; returns its stdout.
std::string Shell(const std::string& command) {
  std::string out;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return out;
  char buffer[4096];
  size_t n;
  while ((n = fread(buffer, 1, sizeof(buffer), pipe)) > 0) out.append(buffer, n);
  pclose(pipe);
  return out;
}

template <typename Message>
::testing::AssertionResult ParsesAs(const std::string& body, Message* message) {
  const auto status = google::protobuf::util::JsonStringToMessage(body, message);
  if (status.ok()) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << status.ToString() << " in " << body.substr(0, 400);
}

TEST(ServerProcessTest, ReadmeCurlExamples) {
  if (Shell("command -v curl").empty()) GTEST_SKIP() << "curl is not installed";
  ServerProcess server;
  ASSERT_TRUE(server.Start({"--workers", "1", "--io-threads", "1"})) << server.log();
  const std::string base = "http://127.0.0.1:" + std::to_string(server.port());
  const std::string out = (server.dir() / "out.json").string();
  // The README's commands, run from the repository root as written there.
  const std::string cd = "cd " CITYPOSE_SOURCE_DIR " && ";
  const std::string status = " -o " + out + " -w '%{http_code}' ";

  // JSON with a base64 image.
  EXPECT_EQ(Shell(cd + "curl -s" + status +
                "-H 'Content-Type: application/json' "
                "--data-binary @proto/examples/localize_request.json " + base + "/v1/localize"),
            "200") << ReadFile(out);
  v1::LocalizeResponse response;
  EXPECT_TRUE(ParsesAs(ReadFile(out), &response));
  EXPECT_NE(response.quality().status(), v1::Quality::STATUS_UNSPECIFIED);

  // The quaternion + field-of-view example, on the alias.
  EXPECT_EQ(Shell(cd + "curl -s" + status +
                "-H 'Content-Type: application/json' "
                "--data-binary @proto/examples/localize_request_quaternion.json " + base + "/localize"),
            "200") << ReadFile(out);
  EXPECT_TRUE(ParsesAs(ReadFile(out), &response));

  // multipart/form-data: the request JSON and the image file as two parts.
  EXPECT_EQ(Shell(cd + "curl -s" + status +
                "-F request=@proto/examples/localize_request_multipart_part.json "
                "-F image=@proto/examples/photo.png " + base + "/v1/localize"),
            "200") << ReadFile(out);
  EXPECT_TRUE(ParsesAs(ReadFile(out), &response));

  // A real-sized JPEG through multipart, with Expect: 100-continue (curl sends it for large
  // bodies) and a caller-chosen request id.
  const std::string photo = (server.dir() / "photo.jpg").string();
  {
    std::ofstream(photo, std::ios::binary) << TestPhoto(1280, 960, ".jpg");
  }
  const std::string headers = (server.dir() / "headers.txt").string();
  EXPECT_EQ(Shell(cd + "curl -s -D " + headers + status + "-H 'X-Request-Id: readme-1' "
                "-F request=@proto/examples/localize_request_multipart_part.json "
                "-F image=@" + photo + " " + base + "/v1/localize"),
            "200") << ReadFile(out);
  EXPECT_TRUE(ParsesAs(ReadFile(out), &response));
  EXPECT_THAT(ReadFile(headers), HasSubstr("X-Request-Id: readme-1"));

  // Errors keep their shape over curl too.
  EXPECT_EQ(Shell(cd + "curl -s" + status + "-H 'Content-Type: application/json' "
                "--data-binary '{\"sensor\": {\"latitude\": 91}}' " + base + "/v1/localize"),
            "400");
  v1::ErrorResponse error;
  EXPECT_TRUE(ParsesAs(ReadFile(out), &error));

  EXPECT_EQ(Shell("curl -s" + status + base + "/healthz"), "200");
  EXPECT_EQ(Shell("curl -s" + status + base + "/readyz"), "200");
  EXPECT_EQ(Shell("curl -s" + status + base + "/metrics"), "200");
  EXPECT_THAT(ReadFile(out), HasSubstr("citypose_http_requests_total"));
  EXPECT_EQ(Shell("curl -s" + status + base + "/v1/map"), "200");
  EXPECT_EQ(Shell("curl -s" + status + "'" + base + "/v1/buildings?lat=47.0&lon=8.0&radiusM=100'"),
            "200");
  EXPECT_THAT(ReadFile(out), HasSubstr("FeatureCollection"));

  EXPECT_EQ(server.Stop(SIGTERM), 0) << server.log();
  // One structured access-log line per request, with the request id.
  const std::string log = server.log();
  EXPECT_THAT(log, HasSubstr("\"requestId\":\"readme-1\""));
  EXPECT_THAT(log, HasSubstr("\"route\":\"/v1/localize\""));
  EXPECT_THAT(log, HasSubstr("\"event\":\"stopped\""));
}

TEST(ServerProcessTest, SigtermDrainsTheRequestInFlightAndExitsZero) {
  ServerProcess server;
  ASSERT_TRUE(server.Start({"--workers", "1", "--drain-seconds", "20"})) << server.log();
  nlohmann::json request = nlohmann::json::parse(
      ReadFile(fs::path(CITYPOSE_SOURCE_DIR) / "proto/examples/localize_request_multipart_part.json"));
  request["image"] = wire::EncodeBase64(TestPhoto(640, 480, ".jpg"));
  const std::string body = request.dump();

  // Headers and a third of the body, then SIGTERM, then the rest: the request was in flight
  // when the signal came, so it is finished, not dropped.
  HttpConnection connection;
  ASSERT_TRUE(connection.Connect(server.port()));
  ASSERT_TRUE(connection.Send(BuildRequest("POST", "/v1/localize",
                                           {{"Content-Type", "application/json"}}, "",
                                           body.size())));
  ASSERT_TRUE(connection.Send(body.substr(0, body.size() / 3)));
  std::this_thread::sleep_for(300ms);
  auto stopped = std::async(std::launch::async, [&] { return server.Stop(SIGTERM); });
  std::this_thread::sleep_for(300ms);
  ASSERT_TRUE(connection.Send(body.substr(body.size() / 3)));
  auto reply = connection.Read(20000);
  ASSERT_TRUE(reply.has_value()) << server.log();
  EXPECT_EQ(reply->status, 200) << reply->body;
  EXPECT_EQ(reply->Header("Connection"), "close");
  v1::LocalizeResponse response;
  EXPECT_TRUE(ParsesAs(reply->body, &response));
  EXPECT_EQ(stopped.get(), 0) << server.log();
  EXPECT_THAT(server.log(), HasSubstr("\"drained\":true"));
}

TEST(ServerProcessTest, SigintWhenIdleExitsZeroAndBadFlagsDoNot) {
  ServerProcess server;
  ASSERT_TRUE(server.Start({})) << server.log();
  auto health = Fetch(server.port(), "GET", "/healthz");
  ASSERT_TRUE(health.has_value());
  EXPECT_EQ(health->status, 200);
  EXPECT_EQ(server.Stop(SIGINT, 10s), 0) << server.log();

  ServerProcess missing_map;
  EXPECT_FALSE(missing_map.Start({"--map", "/nonexistent/city.osm"}));
}

// The server with the CNN segmenter as its --facade-model (an .onnx file): it starts, answers a
// real request with the segmentation stage run; a damaged .onnx file stops it at start-up with
// the file named, before it listens.
TEST(ServerProcessTest, CnnFacadeModelServesAndADamagedOneRefusesToStart) {
  ServerProcess server;
  ASSERT_TRUE(server.Start(
      {"--workers", "1", "--facade-model", CITYPOSE_SOURCE_DIR "/models/cnn_segmenter.onnx"}))
      << server.log();
  const std::string body = ReadFile(CITYPOSE_SOURCE_DIR "/proto/examples/localize_request.json");
  auto reply =
      Fetch(server.port(), "POST", "/v1/localize", {{"Content-Type", "application/json"}}, body);
  ASSERT_TRUE(reply.has_value());
  EXPECT_EQ(reply->status, 200) << reply->body;
  v1::LocalizeResponse response;
  EXPECT_TRUE(ParsesAs(reply->body, &response));
  EXPECT_THAT(reply->body, HasSubstr("\"segmentation\":"));
  EXPECT_EQ(server.Stop(SIGTERM), 0) << server.log();

  ServerProcess damaged;
  const fs::path bad =
      fs::path(::testing::TempDir()) / ("citypose_damaged_" + std::to_string(getpid()) + ".onnx");
  std::ofstream(bad) << "not a network\n";
  EXPECT_FALSE(damaged.Start({"--facade-model", bad.string()}));
  EXPECT_THAT(damaged.log(), HasSubstr(bad.string()));
  fs::remove(bad);
}

// citypose-client, the binary, against the real server: a phone photo whose EXIF holds the
// sensor pose (written by hand in the EXIF layout, as a phone would), with an API key.
TEST(ServerProcessTest, CityposeClientSendsAPhotoWithItsExifPose) {
  const fs::path dir =
      fs::path(::testing::TempDir()) / ("citypose_client_" + std::to_string(getpid()));
  fs::create_directories(dir);
  const std::string keys = (dir / "keys.txt").string();
  std::ofstream(keys) << "client-test-key\n";
  ServerProcess server;
  ASSERT_TRUE(server.Start({"--workers", "1", "--io-threads", "1", "--api-keys", keys}))
      << server.log();
  const std::string url = "http://127.0.0.1:" + std::to_string(server.port());
  using namespace client::testing_exif;
  const std::string description =
      R"({"MAPCompassHeading":{"TrueHeading":130.0,"AccuracyDegrees":15},)"
      R"("MAPAccelerometerVector":{"x":0.0,"y":-0.996,"z":0.087}})";  // portrait, 5 deg up
  const std::string photo = (dir / "phone.jpg").string();
  std::ofstream(photo, std::ios::binary) << JpegWithExif(
      TestPhoto(768, 1024, ".jpg"),
      {Ascii(kIfdGps, 0x0001, "N"), Rationals(kIfdGps, 0x0002, {{47, 1}, {0, 1}, {0, 1}}),
       Ascii(kIfdGps, 0x0003, "E"), Rationals(kIfdGps, 0x0004, {{8, 1}, {0, 1}, {0, 1}}),
       Short(kIfdExif, 0xa405, 28), Ascii(kIfd0, 0x010e, description)});
  const std::string out = (dir / "answer.json").string();
  const std::string client = CITYPOSE_CLIENT_BINARY;
  auto run = [&](const std::string& args) {
    return WEXITSTATUS(
        std::system((client + " " + args + " 2>" + (dir / "stderr.txt").string()).c_str()));
  };

  const std::string overlay = (dir / "overlay.png").string();
  EXPECT_EQ(run(photo + " --server " + url + " --api-key client-test-key --request-id client-1" +
                " --out " + out + " --overlay " + overlay),
            0)
      << ReadFile(dir / "stderr.txt") << server.log();
  // The answer drawn over the photo, with the buildings from the same server's /v1/buildings.
  const cv::Mat drawn = cv::imread(overlay, cv::IMREAD_COLOR);
  ASSERT_FALSE(drawn.empty());
  EXPECT_EQ(drawn.cols, 768);
  EXPECT_EQ(drawn.rows, 1024);
  // Outline pixels of the sensor pose's model (red) between the legend and the map inset: only
  // there when /v1/buildings gave buildings the overlay could draw.
  const cv::Mat middle = drawn.rowRange(drawn.rows * 15 / 100, drawn.rows * 65 / 100);
  cv::Mat red;
  cv::inRange(middle, cv::Scalar(40, 40, 230), cv::Scalar(40, 40, 230), red);
  EXPECT_GT(cv::countNonZero(red), 200);
  v1::LocalizeResponse response;
  ASSERT_TRUE(ParsesAs(ReadFile(out), &response));
  EXPECT_NEAR(response.sensor_pose().latitude(), 47.0, 1e-9);
  EXPECT_NEAR(response.sensor_pose().longitude(), 8.0, 1e-9);
  EXPECT_NEAR(response.sensor_pose().orientation().heading_deg(), 130.0, 1e-6);
  EXPECT_NEAR(response.sensor_pose().orientation().pitch_deg(), 5.0, 0.05);
  EXPECT_NE(response.quality().status(), v1::Quality::STATUS_UNSPECIFIED);
  // The one-line summary names the status.
  EXPECT_THAT(ReadFile(dir / "stderr.txt"),
              ::testing::ContainsRegex("(LOCALIZED|ORIENTATION_ONLY|SENSOR_ONLY) \\(confidence"));

  // The server's refusal is exit 1 with its message; no server is exit 3; a photo that says
  // nothing about its pose is exit 2 before anything is sent.
  EXPECT_EQ(run(photo + " --server " + url + " --out " + out), 1);
  EXPECT_THAT(ReadFile(dir / "stderr.txt"), HasSubstr("HTTP 401"));
  EXPECT_EQ(run(photo + " --server http://127.0.0.1:1 --timeout-ms 2000"), 3);
  const std::string bare = (dir / "bare.jpg").string();
  std::ofstream(bare, std::ios::binary) << TestPhoto(640, 480, ".jpg");
  EXPECT_EQ(run(bare + " --server " + url), 2);
  EXPECT_THAT(ReadFile(dir / "stderr.txt"), HasSubstr("--lat and --lon"));
  // --dry-run prints the request the server accepts (what curl -F request=@... would send).
  EXPECT_EQ(run(bare + " --lat 47.0 --lon 8.0 --heading 130 --hfov 63 --dry-run > " + out), 0);
  EXPECT_EQ(Shell("curl -s -o /dev/null -w '%{http_code}' -H 'X-API-Key: client-test-key' "
                  "-F request=@" +
                  out + " -F image=@" + bare + " " + url + "/v1/localize"),
            "200");

  // A dry run describes the file as it is (curl sends it unchanged): a large photo is not
  // resized, so its intrinsics stay its own; a photo stored sideways is refused.
  const std::string large = (dir / "large.jpg").string();
  std::ofstream(large, std::ios::binary) << TestPhoto(2048, 1536, ".jpg");
  EXPECT_EQ(run(large + " --lat 47.0 --lon 8.0 --heading 130 --fx 1800 --dry-run > " + out), 0);
  const nlohmann::json dry = nlohmann::json::parse(ReadFile(out));
  EXPECT_DOUBLE_EQ(dry["intrinsics"]["fx"].get<double>(), 1800.0);
  EXPECT_FALSE(dry["intrinsics"].contains("cx"));
  const std::string sideways = (dir / "sideways.jpg").string();
  std::ofstream(sideways, std::ios::binary)
      << JpegWithExif(TestPhoto(640, 480, ".jpg"), {Short(kIfd0, 0x0112, 6)});
  EXPECT_EQ(run(sideways + " --lat 47.0 --lon 8.0 --heading 130 --hfov 63 --dry-run"), 2);
  EXPECT_THAT(ReadFile(dir / "stderr.txt"), HasSubstr("stored sideways"));

  EXPECT_EQ(server.Stop(SIGTERM), 0);
  EXPECT_THAT(server.log(), HasSubstr("\"requestId\":\"client-1\""));
}

}  // namespace
}  // namespace citypose::testing
