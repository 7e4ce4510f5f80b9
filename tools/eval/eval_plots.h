#pragma once

// The evaluation's figures, drawn with OpenCV: the ranked-error plot of the paper's Fig. 6 and
// Fig. 7-style triptychs (outline with the sensor pose, with the estimated pose, map view).

#include <opencv2/core/mat.hpp>
#include <string>

#include "core/base/status.h"
#include "core/geo/camera.h"
#include "core/synth/scene_geometry.h"
#include "tools/eval/eval_metrics.h"

namespace citypose::eval {

// Two panels side by side: position error (m) and rotation error (deg), each with the sensor's
// and the estimate's errors sorted ascending over the scene rank, and the table's thresholds as
// dotted lines. Each curve is sorted on its own, as in the paper. CV_8UC3.
cv::Mat DrawRankedErrorPlot(const ErrorList& sensor, const ErrorList& estimate);

struct TriptychInput {
  cv::Mat photo;  // CV_8UC3
  PinholeCamera camera;
  // The model about the scene in an ENU frame; poses below are in the same frame.
  const SceneGeometry* geometry = nullptr;
  CameraPose truth;
  CameraPose sensor;
  CameraPose estimate;
  std::string title;           // scene name and status
  std::string subtitle;        // e.g. the estimator's message (cut to the width)
  std::string sensor_label;    // e.g. "sensor: 12.1 deg, 8.3 m"
  std::string estimate_label;  // e.g. "estimate: 0.8 deg, 0.6 m"
};

// [photo + model outline with the sensor pose | photo + outline with the estimate | top-down map
// with the footprints, the truth, the sensor and the estimate as view wedges]. CV_8UC3.
StatusOr<cv::Mat> DrawTriptych(const TriptychInput& input);

}  // namespace citypose::eval
