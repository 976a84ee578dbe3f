#pragma once
// The body the KDSM is built around (DESIGN.md §1): a skeleton, its T-pose surface mesh
// with up to kBodyInfluences weighted joints per vertex, and any animations it came with,
// read as poses. Metres, model frame: Y up, the character faces +Z.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "body/skeleton.h"

namespace kdsm::body {

inline constexpr uint32_t kBodyInfluences = 8;

struct BodyMesh {
  std::vector<float> vertices;    // #V×3 rest (T-pose) positions, metres
  std::vector<uint32_t> triangles;  // #F×3 vertex indices, counter-clockwise seen from outside
  std::vector<uint32_t> joints;   // #V×8 joint indices (unused slots: joint 0, weight 0)
  std::vector<float> weights;     // #V×8, rows sum to 1, sorted by decreasing weight
  std::vector<float> texcoords;   // #V×2 texture coordinates (glTF TEXCOORD_0), or empty
                                  // when the body has none (Method 2 then frames by tangents)
  std::vector<float> tangents;    // #V×3 a smooth rest tangent field for Method 2's frames
                                  // where there are no texture coordinates
                                  // (embed::framed_body_mesh), or empty

  size_t num_vertices() const { return vertices.size() / 3; }
  size_t num_triangles() const { return triangles.size() / 3; }
};

// One source mesh piece (a glTF primitive, the mannequin's surface) inside BodyMesh.
struct BodyPiece {
  std::string name;
  uint32_t first_vertex = 0, num_vertices = 0;
  uint32_t first_triangle = 0, num_triangles = 0;
};

struct Animation {
  std::string name;
  std::vector<double> times;  // seconds, one per frame
  std::vector<Pose> frames;
};

struct Body {
  std::string source;  // file it came from, or "mannequin"
  Skeleton skeleton;
  BodyMesh mesh;
  std::vector<BodyPiece> pieces;
  std::vector<Animation> animations;
};

// Axis-aligned bounds of the rest mesh: {min x, min y, min z, max x, max y, max z}.
std::array<float, 6> bounds(const BodyMesh& mesh);

}  // namespace kdsm::body
