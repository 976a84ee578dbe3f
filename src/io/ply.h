#pragma once
// Binary little-endian PLY point clouds (ParaView, MeshLab, Blender open them).
#include <cstdint>
#include <filesystem>
#include <span>

namespace kdsm::io {

// points: #P×3 floats, metres. Written atomically.
void write_ply_points(const std::filesystem::path& path, std::span<const float> points);

// vertices: #V×3 floats, metres; triangles: #F×3 indices. Written atomically.
void write_ply_mesh(const std::filesystem::path& path, std::span<const float> vertices,
                    std::span<const uint32_t> triangles);

}  // namespace kdsm::io
