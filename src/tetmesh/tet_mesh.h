#pragma once
// A tetrahedral mesh with quality statistics. Metres.
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace kdsm::tetmesh {

struct TetMesh {
  std::vector<float> vertices;  // #V×3 rest positions, metres
  std::vector<uint32_t> tets;   // #T×4, positively oriented (det[b−a, c−a, d−a] > 0)
  std::vector<uint8_t> levels;  // #T: refinement level of the red tet it came from
  std::vector<uint8_t> green;   // #T: 1 for a green (closure) tet

  size_t num_vertices() const { return vertices.size() / 3; }
  size_t num_tets() const { return tets.size() / 4; }
};

struct TetQuality {
  double min_dihedral_deg = 0, max_dihedral_deg = 0;
  double min_volume = 0, max_volume = 0;  // m³
  double min_edge = 0, max_edge = 0;      // m
  size_t inverted = 0;                    // tets with volume ≤ 0
};

// Signed volume of tet t (m³).
double tet_volume(const TetMesh& mesh, size_t t);
// The six dihedral angles of tet t, degrees.
std::array<double, 6> dihedral_angles(const TetMesh& mesh, size_t t);
TetQuality quality(const TetMesh& mesh);

}  // namespace kdsm::tetmesh
