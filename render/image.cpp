#include "render/image.hpp"

#include <vtkImageData.h>
#include <vtkPNGReader.h>
#include <vtkPNGWriter.h>
#include <vtkPointData.h>
#include <vtkSmartPointer.h>
#include <vtkUnsignedCharArray.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <sstream>
#include <stdexcept>
#include <system_error>
#include <thread>

namespace hopper {

std::array<int, 2> PlotFrame::to_pixel(double x, double z) const {
  // Display coordinates (origin bottom left) of the world point, then the pixel containing it.
  const double dx = 0.5 * width + (x - center_x) / world_per_pixel;
  const double dy = 0.5 * height + (z - center_z) / world_per_pixel;
  return {static_cast<int>(std::floor(dx)), static_cast<int>(std::floor(height - dy))};
}

std::array<std::uint8_t, 3> Image::pixel(int column, int row) const {
  if (column < 0 || row < 0 || column >= width || row >= height) {
    throw std::out_of_range("pixel (" + std::to_string(column) + ", " + std::to_string(row) +
                            ") outside a " + std::to_string(width) + " x " +
                            std::to_string(height) + " image");
  }
  const std::size_t k = (static_cast<std::size_t>(row) * static_cast<std::size_t>(width) +
                         static_cast<std::size_t>(column)) * 3;
  return {rgb[k], rgb[k + 1], rgb[k + 2]};
}

void write_png(const Image& image, const std::string& path) {
  namespace fs = std::filesystem;
  if (image.rgb.size() != static_cast<std::size_t>(image.width) * image.height * 3) {
    throw std::runtime_error(path + ": image buffer does not match its size");
  }
  auto data = vtkSmartPointer<vtkImageData>::New();
  data->SetDimensions(image.width, image.height, 1);
  data->AllocateScalars(VTK_UNSIGNED_CHAR, 3);
  auto* dst = static_cast<unsigned char*>(data->GetScalarPointer());
  const std::size_t row = static_cast<std::size_t>(image.width) * 3;
  for (int y = 0; y < image.height; ++y) {
    std::copy_n(image.rgb.data() + static_cast<std::size_t>(image.height - 1 - y) * row, row,
                dst + static_cast<std::size_t>(y) * row);
  }
  const fs::path target(path);
  if (target.has_parent_path()) fs::create_directories(target.parent_path());
  std::ostringstream unique;
  unique << path << ".tmp." << std::hash<std::thread::id>{}(std::this_thread::get_id()) << ".png";
  const std::string tmp = unique.str();
  auto writer = vtkSmartPointer<vtkPNGWriter>::New();
  writer->SetInputData(data);
  writer->SetFileName(tmp.c_str());
  writer->Write();
  if (writer->GetErrorCode() != 0 || !fs::exists(tmp)) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw std::runtime_error(path + ": could not write the PNG");
  }
  fs::rename(tmp, target);
}

Image read_png(const std::string& path) {
  auto reader = vtkSmartPointer<vtkPNGReader>::New();
  if (!std::filesystem::exists(path) || !reader->CanReadFile(path.c_str())) {
    throw std::runtime_error(path + ": not a readable PNG");
  }
  reader->SetFileName(path.c_str());
  reader->Update();
  vtkImageData* data = reader->GetOutput();
  int dims[3];
  data->GetDimensions(dims);
  const int comps = data->GetNumberOfScalarComponents();
  if (data->GetScalarType() != VTK_UNSIGNED_CHAR || comps < 3) {
    throw std::runtime_error(path + ": not an 8-bit RGB PNG");
  }
  Image out;
  out.width = dims[0];
  out.height = dims[1];
  out.rgb.resize(static_cast<std::size_t>(out.width) * out.height * 3);
  const auto* src = static_cast<const unsigned char*>(data->GetScalarPointer());
  for (int y = 0; y < out.height; ++y) {
    for (int x = 0; x < out.width; ++x) {
      const std::size_t s = (static_cast<std::size_t>(y) * out.width + x) * comps;
      const std::size_t d =
          (static_cast<std::size_t>(out.height - 1 - y) * out.width + x) * 3;
      std::copy_n(src + s, 3, out.rgb.data() + d);
    }
  }
  return out;
}

}  // namespace hopper
