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

}  // namespace kdsm::io
