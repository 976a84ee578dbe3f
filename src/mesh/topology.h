#pragma once
// The connectivity of a cloth surface (issue 21: OpenMesh where topology is needed): the
// triangles are handed to OpenMesh's half-edge mesh, and the stages read what they need off
// it — the edges with the vertices opposite them (stretch links, dihedral pairs, cotangent
// weights), every triangle corner's edge, one-rings, the boundary and its loops.
//
// OpenMesh takes a triangle only where the surface stays an oriented 2-manifold with
// boundary: a triangle repeating a vertex, an edge of a third triangle, two triangles that
// run an edge the same way (facing opposite sides), or a vertex whose triangles would not
// close into fans is refused, and the constructor says which and where. A vertex where two
// fans touch (a bowtie) is taken, but has two boundary loops through it: boundary_loops()
// refuses it.
//
// Everything is returned in a fixed order that does not depend on OpenMesh's internals:
// edges sorted by (a, b) with a < b, one-rings ascending, loops by their smallest vertex.
// The body's meshes do not go through here: a glTF body is made of pieces that cross and
// split along seams (sim/collision_body.h welds them and keeps a piece OpenMesh refuses
// whole), so the body's stages keep index-based adjacency that any triangle soup has.
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace kdsm::mesh {

inline constexpr uint32_t kNone = UINT32_MAX;

struct Edge {
  uint32_t a, b;         // a < b
  uint32_t face[2];      // its triangles, ascending; face[1] = kNone on the boundary
  uint32_t opposite[2];  // the vertex opposite the edge in face[0] and face[1] (or kNone)
  bool boundary() const { return face[1] == kNone; }
};

class Topology {
 public:
  // Triangles #F×3 over `num_vertices` vertices. Throws kdsm::Error (`stage`, kInput),
  // its message starting "`what`: ", for an index out of range or a triangle OpenMesh
  // refuses (above), naming the triangle and the edge or vertex.
  Topology(std::span<const uint32_t> triangles, size_t num_vertices, const std::string& stage,
           const std::string& what);
  ~Topology();
  Topology(Topology&&) noexcept;
  Topology& operator=(Topology&&) noexcept;

  size_t num_vertices() const { return boundary_.size(); }
  const std::vector<Edge>& edges() const { return edges_; }
  // Whether vertices u and v share an edge.
  bool has_edge(uint32_t u, uint32_t v) const;
  // Corner 3f + k's edge, tri[k] → tri[(k + 1) % 3], as an index into edges().
  const std::vector<uint32_t>& corner_edges() const { return corner_edges_; }
  // 1 for a vertex on the boundary (an end of a boundary edge).
  const std::vector<uint8_t>& boundary_vertices() const { return boundary_; }
  // Each vertex's neighbours along edges, ascending (empty for an unused vertex).
  std::vector<std::vector<uint32_t>> neighbours() const;
  // The boundary as closed vertex loops, each running the way its triangles run their
  // edges and starting at its smallest vertex; loops in the order of those vertices.
  // Throws kdsm::Error (stage, kInput) where a vertex is on two loops.
  std::vector<std::vector<uint32_t>> boundary_loops() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;  // the OpenMesh mesh
  std::string stage_, what_;
  std::vector<Edge> edges_;
  std::vector<uint32_t> corner_edges_;
  std::vector<uint8_t> boundary_;
};

}  // namespace kdsm::mesh
