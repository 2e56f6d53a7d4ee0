// NumPy .npy files (format versions 1-3; little-endian float32 / float64 / int64 / uint16, C order): what
// scripts/da3_predict.py writes with numpy.save and the da3 backend reads. No dependency beyond the standard
// library. ROS-free.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "uni_nav/mcap/status.h"

namespace uni_nav {
namespace trajectory {

struct NpyArray {
  std::vector<size_t> shape;
  std::vector<double> data;  ///< row-major (C order), converted to double
  std::string dtype;         ///< as stored: "<f4", "<f8", "<i8", "<u2", ...
  size_t size() const;
};

/// Reads a .npy file. kIoError when it cannot be read, kInvalidRecord (naming the file and the problem) for a bad
/// magic, header, dtype (big-endian, objects, Fortran order) or a data size that does not match the shape.
mcap::Status readNpy(const std::string& path, NpyArray* out);

/// Writes float32 data of that shape (version 1.0 header), via `path`.partial and a rename.
mcap::Status writeNpy(const std::string& path, const std::vector<size_t>& shape, const float* data);

}  // namespace trajectory
}  // namespace uni_nav
