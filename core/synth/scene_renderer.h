#pragma once

// Renders a phone-like photo and its label image (DESIGN.md §4 class ids) of an extruded 2.5D
// city from an exact camera pose. Visibility is an exact per-pixel z-buffer: for every surface
// (wall rectangle, horizontal face, tree, car, person) the pixels of its projected bounding box
// intersect their viewing ray with the surface analytically and keep the nearest hit, so the
// label image is the true projection of the model at every pixel centre (no rasterisation
// rounding) and the hit point gives texture coordinates for free. Shading is deferred (only the
// visible surface of each pixel is shaded), then a photometric stage adds what a phone camera
// does to an image: exposure, white balance, vignetting, optical blur, sensor noise.

#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/geo/camera.h"
#include "core/synth/scene_geometry.h"
#include "core/synth/scene_model.h"
#include "core/synth/texture_library.h"

namespace citypose {

// Label image classes (DESIGN.md §4).
enum SceneClass : uint8_t {
  kClassOther = 0,
  kClassFacade = 1,
  kClassSky = 2,
  kClassRoof = 3,
  kClassVegetation = 4,
  kClassGround = 5,
  kClassWindow = 6,
};

// Objects that belong to one scene rather than to the map (placed by the camera sampler).
struct SceneObjects {
  std::vector<TreeObject> trees;
  std::vector<ClutterObject> clutter;
};

// Ranges the per-scene photometric parameters are drawn from (uniformly, by the render seed).
struct PhotometricOptions {
  bool enabled = true;
  double exposure_min = 0.8;  // linear gain
  double exposure_max = 1.25;
  double white_balance_spread = 0.07;  // red/blue gain deviation from 1
  double vignetting_min = 0.12;        // brightness loss in the corners
  double vignetting_max = 0.38;
  double blur_sigma_min_px = 0.45;  // optics + demosaicing
  double blur_sigma_max_px = 1.1;
  double motion_blur_probability = 0.15;
  // Sensor noise in linear [0, 1] units: std. dev. sqrt(read^2 + shot^2 * signal), so bright
  // areas get the signal-dependent (photon) part and dark areas the read-out floor.
  double read_noise = 0.006;
  double shot_noise = 0.012;
  int jpeg_quality_min = 72;
  int jpeg_quality_max = 94;
  bool IsValid(std::string* error) const;
};

struct RenderOptions {
  double max_distance_m = 700.0;  // walls farther away are not drawn (haze hides them)
  double near_m = 0.05;
  bool shade = true;         // false: geometry and labels only (camera sampling, overlays)
  bool draw_objects = true;  // trees and clutter (map trees and scene objects)
  // Probability that a building takes its wall material and window panes from photos when a
  // TextureLibrary is given (its window layout, and so the label, stays procedural); sky and
  // vegetation use the photos whenever they are given.
  double photo_facade_probability = 0.75;
  PhotometricOptions photometric;
  bool IsValid(std::string* error) const;
};

struct RenderedScene {
  cv::Mat photo;          // CV_8UC3, BGR (empty when !shade)
  cv::Mat label;          // CV_8UC1, SceneClass per pixel
  cv::Mat depth;          // CV_32FC1, camera z of the visible surface in metres, +inf for sky
  int jpeg_quality = 90;  // drawn from the photometric options, for the writer
};

// `textures` may be null (procedural appearance). `seed` fixes everything random about the
// scene's look (lighting, sky, photometric parameters); building styles come from their
// appearance seeds so a building looks the same in every scene. Deterministic.
StatusOr<RenderedScene> RenderScene(const SceneGeometry& geometry, const SceneObjects& objects,
                                    const CameraPose& pose, const PinholeCamera& camera,
                                    const RenderOptions& options, const TextureLibrary* textures,
                                    uint64_t seed);

// Draws the model's visible outline (wall corners, roof lines and wall feet, hidden parts
// removed against the model's own depth) projected with `pose` into `image` (CV_8UC3). The
// lines are projected independently of the renderer's ray casting, so an overlay drawn with
// the truth pose that sits on the photo's edges shows that truth and image agree.
Status DrawModelOutline(const SceneGeometry& geometry, const CameraPose& pose,
                        const PinholeCamera& camera, const cv::Scalar& colour, cv::Mat* image,
                        double max_distance_m = 400.0);

}  // namespace citypose
