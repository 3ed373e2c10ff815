#pragma once
/// @file
/// @brief Point clouds as PLY files (binary little-endian or ASCII) that MeshLab and CloudCompare
/// open: vertices with float x, y, z, optional grey value (written as red = green = blue, uchar)
/// and optional per-point float standard deviations of the triangulation.
///
/// Needs only the standard library. Files are written atomically (AtomicFileWriter).

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "f6d/core/atomic_file.hpp"
#include "f6d/core/error.hpp"

namespace f6d::io {

/// One vertex of a PLY cloud.
struct PlyPoint {
  Eigen::Vector3f p;              ///< position (metres)
  std::uint8_t grey = 0;          ///< intensity, written as an RGB colour
  float sigma_z = 0.f;            ///< standard deviation of depth (written when PlyOptions::sigma)
  std::uint8_t confidence = 255;  ///< of the disparity, 0..255 (PlyOptions::confidence)
};

struct PlyOptions {
  bool binary = true;       ///< binary_little_endian (compact) or ascii
  bool grey = true;         ///< write red/green/blue from PlyPoint::grey
  bool sigma = false;       ///< write a float property "sigma_z"
  bool confidence = false;  ///< write a uchar property "confidence"
  std::string comment = "written by fisheye6d";
};

/// Writes `points` to `path`. Throws IoError naming the file when it cannot be written; never
/// leaves a partial file.
inline void writePly(const std::string& path, const std::vector<PlyPoint>& points,
                     const PlyOptions& opt = {}) {
  AtomicFileWriter file(path, true);
  std::ostream& os = file.stream();
  os << "ply\nformat " << (opt.binary ? "binary_little_endian" : "ascii") << " 1.0\n";
  if (!opt.comment.empty()) os << "comment " << opt.comment << "\n";
  os << "element vertex " << points.size() << "\n"
     << "property float x\nproperty float y\nproperty float z\n";
  if (opt.grey) os << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (opt.sigma) os << "property float sigma_z\n";
  if (opt.confidence) os << "property uchar confidence\n";
  os << "end_header\n";
  if (opt.binary) {
    static_assert(sizeof(float) == 4, "PLY floats are 32-bit");
    const std::uint16_t probe = 1;
    std::uint8_t first;
    std::memcpy(&first, &probe, 1);
    require<IoError>(first == 1, "writePly '", path, "': big-endian hosts are not supported");
    std::vector<char> buf;
    const std::size_t rec =
        12 + (opt.grey ? 3 : 0) + (opt.sigma ? 4 : 0) + (opt.confidence ? 1 : 0);
    buf.resize(rec * points.size());
    char* w = buf.data();
    for (const PlyPoint& q : points) {
      std::memcpy(w, q.p.data(), 12);
      w += 12;
      if (opt.grey) {
        w[0] = w[1] = w[2] = static_cast<char>(q.grey);
        w += 3;
      }
      if (opt.sigma) {
        std::memcpy(w, &q.sigma_z, 4);
        w += 4;
      }
      if (opt.confidence) *w++ = static_cast<char>(q.confidence);
    }
    file.write(buf.data(), buf.size());
  } else {
    os.precision(7);
    for (const PlyPoint& q : points) {
      os << q.p.x() << ' ' << q.p.y() << ' ' << q.p.z();
      if (opt.grey) {
        const int g = q.grey;
        os << ' ' << g << ' ' << g << ' ' << g;
      }
      if (opt.sigma) os << ' ' << q.sigma_z;
      if (opt.confidence) os << ' ' << int(q.confidence);
      os << '\n';
    }
  }
  file.commit();
}

}  // namespace f6d::io
