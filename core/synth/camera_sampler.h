#pragma once

// Where synthetic photos are taken from: a person on the street network holding a phone.
// Cameras stand on OSM highway centre lines (offset onto the carriageway or sidewalk), at eye
// height, clear of buildings, looking mostly across the street at façades; a view is accepted
// only when enough façade is visible (checked with a low-resolution label render). The scene's
// clutter (trees, people, cars) is placed on visible ground in front of the façades, and the
// phone's sensor pose is the truth plus noise like the paper's phone.

#include <cstdint>
#include <string>

#include "core/base/status.h"
#include "core/geo/camera.h"
#include "core/geo/rotation.h"
#include "core/synth/scene_geometry.h"
#include "core/synth/scene_renderer.h"

namespace citypose {

struct CameraSamplerOptions {
  double camera_height_m = 1.6;
  double min_wall_clearance_m = 1.5;  // never inside or against a building
  double sidewalk_margin_m = 3.0;     // lateral offset up to half width + this off the centre line
  double min_hfov_deg = 55.0;
  double max_hfov_deg = 70.0;
  int long_side_px = 1024;
  int short_side_px = 768;
  double portrait_probability = 0.3;
  double min_pitch_deg = 0.0;  // positive up
  double max_pitch_deg = 15.0;
  double max_abs_roll_deg = 3.0;
  double across_street_probability = 0.75;  // else roughly along the street
  double max_yaw_off_perpendicular_deg = 60.0;
  // View acceptance, on the label image: share of façade (+window, roof) pixels, and the
  // median façade depth (no photos of a wall at arm's length).
  double min_facade_fraction = 0.3;
  double max_facade_fraction = 0.92;
  double min_median_facade_depth_m = 6.0;
  // Building corners (vertical wall edges) visible over at least a third of their height: the
  // paper's translation step needs them, and real street photos nearly always show some.
  int min_visible_corners = 1;
  int check_width_px = 128;  // resolution of the acceptance render (long side)
  int max_attempts = 500;
  bool IsValid(std::string* error) const;
};

struct SensorNoiseOptions {
  // Horizontal position error: Rayleigh (isotropic 2D Gaussian) scaled so its mean is about
  // position_error_mean_m, truncated (resampled) above position_error_max_m.
  double position_error_mean_m = 8.0;
  double position_error_max_m = 16.5;
  double heading_error_sigma_deg = 12.0;  // Gaussian, truncated at the max
  double heading_error_max_deg = 30.0;
  double tilt_error_sigma_deg = 1.5;  // pitch and roll each
  double tilt_error_max_deg = 5.0;
  // What the request claims (1-sigma), as a phone would report.
  double reported_horizontal_accuracy_m = 10.0;
  double reported_heading_accuracy_deg = 15.0;
  bool IsValid(std::string* error) const;
};

struct ClutterOptions {
  int max_trees = 3;
  int max_people = 6;
  int max_cars = 4;
  int max_poles = 3;               // street lights at the curb
  double empty_probability = 0.1;  // scenes with no clutter at all
  double min_distance_m = 4.0;     // from the camera
  double max_distance_m = 45.0;
  bool IsValid(std::string* error) const;
};

struct SampledView {
  PinholeCamera camera;
  CameraPose truth;
  HeadingPitchRoll truth_hpr;
  Eigen::Vector3d sensor_position = Eigen::Vector3d::Zero();  // ENU, z = camera height
  HeadingPitchRoll sensor_hpr;
  double sensor_position_error_m = 0.0;
  double sensor_rotation_error_deg = 0.0;  // angle of R_sensor^T R_truth
  double facade_fraction = 0.0;
  int visible_corners = 0;
  int attempts = 0;
  SceneObjects objects;
};

// Deterministic for (geometry, options, seed). kFailedPrecondition when the map has no streets
// or no acceptable view was found in max_attempts.
StatusOr<SampledView> SampleView(const SceneGeometry& geometry,
                                 const CameraSamplerOptions& camera_options,
                                 const SensorNoiseOptions& noise_options,
                                 const ClutterOptions& clutter_options, uint64_t seed);

}  // namespace citypose
