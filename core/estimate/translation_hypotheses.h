#pragma once

// Translation hypotheses (paper §3.2.1): every pair of candidate columns (left to right) against
// every pair of building corners likely visible from a start position, solved with eq. 9
// (translation_from_two_corners.h), with the paper's cheap rejections before anything is
// scored: corner behind the camera, left-right order violated, position outside the search
// radius, position inside a building, corner occluded from the position (FacadeIndex::Visible).
//
// Corners are the map's silhouette candidates (convex and not shared with a neighbour: the
// vertical edges that can show as a building edge), within the distance band and the field of
// view seen from the start (widened by how much the bearing can change within the start's
// neighbourhood), and visible from the start.

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "core/geo/camera.h"
#include "core/map/local_map.h"

namespace citypose {

struct TranslationHypothesisOptions {
  // Hypotheses farther than this from the sensor position are rejected (the paper's phone is
  // up to 16.5 m off; 28 m leaves room for the worst GNSS in street canyons).
  double search_radius_m = 28.0;
  // Corners seen from a start: distance band, and the field-of-view margin (on top of the
  // bearing change a corner can show within start_neighbourhood_m of the start).
  double min_corner_distance_m = 3.0;
  double max_corner_distance_m = 120.0;
  double fov_margin_deg = 4.0;
  double start_neighbourhood_m = 12.5;
  int max_corners = 40;  // nearest first
  // Column pairs closer than this in bearing make eq. 9 ill-conditioned.
  double min_bearing_separation_deg = 1.5;
  // A hypothesis's two corners must lie at least this much inside the depth range.
  double min_depth_m = 1.0;
  // A hypothesis must stand at least this far from every wall (people do not hug façades, and a
  // ray cast from on a wall is degenerate).
  double min_wall_clearance_m = 0.3;

  bool IsValid(std::string* error) const;
};

struct TranslationHypothesis {
  Eigen::Vector2d position = Eigen::Vector2d::Zero();
  int column1 = 0;  // upright-image columns (column1 < column2)
  int column2 = 0;
  uint32_t corner1 = 0;  // indices into LocalMap::corners
  uint32_t corner2 = 0;
  int start = 0;  // which start produced it
};

struct HypothesisStats {
  int corners = 0;         // candidate corners (summed over calls)
  int solved = 0;          // pairs with a solution of eq. 9 in front of the camera
  int outside_radius = 0;  // rejections, by reason
  int inside_building = 0;
  int occluded = 0;
  int accepted = 0;
};

// The candidate corners seen from `start` (indices into map.corners), nearest first.
std::vector<uint32_t> CandidateCorners(const LocalMap& map, const Eigen::Vector2d& start,
                                       double heading_rad, const PinholeCamera& upright_camera,
                                       const TranslationHypothesisOptions& options);

// True when a façade of `map` is within clearance_m of `p` (never for clearance_m <= 0): a
// camera there would stand in the wall. Hypotheses and the translation's grid starts both skip
// such positions.
bool NearAWall(const LocalMap& map, const Eigen::Vector2d& p, double clearance_m);

// Appends to *out the hypotheses of one start. `columns` ascending (ColumnEvidence::columns);
// `sensor` is the search centre (ENU).
void GenerateTranslationHypotheses(const LocalMap& map, const Eigen::Vector2d& start,
                                   const Eigen::Vector2d& sensor, double heading_rad,
                                   const PinholeCamera& upright_camera,
                                   const std::vector<int>& columns,
                                   const TranslationHypothesisOptions& options, int start_id,
                                   std::vector<TranslationHypothesis>* out, HypothesisStats* stats);

}  // namespace citypose
