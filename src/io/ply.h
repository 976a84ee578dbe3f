#pragma once
// Binary little-endian PLY point clouds (ParaView, MeshLab, Blender open them).
#include <filesystem>
#include <span>

namespace kdsm::io {

// points: #P×3 floats, metres. Written atomically.
void write_ply_points(const std::filesystem::path& path, std::span<const float> points);

}  // namespace kdsm::io
