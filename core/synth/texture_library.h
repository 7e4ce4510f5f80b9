#pragma once

// Photo textures cut from real labelled street photos (LabelMeFacade layout: images/<stem>.jpg,
// labels/<stem>.png colour-coded, and a list of stems). Patches are the largest axis-aligned
// rectangles of an image whose pixels are (almost) all of one class: wall material (building
// pixels without windows), ground, vegetation, sky; windows are cut one by one (connected
// window regions that fill their bounding box). Whole façade photos are deliberately not used
// as wall textures: they are perspective views of a few metres of façade, and tiling them over
// a 30 m wall repeats windows in kaleidoscope patterns. The renderer instead lays out windows
// procedurally (so the window label is exact) and fills each one, and the wall between them,
// with real pixels. Only the stems of the list file given are read: callers pass the train
// split so validation photos never leak into synthetic training or test data.

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "core/base/status.h"

namespace citypose {

struct TexturePatch {
  // Mip levels, CV_32FC3 RGB in [0, 1] (display values), level 0 at full resolution; sampling
  // picks the level from the pixel footprint so far façades do not alias.
  std::vector<cv::Mat> levels;
  cv::Vec3f mean{0.5f, 0.5f, 0.5f};
};

struct SkyColours {
  cv::Vec3f zenith;   // RGB [0, 1], mean of the upper half of the sky pixels
  cv::Vec3f horizon;  // lower half
};

struct TextureLibrary {
  std::vector<TexturePatch> walls;    // façade material between windows
  std::vector<TexturePatch> windows;  // one window each, frame to frame
  std::vector<TexturePatch> grounds;
  std::vector<TexturePatch> vegetation;
  std::vector<TexturePatch> skies;
  std::vector<SkyColours> sky_colours;
  int images_read = 0;
  bool empty() const {
    return walls.empty() && windows.empty() && grounds.empty() && vegetation.empty() &&
           skies.empty();
  }
};

struct TextureLibraryOptions {
  std::string list_file = "train.txt";  // relative to the directory
  int grid_px = 16;                     // rectangle search granularity
  double purity = 0.97;                 // share of pixels of the patch's class
  int min_wall_side_px = 48;
  int min_window_side_px = 20;
  int max_windows_per_image = 12;
  int min_ground_side_px = 48;
  int min_vegetation_side_px = 48;
  int min_sky_side_px = 48;
  int max_images = 1000;
  bool IsValid(std::string* error) const;
};

StatusOr<TextureLibrary> LoadLabelMeFacadeTextures(const std::string& dir,
                                                   const TextureLibraryOptions& options = {});

// Bilinear sample with mirrored tiling at continuous pixel coordinates of level 0 (pixel
// centres at integers) and a footprint of `footprint_px` level-0 pixels.
cv::Vec3f SamplePatch(const TexturePatch& patch, double x, double y, double footprint_px);

}  // namespace citypose
