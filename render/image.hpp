// A rendered image in memory, and where its world coordinates fall on it. VTK-free, so that the
// run, the service and the tests can hold images without VTK's headers.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace hopper {

// The map from the drawing plane to pixels of an image whose camera looks along +y at the
// plane y = 0 with z upward (parallel projection, equal scale on both axes): world x to the
// right, world z up. Pixel columns count from the left, rows from the top, as in the PNG.
struct PlotFrame {
  int width = 0, height = 0;         // [pixels]
  double x_min = 0, x_max = 0;       // the world box drawn, with its axes [d]
  double z_min = 0, z_max = 0;       // [d]
  double center_x = 0, center_z = 0; // world point at the image centre [d]
  double world_per_pixel = 1;        // [d / pixel]
  // Pixel (column, row) whose centre is nearest the world point (x, z), possibly outside.
  std::array<int, 2> to_pixel(double x, double z) const;
  // Pixels per d.
  double scale() const { return 1.0 / world_per_pixel; }
};

struct Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;  // width * height * 3, rows from the top
  PlotFrame frame;                // empty (width 0) for charts
  std::array<std::uint8_t, 3> pixel(int column, int row) const;
};

// Writes a PNG (RGB, 8 bits) atomically: PATH.tmp.UNIQUE, then rename over PATH. Throws
// std::runtime_error naming the file.
void write_png(const Image& image, const std::string& path);
// Reads a PNG written by write_png (or any 8-bit RGB/RGBA PNG). Throws std::runtime_error.
Image read_png(const std::string& path);

}  // namespace hopper
