// fields.h5: the averaged continuum fields of a run (SPEC.md, "A run directory").
//
// Layout: root attributes with the settings every frame shares (`kernel`, `spatial_width`,
// `temporal_width`, `sample_interval`, `azimuthal_samples`, `symmetric_two_point`,
// `grid_spacing`); `/grid/r` (nr), `/grid/z` (nz); `/frames/NNNNNN/` (6 digits, in order of
// writing) with attributes `time`, `discharge_time`, `kernel` (string), `spatial_width`,
// `temporal_width`, and the extras `requested_time` (the averaging.times entry),
// `sample_interval`, `samples` (snapshots in the time integral), `complete` (1, or 0 when the
// window was cut: by the end of the run, by the start of the discharge, or by snapshots
// missing on a replay) and `fields` (the names of the datasets below, comma-separated);
// datasets, only those present: `density` (nz x nr), `velocity`, `angular_velocity`,
// `spin_supply` (nz x nr x 3), `stress`, `stress_kinetic`, `stress_contact`, `stress_wall`,
// `couple_stress`, `couple_stress_kinetic`, `couple_stress_contact`, `couple_stress_wall`
// (nz x nr x 3 x 3); vectors and tensors in the cylindrical basis (r, theta, z), tensors
// row-major. Units: analysis/fields.hpp.
//
// Crash safety as snapshots.h5 (snapshot_h5.hpp): one frame per open-append-close, /frames a
// compact group preallocated for kPreallocatedFrames links, and a last frame left partly written
// by a killed process is not listed. The file is created under another name and renamed into
// place, so it is never seen half made. Every function waits up to 10 s for another's lock.
#pragma once

#include <string>
#include <vector>

#include "analysis/fields.hpp"

namespace hopper {

// What a frame's attributes say beyond its FieldFrame.
struct FrameAttributes {
  std::string kernel = "sb";   // kernel_name()
  double spatial_width = 0;    // L_p [d]
  double temporal_width = 0;   // L_t [sqrt(d/g)]
  double sample_interval = 0;  // [sqrt(d/g)]
  double requested_time = 0;   // the averaging.times entry (discharge time) [sqrt(d/g)]
  int samples = 0;             // snapshots in the time integral
  bool complete = true;        // every sample of the window was there
};

// The settings written as root attributes (those every frame of one file shares).
struct FieldsFileAttributes {
  std::string kernel = "sb";
  double spatial_width = 0, temporal_width = 0, sample_interval = 0;
  int azimuthal_samples = 0;
  bool symmetric_two_point = false;
  double grid_spacing = 0;
};

class FieldsWriter {
 public:
  // Creates (truncates) the file with /grid/r, /grid/z and an empty /frames. Throws
  // std::runtime_error naming the file.
  FieldsWriter(std::string path, const std::vector<double>& r, const std::vector<double>& z,
               const FieldsFileAttributes& attributes);
  // Continues an existing file after its first `keep` frames, the others removed (a resumed
  // run). Throws std::runtime_error naming the file when it has fewer.
  static FieldsWriter reopen(std::string path, int keep);
  // Appends one frame as the next /frames/NNNNNN; opens and closes the file. The frame's grid
  // must be the file's; every array present must have its full size (nz*nr, nz*nr*3, nz*nr*9).
  void append(const FieldFrame& frame, const FrameAttributes& attributes);
  int count() const { return count_; }
  const std::string& path() const { return path_; }

 private:
  FieldsWriter() = default;
  std::string path_;
  std::size_t nr_ = 0, nz_ = 0;
  int count_ = 0;
};

struct FieldFrameInfo {
  std::string key;  // "000001"
  double time = 0, discharge_time = 0, requested_time = 0;
  bool complete = true;
};

struct StoredFieldFrame {
  FieldFrame frame;  // r, z from /grid; `present` from the datasets found
  FrameAttributes attributes;
};

// The grid of a fields file: {r, z}.
struct FieldsGrid {
  std::vector<double> r, z;
};
FieldsGrid read_fields_grid(const std::string& path);
// The frames in key order (a last one left incomplete by a killed writer left out). Throws
// std::runtime_error naming the file when it is missing or not a fields file.
std::vector<FieldFrameInfo> list_field_frames(const std::string& path);
// One frame by key ("000001"). Throws std::runtime_error naming the file and key. With `only`,
// just the datasets of those fields (their parts left out).
StoredFieldFrame read_field_frame(const std::string& path, const std::string& key,
                                  const FieldSelection* only = nullptr);

// One grid point of every frame (`hopper probe`, GET /api/runs/{id}/probe): each dataset's
// components at (iz, ir), read by a hyperslab selection of that point alone, so that the cost
// does not grow with the grid. Vectors (r, theta, z), tensors row-major in (r, theta, z).
struct FieldPointValues {
  std::string name;            // the dataset: "density", "velocity", "stress_kinetic", ...
  std::vector<double> values;  // 1, 3 or 9 components
};
struct FieldPointFrame {
  FieldFrameInfo info;  // key, time, discharge_time, requested_time, complete
  std::vector<FieldPointValues> fields;  // in the order of the layout above, those present
};
struct FieldPointSeries {
  std::size_t ir = 0, iz = 0;
  double r = 0, z = 0;  // the grid point's coordinates [d]
  std::vector<FieldPointFrame> frames;  // in key order, as list_field_frames
};
// Throws std::runtime_error naming the file when it cannot be read or (ir, iz) is off its grid.
FieldPointSeries read_field_point(const std::string& path, std::size_t ir, std::size_t iz);

}  // namespace hopper
