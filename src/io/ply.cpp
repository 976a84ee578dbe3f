#include "io/ply.h"

#include <string>

#include "io/atomic_file.h"

namespace kdsm::io {

void write_ply_points(const std::filesystem::path& path, std::span<const float> points) {
  write_atomically(path, [&](std::ostream& out) {
    out << "ply\nformat binary_little_endian 1.0\ncomment kdsm\nelement vertex "
        << points.size() / 3 << "\nproperty float x\nproperty float y\nproperty float z\n"
        << "end_header\n";
    out.write(reinterpret_cast<const char*>(points.data()),
              std::streamsize(points.size() / 3 * 3 * sizeof(float)));
  });
}

void write_ply_mesh(const std::filesystem::path& path, std::span<const float> vertices,
                    std::span<const uint32_t> triangles) {
  write_atomically(path, [&](std::ostream& out) {
    out << "ply\nformat binary_little_endian 1.0\ncomment kdsm\nelement vertex "
        << vertices.size() / 3 << "\nproperty float x\nproperty float y\nproperty float z\n"
        << "element face " << triangles.size() / 3 << "\nproperty list uchar uint vertex_indices\n"
        << "end_header\n";
    out.write(reinterpret_cast<const char*>(vertices.data()),
              std::streamsize(vertices.size() / 3 * 3 * sizeof(float)));
    for (size_t f = 0; f + 2 < triangles.size(); f += 3) {
      const char three = 3;
      out.write(&three, 1);
      out.write(reinterpret_cast<const char*>(&triangles[f]), 3 * sizeof(uint32_t));
    }
  });
}

}  // namespace kdsm::io
