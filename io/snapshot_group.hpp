// The pieces of snapshots.h5's format that other HDF5 files of a run reuse (checkpoint.h5
// stores the averaging's pending samples as snapshot groups): a snapshot as one group, and
// datasets of rows. Only io/ includes this (it needs HDF5's C++ API).
#pragma once

#include <H5Cpp.h>

#include <Eigen/Core>
#include <string>
#include <vector>

#include "sim/snapshot.hpp"

namespace hopper {

// Where a read is, for messages: the file and the object ("/snapshots/000003").
struct Place {
  const std::string& path;
  std::string object;
};

// `rows` x `cols` values at `data` (cols 1: a 1-d dataset of `rows`); integer datasets of many
// rows chunked and compressed (snapshot_h5.cpp says why).
void write_dataset(H5::Group& g, const char* name, const H5::PredType& file_type,
                   const H5::PredType& mem_type, const void* data, hsize_t rows, hsize_t cols);
void write_vectors(H5::Group& g, const char* name, const std::vector<Eigen::Vector3d>& v);
// Reads a `rows` x `cols` dataset (cols 1: 1-d) into `out`, resized to its rows (`rows` >= 0:
// must have that many). T is a scalar for cols 1 and Eigen::Vector3d for cols 3. Throws
// std::runtime_error naming the file and dataset.
template <class T>
void read_dataset(const H5::Group& g, const Place& at, const char* name,
                  const H5::PredType& mem_type, hsize_t cols, std::vector<T>& out,
                  long long rows = -1);

// A snapshot as the group parent/name (the layout of /snapshots/NNNNNN), and back.
void write_snapshot_group(H5::Group& parent, const std::string& name, const Snapshot& s);
Snapshot read_snapshot_group(const H5::Group& g, const Place& at);

}  // namespace hopper
