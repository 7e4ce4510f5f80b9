#pragma once

// A tiny city for the service tests, written by the tests themselves: a 3 x 3 grid of
// buildings around (kCenterLat, kCenterLon) -- the same place as the shipped demo city and
// the proto/examples requests, so the README's curl examples work against either map.

#include <cmath>
#include <fstream>
#include <numbers>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

namespace citypose::testing {

inline constexpr double kCenterLat = 47.0;
inline constexpr double kCenterLon = 8.0;

// Writes an OSM XML file with nine 24 m x 18 m buildings on a 50 m grid, heights 9-30 m.
inline void WriteTestCityOsm(const std::string& path) {
  const double m_per_deg_lat = 111'320.0;
  const double m_per_deg_lon = 111'320.0 * std::cos(kCenterLat * std::numbers::pi / 180.0);
  std::ofstream out(path);
  out << "<?xml version='1.0' encoding='UTF-8'?>\n<osm version=\"0.6\" generator=\"citypose-test\">\n";
  int node = 1;
  std::string ways;
  int way = 1000;
  for (int row = -1; row <= 1; ++row) {
    for (int col = -1; col <= 1; ++col) {
      const double cx = col * 50.0 + 20.0, cy = row * 50.0 + 20.0;  // the centre is a street
      const double xs[4] = {cx - 12, cx + 12, cx + 12, cx - 12};
      const double ys[4] = {cy - 9, cy - 9, cy + 9, cy + 9};
      const int first = node;
      for (int k = 0; k < 4; ++k) {
        char line[160];
        std::snprintf(line, sizeof(line), "  <node id=\"%d\" version=\"1\" lat=\"%.9f\" lon=\"%.9f\"/>\n",
                      node++, kCenterLat + ys[k] / m_per_deg_lat, kCenterLon + xs[k] / m_per_deg_lon);
        out << line;
      }
      ways += "  <way id=\"" + std::to_string(way++) + "\" version=\"1\">\n";
      for (int k = 0; k < 5; ++k) ways += "    <nd ref=\"" + std::to_string(first + k % 4) + "\"/>\n";
      ways += "    <tag k=\"building\" v=\"yes\"/>\n    <tag k=\"height\" v=\"" +
              std::to_string(9 + 3 * ((row + 1) * 3 + col + 1) % 22) + "\"/>\n  </way>\n";
    }
  }
  out << ways << "</osm>\n";
}

// A photo-like image: sky above, a facade with vertical and horizontal edges below.
inline std::string TestPhoto(int width, int height, const std::string& ext) {
  cv::Mat image(height, width, CV_8UC3, cv::Scalar(200, 170, 140));
  cv::rectangle(image, {0, height / 3}, {width, height}, {90, 100, 120}, -1);
  for (int x = width / 10; x < width; x += width / 6) {
    cv::rectangle(image, {x, height / 2}, {x + width / 14, height / 2 + height / 8}, {30, 30, 40}, -1);
  }
  std::vector<uchar> buffer;
  cv::imencode(ext, image, buffer);
  return std::string(buffer.begin(), buffer.end());
}

}  // namespace citypose::testing
