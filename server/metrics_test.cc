#include "server/metrics.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

namespace citypose::server {
namespace {

using ::testing::HasSubstr;

TEST(MetricsTest, RendersCountersHistogramsAndGauges) {
  Metrics metrics;
  metrics.RecordRequest("/v1/localize", "POST", 200, 0.2);
  metrics.RecordRequest("/v1/localize", "POST", 200, 0.003);
  metrics.RecordRequest("/v1/localize", "POST", 503, 0.0001);
  metrics.RecordStage("lines", 0.025);
  metrics.RecordRejection("queue_full");
  metrics.RecordAnswer("LOCALIZED", 0.4);
  metrics.RecordAnswer("LOCALIZED", 3.0);
  metrics.RecordAnswer("ORIENTATION_ONLY", 10.0);
  metrics.RecordAnswer("ORIENTATION_ONLY", std::nan(""));  // not counted
  MetricsSnapshot snapshot;
  snapshot.queue_depth = 3;
  snapshot.cache_hits = 10;
  snapshot.ready = true;
  const std::string text = metrics.Render(snapshot);
  EXPECT_THAT(
      text,
      HasSubstr(
          "citypose_http_requests_total{route=\"/v1/localize\",method=\"POST\",code=\"200\"} 2\n"));
  EXPECT_THAT(
      text,
      HasSubstr(
          "citypose_http_requests_total{route=\"/v1/localize\",method=\"POST\",code=\"503\"} 1\n"));
  EXPECT_THAT(text, HasSubstr("citypose_http_request_duration_seconds_bucket{route=\"/v1/"
                              "localize\",le=\"0.001\"} 1\n"));
  EXPECT_THAT(text, HasSubstr("citypose_http_request_duration_seconds_bucket{route=\"/v1/"
                              "localize\",le=\"0.005\"} 2\n"));
  EXPECT_THAT(
      text,
      HasSubstr(
          "citypose_http_request_duration_seconds_bucket{route=\"/v1/localize\",le=\"+Inf\"} 3\n"));
  EXPECT_THAT(
      text, HasSubstr("citypose_http_request_duration_seconds_count{route=\"/v1/localize\"} 3\n"));
  EXPECT_THAT(text,
              HasSubstr("citypose_estimator_stage_duration_seconds_count{stage=\"lines\"} 1\n"));
  EXPECT_THAT(text, HasSubstr("citypose_rejected_requests_total{reason=\"queue_full\"} 1\n"));
  EXPECT_THAT(text, HasSubstr("citypose_localize_horizontal_accuracy_meters_bucket{status="
                              "\"LOCALIZED\",le=\"0.5\"} 1\n"));
  EXPECT_THAT(text, HasSubstr("citypose_localize_horizontal_accuracy_meters_bucket{status="
                              "\"LOCALIZED\",le=\"4\"} 2\n"));
  EXPECT_THAT(text, HasSubstr("citypose_localize_horizontal_accuracy_meters_count{status="
                              "\"ORIENTATION_ONLY\"} 1\n"));
  EXPECT_THAT(text, HasSubstr("# TYPE citypose_localize_horizontal_accuracy_meters histogram\n"));
  EXPECT_THAT(text, HasSubstr("citypose_rejected_requests_total{reason=\"draining\"} 0\n"));
  EXPECT_THAT(text, HasSubstr("citypose_queue_depth 3\n"));
  EXPECT_THAT(text, HasSubstr("citypose_tile_cache_hits_total 10\n"));
  EXPECT_THAT(text, HasSubstr("citypose_ready 1\n"));
  EXPECT_THAT(text, HasSubstr("citypose_build_info{version=\""));
  EXPECT_THAT(text, HasSubstr("# TYPE citypose_http_request_duration_seconds histogram\n"));
}

TEST(MetricsTest, EscapesLabelValues) { EXPECT_EQ(EscapeLabel("a\"b\\c\nd"), "a\\\"b\\\\c\\nd"); }

}  // namespace
}  // namespace citypose::server
