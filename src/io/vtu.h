#pragma once
// VTK XML unstructured grids (.vtu, ParaView) of tetrahedra, and TetGen .node/.ele files.
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace kdsm::io {

struct VtuArray {
  std::string name;
  std::vector<double> values;  // one per point or per cell
};

// vertices #V×3 (metres), tets #T×4. Written atomically (ASCII XML).
void write_vtu(const std::filesystem::path& path, std::span<const float> vertices,
               std::span<const uint32_t> tets, const std::vector<VtuArray>& point_data,
               const std::vector<VtuArray>& cell_data);

// prefix.node and prefix.ele, 0-based, as TetGen reads and writes them.
void write_tetgen(const std::filesystem::path& prefix, std::span<const float> vertices,
                  std::span<const uint32_t> tets);

}  // namespace kdsm::io
