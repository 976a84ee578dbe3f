// The cloth's connectivity through OpenMesh (mesh/topology.h): small meshes whose edges,
// opposite vertices, rings and loops can be read off a drawing, seeded random relabelled
// grids against a brute-force count over the triangles, and every refusal named.
#include "mesh/topology.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <numeric>
#include <random>
#include <set>

#include "base/error.h"

namespace kdsm {
namespace {

std::string error_of(const std::vector<uint32_t>& tri, size_t nv) {
  try {
    mesh::Topology t(tri, nv, "test", "cloth.obj");
    return "";
  } catch (const Error& e) {
    EXPECT_EQ(e.stage(), "test");
    EXPECT_EQ(e.kind(), ErrorKind::kInput);
    return e.what();
  }
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

std::pair<uint32_t, uint32_t> key_of(uint32_t a, uint32_t b) { return {std::min(a, b), std::max(a, b)}; }

// 3 ─ 2
// │ ╲ │     two triangles, counter-clockwise: (0, 1, 3) and (1, 2, 3)
// 0 ─ 1
TEST(Topology, ASquareOfTwoTriangles) {
  const std::vector<uint32_t> tri = {0, 1, 3, 1, 2, 3};
  const mesh::Topology t(tri, 4, "test", "square");
  const auto& e = t.edges();
  ASSERT_EQ(e.size(), 5u);
  const uint32_t x = mesh::kNone;  // a, b, faces, opposite vertices
  const uint32_t want[5][6] = {{0, 1, 0, x, 3, x}, {0, 3, 0, x, 1, x}, {1, 2, 1, x, 3, x},
                               {1, 3, 0, 1, 0, 2}, {2, 3, 1, x, 1, x}};
  for (size_t i = 0; i < 5; ++i) {
    EXPECT_EQ(e[i].a, want[i][0]) << i;
    EXPECT_EQ(e[i].b, want[i][1]) << i;
    EXPECT_EQ(e[i].face[0], want[i][2]) << i;
    EXPECT_EQ(e[i].face[1], want[i][3]) << i;
    EXPECT_EQ(e[i].opposite[0], want[i][4]) << i;
    EXPECT_EQ(e[i].opposite[1], want[i][5]) << i;
  }
  EXPECT_TRUE(t.has_edge(3, 1));
  EXPECT_FALSE(t.has_edge(0, 2));
  EXPECT_FALSE(t.has_edge(0, 9));
  EXPECT_TRUE(e[0].boundary());
  EXPECT_FALSE(e[3].boundary());
  // Corner k of triangle f runs tri[k] → tri[k + 1].
  EXPECT_EQ(t.corner_edges(), (std::vector<uint32_t>{0, 3, 1, 2, 4, 3}));
  EXPECT_EQ(t.boundary_vertices(), (std::vector<uint8_t>{1, 1, 1, 1}));
  const auto ring = t.neighbours();
  EXPECT_EQ(ring[1], (std::vector<uint32_t>{0, 2, 3}));
  EXPECT_EQ(ring[0], (std::vector<uint32_t>{1, 3}));
  // The boundary runs as the triangles do: 0 → 1 → 2 → 3.
  EXPECT_EQ(t.boundary_loops(), (std::vector<std::vector<uint32_t>>{{0, 1, 2, 3}}));
}

TEST(Topology, AClosedTetrahedronHasNoBoundary) {
  const std::vector<uint32_t> tri = {0, 2, 1, 0, 1, 3, 1, 2, 3, 0, 3, 2};
  const mesh::Topology t(tri, 4, "test", "tet");
  EXPECT_EQ(t.edges().size(), 6u);
  for (const mesh::Edge& e : t.edges()) EXPECT_FALSE(e.boundary()) << e.a << "-" << e.b;
  EXPECT_EQ(t.boundary_vertices(), (std::vector<uint8_t>(4, 0)));
  EXPECT_TRUE(t.boundary_loops().empty());
}

// An n×n grid of quads split along one diagonal, its vertices renumbered by a seeded
// permutation, its triangles shuffled and each rotated (orientation kept): the topology
// against a count over the triangles themselves.
TEST(Topology, RandomRelabelledGridsMatchABruteForceCount) {
  std::mt19937 rng(20261224);
  for (int round = 0; round < 20; ++round) {
    const uint32_t n = 2 + uint32_t(rng() % 9), nv = (n + 1) * (n + 1) + 3;  // 3 unused vertices
    std::vector<uint32_t> label(nv);
    std::iota(label.begin(), label.end(), 0u);
    std::shuffle(label.begin(), label.end(), rng);
    std::vector<std::array<uint32_t, 3>> faces;
    auto id = [&](uint32_t i, uint32_t j) { return label[j * (n + 1) + i]; };
    for (uint32_t j = 0; j < n; ++j) {
      for (uint32_t i = 0; i < n; ++i) {
        faces.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
        faces.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
      }
    }
    std::shuffle(faces.begin(), faces.end(), rng);
    std::vector<uint32_t> tri;
    for (auto f : faces) {
      std::rotate(f.begin(), f.begin() + rng() % 3, f.end());
      tri.insert(tri.end(), f.begin(), f.end());
    }
    const mesh::Topology t(tri, nv, "test", "grid");

    // Brute force: each undirected edge's (triangle, opposite vertex) pairs, from the triangles.
    std::map<std::pair<uint32_t, uint32_t>, std::vector<std::pair<uint32_t, uint32_t>>> sides;
    std::map<std::pair<uint32_t, uint32_t>, std::pair<uint32_t, uint32_t>> directed;  // boundary: a → b
    for (size_t f = 0; f < tri.size() / 3; ++f) {
      for (int k = 0; k < 3; ++k) {
        const uint32_t a = tri[3 * f + size_t(k)], b = tri[3 * f + size_t(k + 1) % 3], o = tri[3 * f + size_t(k + 2) % 3];
        sides[key_of(a, b)].push_back({uint32_t(f), o});
        directed[key_of(a, b)] = {a, b};
      }
    }
    ASSERT_EQ(t.edges().size(), sides.size());
    size_t i = 0;
    std::vector<uint8_t> boundary(nv, 0);
    std::vector<std::set<uint32_t>> ring(nv);
    for (auto& [key, o] : sides) {
      const mesh::Edge& e = t.edges()[i++];
      EXPECT_EQ(std::make_pair(e.a, e.b), key);
      std::sort(o.begin(), o.end());  // by triangle
      if (o.size() == 1) o.push_back({mesh::kNone, mesh::kNone}), boundary[key.first] = boundary[key.second] = 1;
      EXPECT_EQ(e.face[0], o[0].first);
      EXPECT_EQ(e.face[1], o[1].first);
      EXPECT_EQ(e.opposite[0], o[0].second);
      EXPECT_EQ(e.opposite[1], o[1].second);
      EXPECT_TRUE(t.has_edge(key.second, key.first));
      ring[key.first].insert(key.second);
      ring[key.second].insert(key.first);
    }
    EXPECT_EQ(t.boundary_vertices(), boundary);
    const auto rings = t.neighbours();
    for (uint32_t v = 0; v < nv; ++v) EXPECT_EQ(rings[v], std::vector<uint32_t>(ring[v].begin(), ring[v].end()));
    for (size_t c = 0; c < tri.size(); ++c) {
      const mesh::Edge& e = t.edges()[t.corner_edges()[c]];
      EXPECT_EQ(std::make_pair(e.a, e.b), key_of(tri[c], tri[c - c % 3 + (c + 1) % 3]));
    }
    // One loop, 4n vertices, starting at its smallest, each step a boundary edge run the
    // way its triangle runs it.
    const auto loops = t.boundary_loops();
    ASSERT_EQ(loops.size(), 1u);
    const auto& loop = loops[0];
    ASSERT_EQ(loop.size(), 4 * size_t(n));
    EXPECT_EQ(loop[0], *std::min_element(loop.begin(), loop.end()));
    for (size_t k = 0; k < loop.size(); ++k) {
      const uint32_t a = loop[k], b = loop[(k + 1) % loop.size()];
      ASSERT_EQ(sides.count(key_of(a, b)), 1u);
      EXPECT_EQ(sides[key_of(a, b)][1].first, mesh::kNone);
      EXPECT_EQ(directed[key_of(a, b)], std::make_pair(a, b));
    }
  }
}

TEST(Topology, RefusalsNameTheTriangleAndWhy) {
  const std::vector<uint32_t> square = {0, 1, 3, 1, 2, 3};
  std::vector<uint32_t> fin = square;
  fin.insert(fin.end(), {1, 3, 4});  // a third triangle on edge (1, 3)
  EXPECT_TRUE(contains(error_of(fin, 5), "cloth.obj: edge (1, 3) is shared by 3 triangles")) << error_of(fin, 5);
  std::vector<uint32_t> flipped = {0, 1, 3, 1, 3, 2};  // the second runs 1 → 3 as the first
  const std::string f = error_of(flipped, 4);
  EXPECT_TRUE(contains(f, "cloth.obj: triangle 1 (1, 3, 2) runs edge (1, 3) the same way as triangle 0")) << f;
  EXPECT_TRUE(contains(f, "not consistently oriented")) << f;
  EXPECT_TRUE(contains(error_of({0, 1, 1}, 2), "triangle 0 (0, 1, 1) repeats a vertex"));
  EXPECT_TRUE(contains(error_of({0, 1, 7}, 3), "triangle 0 (0, 1, 7) refers to vertex 7, the mesh has 3 vertices"));
  EXPECT_TRUE(contains(error_of({0, 1}, 3), "not a multiple of 3"));
  // Two triangles touching at vertex 0 only: taken, but 0 is on two boundary loops.
  const mesh::Topology bowtie(std::vector<uint32_t>{0, 1, 2, 0, 3, 4}, 5, "test", "bowtie.obj");
  try {
    bowtie.boundary_loops();
    ADD_FAILURE() << "a bowtie's boundary taken as simple loops";
  } catch (const Error& e) {
    EXPECT_TRUE(contains(e.what(), "bowtie.obj: the boundary is not a set of simple loops (vertex 0")) << e.what();
  }
}

}  // namespace
}  // namespace kdsm
