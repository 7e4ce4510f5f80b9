#include "core/synth/texture_library.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace citypose {
namespace {

// LabelMeFacade colours (README of the data set), BGR as cv::imread gives them.
enum LmfClass : uint8_t { kVarious, kBuilding, kCar, kDoor, kPavement, kRoad, kSky, kVeg, kWindow };

uint8_t LmfClassOf(const cv::Vec3b& bgr) {
  const int b = bgr[0], g = bgr[1], r = bgr[2];
  if (r == 128 && g == 0 && b == 0) return kBuilding;
  if (r == 128 && g == 0 && b == 128) return kCar;
  if (r == 128 && g == 128 && b == 0) return kDoor;
  if (r == 128 && g == 128 && b == 128) return kPavement;
  if (r == 128 && g == 64 && b == 0) return kRoad;
  if (r == 0 && g == 128 && b == 128) return kSky;
  if (r == 0 && g == 128 && b == 0) return kVeg;
  if (r == 0 && g == 0 && b == 128) return kWindow;
  return kVarious;
}

// Largest rectangle (on a grid) whose share of `good` pixels is >= purity and whose sides are
// >= min_side; good is CV_8UC1 0/1. Returns an empty rect when none.
cv::Rect LargestPureRect(const cv::Mat& good, int grid, double purity, int min_side) {
  cv::Mat integral;
  cv::integral(good, integral, CV_32S);
  const int nx = good.cols / grid;
  const int ny = good.rows / grid;
  cv::Rect best;
  int64_t best_area = 0;
  const int min_cells = std::max(1, (min_side + grid - 1) / grid);
  for (int x0 = 0; x0 < nx; ++x0) {
    for (int x1 = x0 + min_cells; x1 <= nx; ++x1) {
      for (int y0 = 0; y0 < ny; ++y0) {
        // Taller rectangles only get less pure from here on rarely; scan all for exactness.
        for (int y1 = ny; y1 >= y0 + min_cells; --y1) {
          const int64_t area = int64_t{x1 - x0} * (y1 - y0) * grid * grid;
          if (area <= best_area) break;  // shorter ones are smaller still
          const int ax = x0 * grid, bx = x1 * grid, ay = y0 * grid, by = y1 * grid;
          const int sum = integral.at<int>(by, bx) - integral.at<int>(ay, bx) -
                          integral.at<int>(by, ax) + integral.at<int>(ay, ax);
          const double aspect = static_cast<double>(bx - ax) / (by - ay);
          if (aspect > 4.0 || aspect < 0.25) continue;
          if (sum >= purity * static_cast<double>(area)) {
            best_area = area;
            best = cv::Rect(ax, ay, bx - ax, by - ay);
            break;
          }
        }
      }
    }
  }
  return best;
}

// Low large-scale structure: the grey image blurred at a few pixels varies little, and the
// colour is not dominated by green (ivy is labelled building in LabelMeFacade).
bool Homogeneous(const cv::Mat& bgr) {
  cv::Mat grey, blurred;
  cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
  grey.convertTo(grey, CV_32F, 1.0 / 255.0);
  cv::GaussianBlur(grey, blurred, cv::Size(0, 0), 5.0);
  cv::Scalar mean, sd;
  cv::meanStdDev(blurred, mean, sd);
  const cv::Scalar colour = cv::mean(bgr);
  const bool greenish = colour[1] > 1.08 * colour[2] && colour[1] > 1.08 * colour[0];
  return mean[0] > 0.08 && sd[0] / mean[0] < 0.12 && !greenish;
}

TexturePatch MakePatch(const cv::Mat& bgr, const cv::Rect& r) {
  TexturePatch p;
  cv::Mat rgb;
  cv::cvtColor(bgr(r), rgb, cv::COLOR_BGR2RGB);
  cv::Mat f;
  rgb.convertTo(f, CV_32FC3, 1.0 / 255.0);
  p.levels.push_back(f);
  while (p.levels.back().cols >= 16 && p.levels.back().rows >= 16 && p.levels.size() < 7) {
    cv::Mat down;
    cv::pyrDown(p.levels.back(), down);
    p.levels.push_back(down);
  }
  const cv::Scalar m = cv::mean(f);
  p.mean = cv::Vec3f(static_cast<float>(m[0]), static_cast<float>(m[1]), static_cast<float>(m[2]));
  return p;
}

inline double Mirror(double x, int n) {
  // Mirrored repeat with period 2n over continuous coordinates where pixel centres are at
  // integers: reflect about -0.5 and n - 0.5.
  const double period = 2.0 * n;
  double t = std::fmod(x + 0.5, period);
  if (t < 0) t += period;
  if (t >= n) t = period - t;
  return std::clamp(t - 0.5, 0.0, n - 1.0);
}

}  // namespace

bool TextureLibraryOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* m) {
    if (error != nullptr) *error = m;
    return false;
  };
  if (list_file.empty()) return fail("list_file is empty");
  if (grid_px < 4 || grid_px > 128) return fail("grid_px must be in [4, 128]");
  if (!(purity > 0.5 && purity <= 1.0)) return fail("purity must be in (0.5, 1]");
  if (min_wall_side_px < grid_px || min_ground_side_px < grid_px ||
      min_vegetation_side_px < grid_px || min_sky_side_px < grid_px) {
    return fail("minimum patch sides must be >= grid_px");
  }
  if (max_images < 1) return fail("max_images must be >= 1");
  if (min_window_side_px < 4 || max_windows_per_image < 0) return fail("bad window cut options");
  return true;
}

StatusOr<TextureLibrary> LoadLabelMeFacadeTextures(const std::string& dir,
                                                   const TextureLibraryOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) return InvalidArgumentError("TextureLibraryOptions: " + error);
  const std::filesystem::path root(dir);
  std::ifstream list(root / options.list_file);
  if (!list) return NotFoundError("no list file " + (root / options.list_file).string());
  TextureLibrary lib;
  std::string stem;
  while (std::getline(list, stem) && lib.images_read < options.max_images) {
    while (!stem.empty() && (stem.back() == '\r' || stem.back() == ' ')) stem.pop_back();
    if (stem.empty()) continue;
    const cv::Mat image =
        cv::imread((root / "images" / (stem + ".jpg")).string(), cv::IMREAD_COLOR);
    const cv::Mat colour_label =
        cv::imread((root / "labels" / (stem + ".png")).string(), cv::IMREAD_COLOR);
    if (image.empty() || colour_label.empty() || image.size() != colour_label.size()) continue;
    ++lib.images_read;
    cv::Mat classes(image.size(), CV_8UC1);
    for (int y = 0; y < image.rows; ++y) {
      for (int x = 0; x < image.cols; ++x) {
        classes.at<uint8_t>(y, x) = LmfClassOf(colour_label.at<cv::Vec3b>(y, x));
      }
    }
    auto mask_of = [&classes](std::initializer_list<uint8_t> wanted) {
      cv::Mat m(classes.size(), CV_8UC1, cv::Scalar(0));
      for (int y = 0; y < classes.rows; ++y) {
        for (int x = 0; x < classes.cols; ++x) {
          const uint8_t c = classes.at<uint8_t>(y, x);
          for (uint8_t w : wanted) {
            if (c == w) m.at<uint8_t>(y, x) = 1;
          }
        }
      }
      return m;
    };
    // Wall material: building pixels only (no window, no door), up to two patches a photo.
    cv::Mat wall = mask_of({kBuilding});
    for (int k = 0; k < 3; ++k) {
      const cv::Rect r =
          LargestPureRect(wall, options.grid_px, options.purity, options.min_wall_side_px);
      if (r.empty()) break;
      wall(r).setTo(0);
      // Tiled over whole walls, only plain material works (plaster, brick, stone); ornament,
      // ivy or signs repeated every metre read as wallpaper.
      if (!Homogeneous(image(r))) continue;
      lib.walls.push_back(MakePatch(image, r));
    }
    // Windows: connected window regions that are nearly rectangular (not merged with their
    // neighbours, not cut by the image border).
    {
      cv::Mat labels, stats, centroids;
      const int n =
          cv::connectedComponentsWithStats(mask_of({kWindow}), labels, stats, centroids, 8);
      int cut = 0;
      for (int c = 1; c < n && cut < options.max_windows_per_image; ++c) {
        const cv::Rect r(stats.at<int>(c, cv::CC_STAT_LEFT), stats.at<int>(c, cv::CC_STAT_TOP),
                         stats.at<int>(c, cv::CC_STAT_WIDTH), stats.at<int>(c, cv::CC_STAT_HEIGHT));
        const int area = stats.at<int>(c, cv::CC_STAT_AREA);
        if (r.width < options.min_window_side_px || r.height < options.min_window_side_px) continue;
        if (r.x == 0 || r.y == 0 || r.x + r.width >= image.cols || r.y + r.height >= image.rows)
          continue;
        const double aspect = static_cast<double>(r.width) / r.height;
        if (aspect < 0.25 || aspect > 2.5) continue;
        if (area < 0.88 * r.area()) continue;
        lib.windows.push_back(MakePatch(image, r));
        ++cut;
      }
    }
    const cv::Rect g = LargestPureRect(mask_of({kRoad, kPavement}), options.grid_px, options.purity,
                                       options.min_ground_side_px);
    if (!g.empty()) lib.grounds.push_back(MakePatch(image, g));
    const cv::Rect v = LargestPureRect(mask_of({kVeg}), options.grid_px, options.purity,
                                       options.min_vegetation_side_px);
    if (!v.empty()) lib.vegetation.push_back(MakePatch(image, v));
    const cv::Mat sky = mask_of({kSky});
    const cv::Rect s =
        LargestPureRect(sky, options.grid_px, options.purity, options.min_sky_side_px);
    if (!s.empty()) lib.skies.push_back(MakePatch(image, s));
    // Sky colours: mean of the sky pixels above and below their median row.
    std::vector<int> rows;
    for (int y = 0; y < sky.rows; ++y) {
      for (int x = 0; x < sky.cols; x += 4) {
        if (sky.at<uint8_t>(y, x)) rows.push_back(y);
      }
    }
    if (rows.size() > 200) {
      const int median = rows[rows.size() / 2];
      cv::Vec3d up(0, 0, 0), down(0, 0, 0);
      double nu = 0, nd = 0;
      for (int y = 0; y < sky.rows; ++y) {
        for (int x = 0; x < sky.cols; x += 2) {
          if (!sky.at<uint8_t>(y, x)) continue;
          const cv::Vec3b p = image.at<cv::Vec3b>(y, x);
          const cv::Vec3d rgb(p[2] / 255.0, p[1] / 255.0, p[0] / 255.0);
          if (y < median) {
            up += rgb;
            nu += 1;
          } else {
            down += rgb;
            nd += 1;
          }
        }
      }
      if (nu > 0 && nd > 0) {
        lib.sky_colours.push_back({cv::Vec3f(up * (1.0 / nu)), cv::Vec3f(down * (1.0 / nd))});
      }
    }
  }
  if (lib.images_read == 0) return NotFoundError("no readable image/label pairs under " + dir);
  return lib;
}

cv::Vec3f SamplePatch(const TexturePatch& patch, double x, double y, double footprint_px) {
  const int level = std::clamp(static_cast<int>(std::floor(std::log2(std::max(1.0, footprint_px)))),
                               0, static_cast<int>(patch.levels.size()) - 1);
  const cv::Mat& m = patch.levels[level];
  const double s = std::ldexp(1.0, -level);
  // Level l pixel centre j covers level-0 continuous coordinate (j + 0.5) * 2^l - 0.5.
  const double lx = Mirror((x + 0.5) * s - 0.5, m.cols);
  const double ly = Mirror((y + 0.5) * s - 0.5, m.rows);
  const int x0 = static_cast<int>(lx), y0 = static_cast<int>(ly);
  const int x1 = std::min(x0 + 1, m.cols - 1), y1 = std::min(y0 + 1, m.rows - 1);
  const float fx = static_cast<float>(lx - x0), fy = static_cast<float>(ly - y0);
  const cv::Vec3f a = m.at<cv::Vec3f>(y0, x0) * (1 - fx) + m.at<cv::Vec3f>(y0, x1) * fx;
  const cv::Vec3f b = m.at<cv::Vec3f>(y1, x0) * (1 - fx) + m.at<cv::Vec3f>(y1, x1) * fx;
  return a * (1 - fy) + b * fy;
}

}  // namespace citypose
