// The cloth's connectivity through OpenMesh's half-edge mesh (topology.h).
#include "mesh/topology.h"

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Core/System/omstream.hh>
#include <algorithm>
#include <map>
#include <tuple>

#include "base/error.h"

namespace kdsm::mesh {

struct Topology::Impl {
  OpenMesh::TriMesh_ArrayKernelT<> mesh;
};

namespace {

std::string triple(const uint32_t* t) {
  return "(" + std::to_string(t[0]) + ", " + std::to_string(t[1]) + ", " + std::to_string(t[2]) + ")";
}

// Why OpenMesh refused triangle f (its add_face says only "complex edge" or "complex
// vertex", on a stream we keep quiet): found by looking at the triangles and at what the
// mesh already holds.
std::string refusal(const OpenMesh::TriMesh_ArrayKernelT<>& m, std::span<const uint32_t> tri, size_t f) {
  const uint32_t* t = &tri[3 * f];
  const std::string head = "triangle " + std::to_string(f) + " " + triple(t);
  for (int c = 0; c < 3; ++c) {
    const uint32_t a = std::min(t[c], t[(c + 1) % 3]), b = std::max(t[c], t[(c + 1) % 3]);
    size_t sharing = 0;
    for (size_t g = 0; g < tri.size() / 3; ++g) {
      const uint32_t* u = &tri[3 * g];
      const bool has_a = u[0] == a || u[1] == a || u[2] == a, has_b = u[0] == b || u[1] == b || u[2] == b;
      sharing += has_a && has_b;
    }
    if (sharing > 2) {
      return "edge (" + std::to_string(a) + ", " + std::to_string(b) + ") is shared by " + std::to_string(sharing) +
             " triangles (at most 2 in a cloth surface)";
    }
  }
  for (int c = 0; c < 3; ++c) {
    const auto h = m.find_halfedge(m.vertex_handle(t[c]), m.vertex_handle(t[(c + 1) % 3]));
    if (h.is_valid() && !m.is_boundary(h)) {
      return head + " runs edge (" + std::to_string(t[c]) + ", " + std::to_string(t[(c + 1) % 3]) +
             ") the same way as triangle " + std::to_string(m.face_handle(h).idx()) +
             ": the two face opposite sides (the triangles are not consistently oriented)";
    }
  }
  return head + " makes a vertex's triangles fail to close into fans (a non-manifold vertex)";
}

}  // namespace

Topology::Topology(std::span<const uint32_t> tri, size_t nv, const std::string& stage, const std::string& what)
    : impl_(std::make_unique<Impl>()), stage_(stage), what_(what) {
  auto bad = [&](const std::string& why) { throw Error(stage_, ErrorKind::kInput, what_ + ": " + why); };
  if (tri.size() % 3) bad(std::to_string(tri.size()) + " triangle indices, not a multiple of 3");
  const size_t nf = tri.size() / 3;
  auto& m = impl_->mesh;
  // OpenMesh reports a refused face on its error stream; the message below says more.
  // omerr() makes its stream on first use without a lock (an unguarded `initialized`
  // flag, then connect(std::cerr)), so two Topologies built at once on two threads can
  // both connect it and leak one target (16 bytes, LeakSanitizer in e2e.generate). A
  // function-local static runs the first call once, thread-safely, and later
  // constructions do not touch the stream at all.
  static const bool quiet = [] {
    omerr().disable();
    return true;
  }();
  (void)quiet;
  m.reserve(nv, 3 * nf, nf);
  for (size_t v = 0; v < nv; ++v) m.add_vertex({0, 0, 0});
  for (size_t f = 0; f < nf; ++f) {
    const uint32_t* t = &tri[3 * f];
    for (int c = 0; c < 3; ++c) {
      if (t[c] >= nv) {
        bad("triangle " + std::to_string(f) + " " + triple(t) + " refers to vertex " + std::to_string(t[c]) +
            ", the mesh has " + std::to_string(nv) + " vertices");
      }
    }
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) bad("triangle " + std::to_string(f) + " " + triple(t) + " repeats a vertex");
    const auto fh = m.add_face(m.vertex_handle(t[0]), m.vertex_handle(t[1]), m.vertex_handle(t[2]));
    if (!fh.is_valid()) bad(refusal(m, tri, f));
  }

  // The edges in (a, b) order, and OpenMesh's edge index → that order.
  const size_t ne = m.n_edges();
  std::vector<std::tuple<uint32_t, uint32_t, uint32_t>> keyed(ne);  // (a, b, OpenMesh index)
  for (const auto eh : m.edges()) {
    const auto h = m.halfedge_handle(eh, 0);
    const auto u = uint32_t(m.from_vertex_handle(h).idx()), w = uint32_t(m.to_vertex_handle(h).idx());
    keyed[size_t(eh.idx())] = {std::min(u, w), std::max(u, w), uint32_t(eh.idx())};
  }
  std::sort(keyed.begin(), keyed.end());
  std::vector<uint32_t> rank(ne);
  edges_.resize(ne);
  boundary_.assign(nv, 0);
  for (size_t i = 0; i < ne; ++i) {
    const auto [a, b, idx] = keyed[i];
    rank[idx] = uint32_t(i);
    Edge& e = edges_[i];
    e.a = a;
    e.b = b;
    e.face[0] = e.face[1] = e.opposite[0] = e.opposite[1] = kNone;
    int k = 0;
    for (int side = 0; side < 2; ++side) {
      const auto h = m.halfedge_handle(m.edge_handle(int(idx)), side);
      if (m.is_boundary(h)) continue;
      e.face[k] = uint32_t(m.face_handle(h).idx());
      e.opposite[k++] = uint32_t(m.to_vertex_handle(m.next_halfedge_handle(h)).idx());
    }
    if (k == 2 && e.face[1] < e.face[0]) {
      std::swap(e.face[0], e.face[1]);
      std::swap(e.opposite[0], e.opposite[1]);
    }
    if (e.boundary()) boundary_[a] = boundary_[b] = 1;
  }
  corner_edges_.resize(3 * nf);
  for (const auto fh : m.faces()) {
    const size_t f = size_t(fh.idx());
    for (const auto h : m.fh_range(fh)) {
      const auto from = uint32_t(m.from_vertex_handle(h).idx());
      const int k = tri[3 * f] == from ? 0 : tri[3 * f + 1] == from ? 1 : 2;
      corner_edges_[3 * f + size_t(k)] = rank[size_t(m.edge_handle(h).idx())];
    }
  }
}

Topology::~Topology() = default;
Topology::Topology(Topology&&) noexcept = default;
Topology& Topology::operator=(Topology&&) noexcept = default;

bool Topology::has_edge(uint32_t u, uint32_t v) const {
  const auto& m = impl_->mesh;
  if (u >= num_vertices() || v >= num_vertices()) return false;
  return m.find_halfedge(m.vertex_handle(int(u)), m.vertex_handle(int(v))).is_valid();
}

std::vector<std::vector<uint32_t>> Topology::neighbours() const {
  std::vector<std::vector<uint32_t>> ring(num_vertices());
  // Edges come sorted by (a, b): every a < v is pushed to ring[v] before any b > v.
  for (const Edge& e : edges_) {
    ring[e.a].push_back(e.b);
    ring[e.b].push_back(e.a);
  }
  for (auto& r : ring) std::sort(r.begin(), r.end());
  return ring;
}

std::vector<std::vector<uint32_t>> Topology::boundary_loops() const {
  const auto& m = impl_->mesh;
  // A boundary half-edge runs against its edge's triangle: the triangle runs to → from.
  std::map<uint32_t, uint32_t> next;
  for (const auto h : m.halfedges()) {
    if (!m.is_boundary(h)) continue;
    const auto from = uint32_t(m.to_vertex_handle(h).idx()), to = uint32_t(m.from_vertex_handle(h).idx());
    if (!next.emplace(from, to).second) {
      throw Error(stage_, ErrorKind::kInput,
                  what_ + ": the boundary is not a set of simple loops (vertex " + std::to_string(from) +
                      " starts two boundary edges)");
    }
  }
  std::vector<std::vector<uint32_t>> loops;
  while (!next.empty()) {
    std::vector<uint32_t> loop;
    uint32_t v = next.begin()->first;
    while (next.count(v)) {
      loop.push_back(v);
      const uint32_t w = next[v];
      next.erase(v);
      v = w;
    }
    loops.push_back(std::move(loop));
  }
  return loops;
}

}  // namespace kdsm::mesh
