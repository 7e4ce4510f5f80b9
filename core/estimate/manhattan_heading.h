#pragma once

// Minimal problem: the heading of a Manhattan frame from horizontal line segments alone, for
// when no map says where the façades are. A horizontal 3D line with direction h lies in its
// segment's back-projected plane (normal m, gravity-aligned frame, eq. 1 of Arth et al., CVPR
// 2015, rotated by R_v), and h is horizontal, so h = m x z up to sign. In a Manhattan world
// every such h is along one of two perpendicular directions, so the headings atan2(h_y, h_x)
// modulo 90 degrees pile up at one value psi; the façade normals of that frame are then
// (cos psi, sin psi) rotated by 0, 90, 180 and 270 degrees.
//
// What it is for: the joint refinement of orientation.h fits the vertical together with the
// horizontal lines once they are assigned to façade directions. With a map, the façades give
// those directions; without one, this frame does, and the horizontal lines still correct pitch
// and roll through the orthogonality of the frame (York Urban, 51 real photos: the vertical
// error median 0.73 -> 0.34 deg, bench/orientation_eval.cc map "none"). The heading itself
// stays the sensor's: psi says nothing about which façade is north.
//
// Preconditions: the lines are in the frame of a vertical good to a few degrees (the vertical
// stage ran); the scene has one dominant pair of perpendicular horizontal directions (streets,
// rooms); lines on the horizon (plane nearly horizontal) are skipped, they carry no heading.

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "core/estimate/yaw_from_facades.h"

namespace citypose {

struct ManhattanHeadingOptions {
  // Histogram bin and the window the peak is refined in (length-weighted mean), degrees.
  double bin_deg = 1.0;
  double refine_window_deg = 3.0;
  // Lines whose m x z is shorter than this (plane within asin of it of horizontal) are skipped.
  double min_horizontal_norm = 0.05;
  // The peak (the weight within refine_window_deg of psi) must hold this many times the share
  // that headings spread evenly over 90 degrees would put there (2 * window / 90): below it
  // the scene has no dominant frame and no heading is reported. York Urban's 51 photos: the
  // peak holds 0.17-0.8 of the weight, 2.5-12 times even (window 3 deg: 0.067).
  double min_peak_over_even = 2.0;
  int min_lines = 4;

  bool IsValid(std::string* error) const;
};

struct ManhattanHeading {
  double psi_rad = 0.0;     // in [0, pi/2)
  int lines = 0;            // lines within refine_window_deg of psi
  double peak_share = 0.0;  // of the lines' total weight
};

// nullopt when fewer than min_lines lines carry a heading or no peak stands out.
std::optional<ManhattanHeading> EstimateManhattanHeading(const std::vector<HorizontalLine>& lines,
                                                         const ManhattanHeadingOptions& options);

// The four outward façade normals of the frame at psi: (cos, sin) rotated by k * 90 deg.
std::vector<Eigen::Vector2d> ManhattanFacadeNormals(double psi_rad);

}  // namespace citypose
