#pragma once
// Pictures of simulations shared by `kdsm sample --gt` and `kdsm simulate`.
#include <filesystem>
#include <span>
#include <utility>
#include <vector>

namespace kdsm::cli {

// Frames side by side, each its body (grey) and cloth (blue), 0.8 m apart along x, seen
// from the front: (body #B×3 over body_triangles, cloth #V×3 over cloth_triangles).
void write_frame_strip(const std::filesystem::path& path, std::span<const uint32_t> body_triangles,
                       std::span<const uint32_t> cloth_triangles,
                       const std::vector<std::pair<std::vector<float>, std::vector<float>>>& frames);

}  // namespace kdsm::cli
