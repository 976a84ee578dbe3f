// CPU backend of the point-in-tet query (point_in_tet.h): the oracle the Vulkan kernel is
// checked against. Two strategies over the same leaves (QueryStrategy):
//   traverse  refit level by level, then every point walks the tree with a stack, points
//             taken in Morton order (OpenMP over blocks of them), each block listing its
//             hits; the lists are scattered back into point order.
//   sweep     runs of 8 leaves (OpenMP over them) first box their distinct vertices and stop
//             when no point is near; then every leaf of a run that goes on fits its box and
//             tests the points a grid over the points puts in it, against its 16 tets at
//             once; the hits are sorted into point order, tets ascending.
// Either way the CSR does not depend on the thread count; the pruning runs per point in
// parallel blocks.
#include <immintrin.h>
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>

#include "kernels/morton.h"
#include "kernels/point_in_tet.h"

namespace kdsm::kernels {
namespace {

// The points in Morton order of their position in the root box (ties by index): nearby
// queries run one after another and find the same nodes in cache.
std::vector<uint32_t> morton_order(std::span<const float> points, const std::vector<float>& box) {
  const size_t np = points.size() / 3;
  std::vector<uint64_t> key(np);
  for (size_t p = 0; p < np; ++p) {
    uint32_t cell[3];
    for (int a = 0; a < 3; ++a) {
      const float extent = box[size_t(3 + a)] - box[size_t(a)];
      const float u = extent > 0 ? (points[3 * p + size_t(a)] - box[size_t(a)]) / extent : 0.0f;
      cell[a] = morton_cell(u);
    }
    key[p] = uint64_t(morton_code(cell[0], cell[1], cell[2])) << 32 | p;  // the index breaks ties
  }
  std::sort(key.begin(), key.end());
  std::vector<uint32_t> order(np);
  for (size_t p = 0; p < np; ++p) order[p] = uint32_t(key[p] & 0xffffffffu);
  return order;
}

// The binary tree collapsed into 4-wide nodes for the CPU traversal: a node's four child
// boxes are tested at once (SSE), so a query takes ~3× fewer, better-predicted steps. The
// leaves are the binary tree's leaves, so the candidates are exactly the binary traversal's.
// Child slot c: kLeaf | binary leaf node, a 4-wide node index, or kEmpty.
struct Bvh4 {
  static constexpr uint32_t kLeaf = 0x80000000u, kEmpty = 0xffffffffu;
  std::vector<uint32_t> child;   // 4 per node
  std::vector<uint32_t> source;  // 4 per node: the binary node whose box the slot takes
  uint32_t root = kEmpty;        // a 4-wide node, or kLeaf | the binary root when it is a leaf
};

uint32_t subtree_tets(const TetBvh& b, uint32_t n, std::vector<uint32_t>& memo) {
  if (memo[n] != 0) return memo[n];
  return memo[n] = b.count[n] > 0 ? b.count[n]
                                  : subtree_tets(b, b.first[n], memo) + subtree_tets(b, b.first[n] + 1, memo);
}

Bvh4 collapse(const TetBvh& b) {
  Bvh4 w;
  if (b.num_nodes() == 0) return w;
  if (b.count[0] > 0) {
    w.root = Bvh4::kLeaf | 0u;
    return w;
  }
  std::vector<uint32_t> memo(b.num_nodes(), 0);
  // Node k stands for binary internal node `of`: open the largest internal child until four.
  std::vector<std::pair<uint32_t, uint32_t>> todo{{0u, 0u}};  // (4-wide node, binary node)
  w.child.assign(4, Bvh4::kEmpty);
  w.source.assign(4, Bvh4::kEmpty);
  w.root = 0;
  while (!todo.empty()) {
    const auto [k, of] = todo.back();
    todo.pop_back();
    std::vector<uint32_t> slots{b.first[of], b.first[of] + 1};
    while (slots.size() < 4) {
      int open = -1;
      for (size_t i = 0; i < slots.size(); ++i) {
        if (b.count[slots[i]] == 0 && (open < 0 || subtree_tets(b, slots[i], memo) > subtree_tets(b, slots[size_t(open)], memo))) {
          open = int(i);
        }
      }
      if (open < 0) break;
      const uint32_t n = slots[size_t(open)];
      slots[size_t(open)] = b.first[n];
      slots.insert(slots.begin() + open + 1, b.first[n] + 1);
    }
    for (size_t i = 0; i < slots.size(); ++i) {
      w.source[4 * k + i] = slots[i];
      if (b.count[slots[i]] > 0) {
        w.child[4 * k + i] = Bvh4::kLeaf | slots[i];
      } else {
        const auto next = uint32_t(w.child.size() / 4);
        w.child[4 * k + i] = next;
        w.child.insert(w.child.end(), 4, Bvh4::kEmpty);
        w.source.insert(w.source.end(), 4, Bvh4::kEmpty);
        todo.emplace_back(next, slots[i]);
      }
    }
  }
  return w;
}

// The 4-wide nodes' child boxes from the binary refit, structure of arrays: node k's 24
// floats are min x, y, z then max x, y, z, each for its 4 slots; empty slots never hold.
std::vector<float> bvh4_boxes(const Bvh4& w, const std::vector<float>& box) {
  const size_t nodes = w.child.size() / 4;
  std::vector<float> soa(nodes * 24);
  for (size_t k = 0; k < nodes; ++k) {
    for (size_t i = 0; i < 4; ++i) {
      const uint32_t n = w.source[4 * k + i];
      for (size_t a = 0; a < 6; ++a) {
        soa[24 * k + 4 * a + i] = n == Bvh4::kEmpty ? (a < 3 ? INFINITY : -INFINITY) : box[6 * size_t(n) + a];
      }
    }
  }
  return soa;
}

// The tet-major sweep: the finite points binned in a uniform grid over their box, then
// every leaf of the tree computes its box from its deformed tets — the refit's leaf level,
// the same float operations, so the same box — visits the cells that box overlaps, and
// tests the points inside it against its tets, four tets at a time. The same leaves and
// boxes as the traversal, hence the same candidates; no tree walk, and each tet's corners
// are fetched once per pose instead of once per point whose leaf box holds it. Its cost
// grows with the tets, the traversal's with the points (see PointInTetParams::strategy).
struct Hit {
  uint32_t point, tet;
  float bary[4];
};

// The grid over the points: cell (x, y, z) holds binned points [start[c], start[c + 1]),
// c = (z·ny + y)·nx + x; their coordinates in binned order as structure of arrays.
struct PointGrid {
  float lo[3], hi[3], h = 1, inv_h = 1;
  int dim[3] = {1, 1, 1};
  std::vector<uint32_t> start, binned;  // binned[k]: the point index
  std::vector<float> x, y, z;           // padded by 3 with NaN, which no box holds

  // The cell along axis a of coordinate v, clamped: monotone in v, so a box's cell range
  // holds every point the box holds.
  int cell(float v, int a) const {
    const float u = (v - lo[a]) * inv_h;  // any monotone map will do: binning uses it too
    return u >= float(dim[a]) ? dim[a] - 1 : u >= 0 ? int(u) : 0;
  }
};

PointGrid bin_points(std::span<const float> points, float cell_scale) {
  const size_t np = points.size() / 3;
  PointGrid g;
  size_t finite = 0;
  for (int a = 0; a < 3; ++a) {
    g.lo[a] = INFINITY;
    g.hi[a] = -INFINITY;
  }
  auto is_finite = [&](size_t p) {
    return std::isfinite(points[3 * p]) && std::isfinite(points[3 * p + 1]) &&
           std::isfinite(points[3 * p + 2]);
  };
  for (size_t p = 0; p < np; ++p) {
    if (!is_finite(p)) continue;  // in no box: no candidates, as in the traversal
    ++finite;
    for (int a = 0; a < 3; ++a) {
      g.lo[a] = std::min(g.lo[a], points[3 * p + size_t(a)]);
      g.hi[a] = std::max(g.hi[a], points[3 * p + size_t(a)]);
    }
  }
  if (finite == 0) {
    for (int a = 0; a < 3; ++a) g.lo[a] = g.hi[a] = 0;
  }
  // Cell edge: the box's volume shared out among the points, times cell_scale.
  double volume = 1;
  for (int a = 0; a < 3; ++a) volume *= std::max(double(g.hi[a]) - double(g.lo[a]), 1e-6);
  const double h = std::cbrt(volume / double(std::max<size_t>(finite, 1))) * double(cell_scale);
  g.h = std::isfinite(h) && h > 0 ? float(h) : 1.0f;
  g.inv_h = 1.0f / g.h;
  for (int a = 0; a < 3; ++a) {
    const double cells = (double(g.hi[a]) - double(g.lo[a])) / double(g.h);
    g.dim[a] = cells < 255 ? int(cells) + 1 : 256;
  }
  const size_t cells = size_t(g.dim[0]) * size_t(g.dim[1]) * size_t(g.dim[2]);
  std::vector<uint32_t> of(np, UINT32_MAX);
  g.start.assign(cells + 1, 0);
  for (size_t p = 0; p < np; ++p) {
    if (!is_finite(p)) continue;
    const float* q = &points[3 * p];
    of[p] = uint32_t((size_t(g.cell(q[2], 2)) * size_t(g.dim[1]) + size_t(g.cell(q[1], 1))) *
                         size_t(g.dim[0]) +
                     size_t(g.cell(q[0], 0)));
    ++g.start[of[p] + 1];
  }
  for (size_t c = 0; c < cells; ++c) g.start[c + 1] += g.start[c];
  std::vector<uint32_t> at(g.start.begin(), g.start.end() - 1);
  g.binned.resize(finite);
  g.x.assign(finite + 3, NAN);
  g.y.assign(finite + 3, NAN);
  g.z.assign(finite + 3, NAN);
  for (size_t p = 0; p < np; ++p) {
    if (of[p] == UINT32_MAX) continue;
    const uint32_t k = at[of[p]]++;
    g.binned[k] = uint32_t(p);
    g.x[k] = points[3 * p];
    g.y[k] = points[3 * p + 1];
    g.z[k] = points[3 * p + 2];
  }
  return g;
}

// point_in_tet_bary for a whole leaf, sixteen tets at once: corner[3·k + a] holds
// coordinate a of corner k (a, b, c, d) of the sixteen lanes' tets. GCC/Clang vector
// extensions: AVX-512 where the build has it, pairs of AVX or fours of SSE operations where
// not; lane-wise IEEE operations either way, in the same order (this file, too, is
// compiled without contraction), so the same bits. Returns the mask of lanes whose tet is
// not degenerate and whose barycentrics are all ≥ lowest; bary[16·c + i] is barycentric c
// of lane i.
using F16 = float __attribute__((vector_size(64)));
using I16 = int32_t __attribute__((vector_size(64)));
struct Tets16 {
  F16 corner[12];
};

F16 broadcast16(float v) {
#if defined(__AVX512F__)
  return reinterpret_cast<F16>(_mm512_set1_ps(v));  // GCC makes the loop 16 masked broadcasts
#else
  F16 r;
  for (int i = 0; i < 16; ++i) r[i] = v;
  return r;
#endif
}

uint32_t bary16(const float* q, const Tets16& t, F16 lowest, float* bary) {
  const F16 p[3] = {broadcast16(q[0]), broadcast16(q[1]), broadcast16(q[2])};
  F16 A[3], B[3], C[3], D[3];
  for (int i = 0; i < 3; ++i) {
    A[i] = t.corner[0 + i] - p[i];
    B[i] = t.corner[3 + i] - p[i];
    C[i] = t.corner[6 + i] - p[i];
    D[i] = t.corner[9 + i] - p[i];
  }
  auto det = [](const F16* x, const F16* y, const F16* z) {
    const F16 t0 = x[0] * (y[1] * z[2] - y[2] * z[1]);
    const F16 t1 = x[1] * (y[2] * z[0] - y[0] * z[2]);
    const F16 t2 = x[2] * (y[0] * z[1] - y[1] * z[0]);
    return (t0 + t1) + t2;
  };
  const F16 w[4] = {det(B, C, D), det(A, D, C), det(A, B, D), det(A, C, B)};
  const F16 sum = (w[0] + w[1]) + (w[2] + w[3]);
  const F16 size = reinterpret_cast<F16>(reinterpret_cast<I16>(sum) & 0x7fffffff);
  I16 ok = size > broadcast16(1e-30f);
  for (int c = 0; c < 4; ++c) {
    const F16 l = w[c] / sum;
    std::memcpy(bary + 16 * c, &l, sizeof l);
    ok &= l >= lowest;
  }
#if defined(__AVX512F__)
  return uint32_t(_mm512_cmpneq_epi32_mask(reinterpret_cast<__m512i>(ok), _mm512_setzero_si512()));
#else
  uint32_t mask = 0;
  for (int i = 0; i < 16; ++i) mask |= uint32_t(ok[i] & 1) << i;
  return mask;
#endif
}

constexpr uint32_t kSweepMaxLeaf = 16;  // a leaf's tets fit one Tets16's lanes

// Runs of kSweepBlockLeaves leaves in leaf order (siblings in the breadth-first tree, so
// near one another): each run's distinct mesh vertices, and every tet corner in leaf order
// as an index into its run's list. A run that goes on copies its vertices into a small
// buffer its leaves then read from (L1), so no pose copies the whole mesh.
struct SweepBlocks {
  std::vector<uint32_t> vertex_offsets;  // #blocks + 1
  std::vector<uint32_t> vertices;        // mesh vertex ids, run by run
  std::vector<uint16_t> corners;         // #T×4, leaf order: the corner's place in its run's list
  size_t most_vertices = 0;              // the largest run's
};
constexpr size_t kSweepBlockLeaves = 8;  // at most 8·16·4 = 512 corners: uint16 places

// A run's vertices copied out of the mesh's (#V×3) into `local` (3 floats each, padded by
// one: the leaves load every vertex as four floats) and their box, thickened by margin:
// b[0..2] the low corner, b[3..5] the high one. Min and max are exact, so the box is bit for
// bit the union of the run's leaves' boxes but for the sign of zeros, which no comparison
// sees.
void block_vertices(std::span<const float> vertices, const uint32_t* ids, size_t n, float margin, float* local,
                    float* b) {
  __m128 lo = _mm_set1_ps(INFINITY), hi = _mm_set1_ps(-INFINITY);
  const size_t last = vertices.size() / 3 - 1;
  for (size_t i = 0; i < n; ++i) {
    const float* from = &vertices[3 * size_t(ids[i])];
    // Four floats at once but at the mesh's last vertex, whose fourth would be past the end.
    const __m128 v = ids[i] < last ? _mm_loadu_ps(from) : _mm_setr_ps(from[0], from[1], from[2], 0.0f);
    _mm_storeu_ps(&local[3 * i], v);  // its fourth float is the next vertex's, written next
    lo = _mm_min_ps(v, lo);
    hi = _mm_max_ps(v, hi);
  }
  alignas(16) float l[4], h[4];
  _mm_store_ps(l, lo);
  _mm_store_ps(h, hi);
  for (int a = 0; a < 3; ++a) {
    b[a] = l[a] - margin;
    b[3 + a] = h[a] + margin;
  }
}

// Whether any binned point lies in a cell that box b overlaps; spans, when given, gets the
// binned points of those cells, one span per row of cells.
bool box_has_points(const PointGrid& g, const float* b, std::vector<std::pair<uint32_t, uint32_t>>* spans) {
  if (!(b[3] >= g.lo[0] && b[4] >= g.lo[1] && b[5] >= g.lo[2] && b[0] <= g.hi[0] && b[1] <= g.hi[1] &&
        b[2] <= g.hi[2])) {
    return false;
  }
  const int cx0 = g.cell(b[0], 0), cx1 = g.cell(b[3], 0), cy0 = g.cell(b[1], 1), cy1 = g.cell(b[4], 1);
  const int cz0 = g.cell(b[2], 2), cz1 = g.cell(b[5], 2);
  bool any = false;
  for (int cz = cz0; cz <= cz1; ++cz) {
    for (int cy = cy0; cy <= cy1; ++cy) {
      const size_t row = (size_t(cz) * size_t(g.dim[1]) + size_t(cy)) * size_t(g.dim[0]);
      const uint32_t k0 = g.start[row + size_t(cx0)], k1 = g.start[row + size_t(cx1) + 1];
      if (k0 < k1) {
        if (!spans) return true;
        spans->push_back({k0, k1});
        any = true;
      }
    }
  }
  return any;
}

TetCandidates sweep_candidates(const TetBvh& bvh, const std::vector<uint32_t>& leaves, const SweepBlocks& blocks,
                               std::span<const float> vertices, std::span<const float> points,
                               const PointInTetParams& params) {
  const size_t np = points.size() / 3;
  const PointGrid g = bin_points(points, params.sweep_cell);
  const float margin = params.margin;
  const size_t num_blocks = blocks.vertex_offsets.size() - 1;
  std::vector<std::vector<Hit>> found(static_cast<size_t>(omp_get_max_threads()));
#pragma omp parallel
  {
    std::vector<Hit>& out = found[size_t(omp_get_thread_num())];
    std::vector<std::pair<uint32_t, uint32_t>> spans;
    std::vector<uint32_t> inside;  // a leaf's points, by their place in the grid
    inside.reserve(g.binned.size() + 4);
    std::vector<float> local(3 * blocks.most_vertices + 4);
    const F16 lowest16 = broadcast16(-params.epsilon);
    // Near-cloth blocks are runs in leaf order: dynamic chunks share them out.
#pragma omp for schedule(dynamic, 128)
    for (int64_t bi = 0; bi < int64_t(g.binned.empty() ? 0 : num_blocks); ++bi) {
      // A block whose box (its distinct vertices', far fewer loads than its leaves'
      // corners) holds no point cannot have a leaf that does: the cell map is monotone.
      float bb[6];
      const uint32_t v0 = blocks.vertex_offsets[size_t(bi)], v1 = blocks.vertex_offsets[size_t(bi) + 1];
      block_vertices(vertices, &blocks.vertices[v0], v1 - v0, margin, local.data(), bb);
      if (!box_has_points(g, bb, nullptr)) continue;
      const size_t l1 = std::min(leaves.size(), (size_t(bi) + 1) * kSweepBlockLeaves);
      for (size_t li = size_t(bi) * kSweepBlockLeaves; li < l1; ++li) {
        const uint32_t n = leaves[li];
        const uint32_t first = bvh.first[n], count = bvh.count[n];
        // Each corner is one unaligned 16-byte load from the block's copy (x, y, z and the
        // next vertex's x; padded by one float), the box its lane-wise min and max, and a 4×4
        // transpose per corner turns four lanes' corners into x, y and z vectors. _mm_min_ps(v,
        // lo) is v < lo ? v : lo, std::min(lo, v), so the box has the refit's bits.
        // A running min and max per corner: four chains of 16 loads, not one of 64. Min and
        // max are exact, so the order changes at most the sign of a zero.
        __m128 lo4[4], hi4[4];
        for (int corner = 0; corner < 4; ++corner) {
          lo4[corner] = _mm_set1_ps(INFINITY);
          hi4[corner] = _mm_set1_ps(-INFINITY);
        }
        __m128 lanes4[kSweepMaxLeaf / 4][4][4];  // [group of 4][corner][lane]
        for (uint32_t k = 0; k < kSweepMaxLeaf / 4; ++k) {
          for (uint32_t lane = 0; lane < 4; ++lane) {
            // Lanes past the leaf's last tet repeat it; the mask drops them.
            const uint16_t* t = &blocks.corners[4 * size_t(first + std::min(4 * k + lane, count - 1))];
            for (int corner = 0; corner < 4; ++corner) {
              const __m128 v = _mm_loadu_ps(&local[3 * size_t(t[corner])]);
              lo4[corner] = _mm_min_ps(v, lo4[corner]);
              hi4[corner] = _mm_max_ps(v, hi4[corner]);
              lanes4[k][corner][lane] = v;
            }
          }
        }
        const __m128 lo = _mm_min_ps(_mm_min_ps(lo4[0], lo4[1]), _mm_min_ps(lo4[2], lo4[3]));
        const __m128 hi = _mm_max_ps(_mm_max_ps(hi4[0], hi4[1]), _mm_max_ps(hi4[2], hi4[3]));
        alignas(16) float b[8];
        _mm_store_ps(b, lo);
        _mm_store_ps(b + 4, hi);
        b[3] = b[4];  // b[0..2]: the low corner, b[3..5]: the high one
        b[4] = b[5];
        b[5] = b[6];
        for (int a = 0; a < 3; ++a) {
          b[a] -= margin;
          b[3 + a] += margin;
        }
        // The binned points of the cells the box overlaps; many leaves of a live block still
        // find none and stop here, before the transposes.
        spans.clear();
        if (!box_has_points(g, b, &spans)) continue;
        Tets16 group;
        for (uint32_t k = 0; k < kSweepMaxLeaf / 4; ++k) {
          for (int corner = 0; corner < 4; ++corner) {
            _MM_TRANSPOSE4_PS(lanes4[k][corner][0], lanes4[k][corner][1], lanes4[k][corner][2], lanes4[k][corner][3]);
            for (int a = 0; a < 3; ++a) {
              std::memcpy(reinterpret_cast<char*>(&group.corner[3 * corner + a]) + 16 * k, &lanes4[k][corner][a], 16);
            }
          }
        }
        const uint32_t lanes = (1u << count) - 1;
        const __m128 x0 = _mm_set1_ps(b[0]), y0 = _mm_set1_ps(b[1]), z0 = _mm_set1_ps(b[2]);
        const __m128 x1 = _mm_set1_ps(b[3]), y1 = _mm_set1_ps(b[4]), z1 = _mm_set1_ps(b[5]);
        // The points in the leaf's box, four at a time and without a branch a point, then
        // their barycentric tests back to back: most find nothing, and a branch a point
        // between the tests would keep them from overlapping.
        inside.clear();
        for (const auto& [k0, k1] : spans) {
          for (uint32_t k4 = k0; k4 < k1; k4 += 4) {
            const __m128 px = _mm_loadu_ps(&g.x[k4]), py = _mm_loadu_ps(&g.y[k4]),
                         pz = _mm_loadu_ps(&g.z[k4]);
            __m128 in = _mm_and_ps(_mm_cmpge_ps(px, x0), _mm_cmple_ps(px, x1));
            in = _mm_and_ps(in, _mm_and_ps(_mm_cmpge_ps(py, y0), _mm_cmple_ps(py, y1)));
            in = _mm_and_ps(in, _mm_and_ps(_mm_cmpge_ps(pz, z0), _mm_cmple_ps(pz, z1)));
            const uint32_t live = k1 - k4 >= 4 ? 0xfu : (1u << (k1 - k4)) - 1;
            const uint32_t pm = uint32_t(_mm_movemask_ps(in)) & live;
            size_t at = inside.size();
            inside.resize(at + 4);
            for (uint32_t i = 0; i < 4; ++i) {
              inside[at] = k4 + i;
              at += (pm >> i) & 1u;
            }
            inside.resize(at);
          }
        }
        for (const uint32_t k : inside) {
          const float q[3] = {g.x[k], g.y[k], g.z[k]};
          alignas(64) float l[64];
          for (uint32_t m = bary16(q, group, lowest16, l) & lanes; m != 0; m &= m - 1) {
            const uint32_t lane = uint32_t(__builtin_ctz(m));
            Hit hit;
            hit.point = g.binned[k];
            hit.tet = bvh.leaf_tets[first + lane];
            for (int c = 0; c < 4; ++c) hit.bary[c] = l[16 * c + int(lane)];
            out.push_back(hit);
          }
        }
      }
    }
  }
  // CSR in point order, each point's tets ascending.
  TetCandidates all;
  all.offsets.assign(np + 1, 0);
  for (const auto& part : found) {
    for (const Hit& hit : part) ++all.offsets[hit.point + 1];
  }
  for (size_t p = 0; p < np; ++p) all.offsets[p + 1] += all.offsets[p];
  std::vector<const Hit*> slot(all.offsets[np]);
  std::vector<uint32_t> fill(all.offsets.begin(), all.offsets.end() - 1);
  for (const auto& part : found) {
    for (const Hit& hit : part) slot[fill[hit.point]++] = &hit;
  }
  all.tets.resize(slot.size());
  all.bary.resize(4 * slot.size());
  for (size_t p = 0; p < np; ++p) {
    const auto b = slot.begin() + all.offsets[p], e = slot.begin() + all.offsets[p + 1];
    if (e - b > 1) std::sort(b, e, [](const Hit* x, const Hit* y) { return x->tet < y->tet; });
    for (auto s = b; s != e; ++s) {
      const auto i = size_t(s - slot.begin());
      all.tets[i] = (*s)->tet;
      std::copy_n((*s)->bary, 4, &all.bary[4 * i]);
    }
  }
  return all;
}

class PointInTetCpu final : public PointInTetKernel {
 public:
  std::string_view backend_name() const override { return "cpu"; }

 private:
  void do_set_mesh(std::span<const uint32_t> tets, const TetBvh& bvh) override {
    tets_.assign(tets.begin(), tets.end());
    bvh_ = bvh;
    wide_ = collapse(bvh_);
    box_vertices_.clear();
    leaves_.clear();
    for (uint32_t n = 0; n < bvh_.num_nodes(); ++n) {
      if (bvh_.count[n] > 0) leaves_.push_back(n);
    }
    // The sweep's runs of leaves: each run's distinct vertices in order of first use, and
    // every corner as its place in that list (none for a tree the sweep does not take).
    blocks_ = SweepBlocks{};
    blocks_.vertex_offsets.push_back(0);
    if (bvh_.leaf_size > kSweepMaxLeaf) return;
    blocks_.corners.resize(tets_.size());
    std::vector<uint32_t> seen(num_vertices_, UINT32_MAX), place(num_vertices_, 0);
    for (size_t l0 = 0; l0 < leaves_.size(); l0 += kSweepBlockLeaves) {
      const auto block = uint32_t(blocks_.vertex_offsets.size() - 1);
      const size_t start = blocks_.vertices.size();
      for (size_t li = l0; li < std::min(leaves_.size(), l0 + kSweepBlockLeaves); ++li) {
        const uint32_t n = leaves_[li];
        for (size_t i = bvh_.first[n]; i < size_t(bvh_.first[n]) + bvh_.count[n]; ++i) {
          for (size_t c = 0; c < 4; ++c) {
            const uint32_t v = tets_[4 * size_t(bvh_.leaf_tets[i]) + c];
            if (seen[v] != block) {
              seen[v] = block;
              place[v] = uint32_t(blocks_.vertices.size() - start);
              blocks_.vertices.push_back(v);
            }
            blocks_.corners[4 * i + c] = uint16_t(place[v]);
          }
        }
      }
      blocks_.vertex_offsets.push_back(uint32_t(blocks_.vertices.size()));
      blocks_.most_vertices = std::max(blocks_.most_vertices, blocks_.vertices.size() - start);
    }
  }

  void do_run(std::span<const float> vertices, std::span<const float> points,
              const PointInTetParams& params, TetCandidates* candidates,
              TetCandidates* parents) override {
    const auto t0 = std::chrono::steady_clock::now();
    TetCandidates all;
    if (use_sweep(vertices, points.size() / 3, params)) {
      all = sweep_candidates(bvh_, leaves_, blocks_, vertices, points, params);
    } else {
      all = traverse(vertices, points, params);
    }
    if (parents) *parents = prune_all(all);
    if (candidates) *candidates = std::move(all);
    last_device_ms_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  }

  // The refit boxes are these vertices' (and margin's): the traversal need not refit.
  bool boxes_current(std::span<const float> vertices, float margin) const {
    return margin == box_margin_ && vertices.size() == box_vertices_.size() &&
           std::equal(vertices.begin(), vertices.end(), box_vertices_.begin());
  }

  bool use_sweep(std::span<const float> vertices, size_t points, const PointInTetParams& params) const {
    if (bvh_.leaf_size > kSweepMaxLeaf) return false;
    switch (params.strategy) {
      case QueryStrategy::kTraverse: return false;
      case QueryStrategy::kSweep: return true;
      case QueryStrategy::kAuto: break;
    }
    return points * kSweepTetsPerPoint >= num_tets_ || !boxes_current(vertices, params.margin);
  }

  // Every point's candidates pruned (prune_candidates), blocks of points in parallel,
  // joined in point order.
  TetCandidates prune_all(const TetCandidates& all) const {
    const size_t np = all.num_points();
    constexpr size_t kBlock = 512;
    const size_t blocks = (np + kBlock - 1) / kBlock;
    std::vector<TetCandidates> part(blocks);
#pragma omp parallel for schedule(dynamic, 1)
    for (int64_t blk = 0; blk < int64_t(blocks); ++blk) {
      TetCandidates& out = part[size_t(blk)];
      const size_t p0 = size_t(blk) * kBlock, p1 = std::min(np, p0 + kBlock);
      for (size_t p = p0; p < p1; ++p) {
        prune_candidates(tets_, all, p, out.tets, out.bary);
        out.offsets.push_back(uint32_t(out.tets.size()));
      }
    }
    TetCandidates pruned;
    pruned.offsets.reserve(np + 1);
    pruned.offsets.push_back(0);
    for (const TetCandidates& c : part) {
      const auto base = uint32_t(pruned.tets.size());
      for (uint32_t end : c.offsets) pruned.offsets.push_back(base + end);
      pruned.tets.insert(pruned.tets.end(), c.tets.begin(), c.tets.end());
      pruned.bary.insert(pruned.bary.end(), c.bary.begin(), c.bary.end());
    }
    return pruned;
  }

  // The traversal of the 4-wide tree, points in Morton order.
  TetCandidates traverse(std::span<const float> vertices, std::span<const float> points,
                         const PointInTetParams& params) {
    // The refit, unless these are the last call's vertices and margin (the rest KDSM that
    // every rest embedding queries): comparing costs ~1 % of refitting.
    if (!boxes_current(vertices, params.margin)) {
      box_ = refit_tet_bvh(bvh_, tets_, vertices, params.margin);
      wide_box_ = bvh4_boxes(wide_, box_);
      box_vertices_.assign(vertices.begin(), vertices.end());
      box_margin_ = params.margin;
    }
    const std::vector<float>& box = box_;
    const size_t np = points.size() / 3;
    const std::vector<uint32_t> order = morton_order(points, box);
    const std::vector<float>& wide = wide_box_;
    constexpr size_t kBlock = 256;
    const size_t blocks = (np + kBlock - 1) / kBlock;
    std::vector<TetCandidates> part(blocks);
    const float lowest = -params.epsilon;
#pragma omp parallel for schedule(dynamic, 4)
    for (int64_t blk = 0; blk < int64_t(blocks); ++blk) {
      TetCandidates& out = part[size_t(blk)];
      const size_t p0 = size_t(blk) * kBlock, p1 = std::min(np, p0 + kBlock);
      out.offsets.push_back(0);
      uint32_t stack[128];  // 4-wide depth ~9: at most 3 per level waiting
      for (size_t slot = p0; slot < p1; ++slot) {
        const float* q = &points[3 * size_t(order[slot])];
        const size_t first = out.tets.size();
        auto leaf = [&](uint32_t n) {
          for (uint32_t i = bvh_.first[n]; i < bvh_.first[n] + bvh_.count[n]; ++i) {
            const uint32_t t = bvh_.leaf_tets[i];
            const uint32_t* c = &tets_[4 * size_t(t)];
            float l[4];
            if (!point_in_tet_bary(q, &vertices[3 * size_t(c[0])], &vertices[3 * size_t(c[1])],
                                   &vertices[3 * size_t(c[2])], &vertices[3 * size_t(c[3])], l)) {
              continue;
            }
            if (l[0] >= lowest && l[1] >= lowest && l[2] >= lowest && l[3] >= lowest) {
              out.tets.push_back(t);
              out.bary.insert(out.bary.end(), l, l + 4);
            }
          }
        };
        if (wide_.root & Bvh4::kLeaf) {
          // A one-leaf tree: its box decides.
          const float* bx = &box[0];
          if (wide_.root != Bvh4::kEmpty && q[0] >= bx[0] && q[1] >= bx[1] && q[2] >= bx[2] && q[0] <= bx[3] &&
              q[1] <= bx[4] && q[2] <= bx[5]) {
            leaf(wide_.root & ~Bvh4::kLeaf);
          }
        } else {
          const __m128 qx = _mm_set1_ps(q[0]), qy = _mm_set1_ps(q[1]), qz = _mm_set1_ps(q[2]);
          int top = 0;
          stack[top++] = wide_.root;
          while (top > 0) {
            const uint32_t k = stack[--top];
            const float* b = &wide[24 * size_t(k)];
            __m128 in = _mm_and_ps(_mm_cmpge_ps(qx, _mm_loadu_ps(b)), _mm_cmple_ps(qx, _mm_loadu_ps(b + 12)));
            in = _mm_and_ps(in, _mm_and_ps(_mm_cmpge_ps(qy, _mm_loadu_ps(b + 4)), _mm_cmple_ps(qy, _mm_loadu_ps(b + 16))));
            in = _mm_and_ps(in, _mm_and_ps(_mm_cmpge_ps(qz, _mm_loadu_ps(b + 8)), _mm_cmple_ps(qz, _mm_loadu_ps(b + 20))));
            for (int mask = _mm_movemask_ps(in); mask != 0; mask &= mask - 1) {
              const uint32_t c = wide_.child[4 * size_t(k) + size_t(__builtin_ctz(unsigned(mask)))];
              if (c & Bvh4::kLeaf) {
                leaf(c & ~Bvh4::kLeaf);
              } else {
                stack[top++] = c;
              }
            }
          }
        }
        // Ascending tet index within the point (traversal order is not).
        const size_t n = out.tets.size() - first;
        if (n > 1) {
          std::vector<uint32_t> order(n);
          for (size_t i = 0; i < n; ++i) order[i] = uint32_t(i);
          std::sort(order.begin(), order.end(),
                    [&](uint32_t x, uint32_t y) { return out.tets[first + x] < out.tets[first + y]; });
          std::vector<uint32_t> t(n);
          std::vector<float> l(4 * n);
          for (size_t i = 0; i < n; ++i) {
            t[i] = out.tets[first + order[i]];
            std::copy_n(&out.bary[4 * (first + order[i])], 4, &l[4 * i]);
          }
          std::copy(t.begin(), t.end(), out.tets.begin() + std::ptrdiff_t(first));
          std::copy(l.begin(), l.end(), out.bary.begin() + std::ptrdiff_t(4 * first));
        }
        out.offsets.push_back(uint32_t(out.tets.size()));
      }
    }
    // Back to point order: block b's k-th slot is point order[b·kBlock + k].
    TetCandidates all;
    all.offsets.assign(np + 1, 0);
    for (size_t b = 0; b < blocks; ++b) {
      for (size_t k = 0; k + 1 < part[b].offsets.size(); ++k) {
        all.offsets[order[b * kBlock + k] + 1] = part[b].offsets[k + 1] - part[b].offsets[k];
      }
    }
    for (size_t p = 0; p < np; ++p) all.offsets[p + 1] += all.offsets[p];
    all.tets.resize(all.offsets[np]);
    all.bary.resize(4 * size_t(all.offsets[np]));
    for (size_t b = 0; b < blocks; ++b) {
      const TetCandidates& c = part[b];
      for (size_t k = 0; k + 1 < c.offsets.size(); ++k) {
        const uint32_t at = all.offsets[order[b * kBlock + k]];
        std::copy(c.tets.begin() + c.offsets[k], c.tets.begin() + c.offsets[k + 1], all.tets.begin() + at);
        std::copy(c.bary.begin() + 4 * size_t(c.offsets[k]), c.bary.begin() + 4 * size_t(c.offsets[k + 1]),
                  all.bary.begin() + 4 * size_t(at));
      }
    }
    return all;
  }

  std::vector<uint32_t> tets_;
  TetBvh bvh_;
  Bvh4 wide_;
  std::vector<uint32_t> leaves_;           // the binary tree's leaf nodes
  SweepBlocks blocks_;                     // runs of leaves_ and their vertices
  std::vector<float> box_, wide_box_, box_vertices_;  // the last refit (binary, 4-wide) and its vertices
  float box_margin_ = NAN;
};

}  // namespace

std::unique_ptr<PointInTetKernel> make_point_in_tet_cpu() { return std::make_unique<PointInTetCpu>(); }

size_t count_inverted_tets(std::span<const uint32_t> tets, std::span<const float> v) {
  const size_t nt = tets.size() / 4, nv = v.size() / 3;
  auto inverted = [&](size_t t) {
    const float* a = &v[3 * size_t(tets[4 * t])];
    double e[3][3];
    for (int k = 0; k < 3; ++k) {
      const float* b = &v[3 * size_t(tets[4 * t + size_t(k) + 1])];
      for (int c = 0; c < 3; ++c) e[k][c] = double(b[c]) - double(a[c]);
    }
    const double det = e[0][0] * (e[1][1] * e[2][2] - e[1][2] * e[2][1]) -
                       e[0][1] * (e[1][0] * e[2][2] - e[1][2] * e[2][0]) +
                       e[0][2] * (e[1][0] * e[2][1] - e[1][1] * e[2][0]);
    return !(det > 0);
  };
  size_t n = 0, t = 0;
#if defined(__AVX512F__)
  // Eight tets a time where the build has AVX-512: each corner's eight 16-byte loads paired
  // into 256-bit rows (tets k and k + 4), transposed within halves into x, y and z of the
  // eight lanes, then the same double operations as below, eight lanes wide.
  for (; t + 8 <= nt; t += 8) {
    const uint32_t* q = &tets[4 * t];
    // A group that uses the last vertex goes one tet at a time. (Compares, not
    // _mm512_max_epu32 and its reduction, whose GCC 12 headers warn of an undefined input.)
    const __m512i last = _mm512_set1_epi32(int(uint32_t(nv - 1)));
    const __mmask16 high = _mm512_cmpge_epu32_mask(_mm512_loadu_si512(q), last) |
                           _mm512_cmpge_epu32_mask(_mm512_loadu_si512(q + 16), last);
    if (nv == 0 || high != 0) {
      for (size_t i = t; i < t + 8; ++i) n += inverted(i);
      continue;
    }
    __m512d c[4][3];  // [corner][axis], lane i: tet t + i (maskz: the plain forms' GCC 12 headers warn too)
    for (int corner = 0; corner < 4; ++corner) {
      __m128 row[8];
      for (int lane = 0; lane < 8; ++lane) row[lane] = _mm_loadu_ps(&v[3 * size_t(q[4 * lane + corner])]);
      const __m256 r0 = _mm256_set_m128(row[4], row[0]), r1 = _mm256_set_m128(row[5], row[1]);
      const __m256 r2 = _mm256_set_m128(row[6], row[2]), r3 = _mm256_set_m128(row[7], row[3]);
      const __m256 t0 = _mm256_unpacklo_ps(r0, r1), t1 = _mm256_unpackhi_ps(r0, r1);
      const __m256 t2 = _mm256_unpacklo_ps(r2, r3), t3 = _mm256_unpackhi_ps(r2, r3);
      c[corner][0] = _mm512_maskz_cvtps_pd(0xff, _mm256_shuffle_ps(t0, t2, _MM_SHUFFLE(1, 0, 1, 0)));
      c[corner][1] = _mm512_maskz_cvtps_pd(0xff, _mm256_shuffle_ps(t0, t2, _MM_SHUFFLE(3, 2, 3, 2)));
      c[corner][2] = _mm512_maskz_cvtps_pd(0xff, _mm256_shuffle_ps(t1, t3, _MM_SHUFFLE(1, 0, 1, 0)));
    }
    __m512d e[3][3];
    for (int k = 0; k < 3; ++k) {
      for (int a = 0; a < 3; ++a) e[k][a] = _mm512_sub_pd(c[k + 1][a], c[0][a]);
    }
    auto minor = [&](int r0, int c0, int r1, int c1) {
      return _mm512_sub_pd(_mm512_mul_pd(e[r0][c0], e[r1][c1]), _mm512_mul_pd(e[r0][c1], e[r1][c0]));
    };
    const __m512d det = _mm512_add_pd(_mm512_sub_pd(_mm512_mul_pd(e[0][0], minor(1, 1, 2, 2)),
                                                    _mm512_mul_pd(e[0][1], minor(1, 0, 2, 2))),
                                      _mm512_mul_pd(e[0][2], minor(1, 0, 2, 1)));
    const __mmask8 positive = _mm512_cmp_pd_mask(det, _mm512_setzero_pd(), _CMP_GT_OQ);
    n += 8 - size_t(__builtin_popcount(unsigned(positive)));
  }
#endif
#if defined(__AVX__)
  // Four tets a time: each corner one 16-byte load (x, y, z and the next vertex's x, so a
  // group using the last vertex goes alone), a transpose per corner, then the lanes in
  // double (AVX) by the same operations as `inverted`.
  for (; t + 4 <= nt; t += 4) {
    const uint32_t* q = &tets[4 * t];
    __m128i top = _mm_loadu_si128(reinterpret_cast<const __m128i*>(q));
    for (int k = 1; k < 4; ++k) top = _mm_max_epu32(top, _mm_loadu_si128(reinterpret_cast<const __m128i*>(q + 4 * k)));
    top = _mm_max_epu32(top, _mm_shuffle_epi32(top, _MM_SHUFFLE(1, 0, 3, 2)));
    top = _mm_max_epu32(top, _mm_shuffle_epi32(top, _MM_SHUFFLE(2, 3, 0, 1)));
    if (size_t(uint32_t(_mm_cvtsi128_si32(top))) + 1 >= nv) {
      for (size_t i = t; i < t + 4; ++i) n += inverted(i);
      continue;
    }
    __m128 c[4][4];  // [corner][lane], then [corner][axis] after the transpose
    for (int lane = 0; lane < 4; ++lane) {
      for (int corner = 0; corner < 4; ++corner) c[corner][lane] = _mm_loadu_ps(&v[3 * size_t(q[4 * lane + corner])]);
    }
    for (int corner = 0; corner < 4; ++corner) {
      _MM_TRANSPOSE4_PS(c[corner][0], c[corner][1], c[corner][2], c[corner][3]);
    }
    __m256d e[3][3];
    for (int k = 0; k < 3; ++k) {
      for (int a = 0; a < 3; ++a) e[k][a] = _mm256_sub_pd(_mm256_cvtps_pd(c[k + 1][a]), _mm256_cvtps_pd(c[0][a]));
    }
    auto minor = [&](int r0, int c0, int r1, int c1) {
      return _mm256_sub_pd(_mm256_mul_pd(e[r0][c0], e[r1][c1]), _mm256_mul_pd(e[r0][c1], e[r1][c0]));
    };
    const __m256d det = _mm256_add_pd(_mm256_sub_pd(_mm256_mul_pd(e[0][0], minor(1, 1, 2, 2)),
                                                    _mm256_mul_pd(e[0][1], minor(1, 0, 2, 2))),
                                      _mm256_mul_pd(e[0][2], minor(1, 0, 2, 1)));
    const int positive = _mm256_movemask_pd(_mm256_cmp_pd(det, _mm256_setzero_pd(), _CMP_GT_OQ));
    n += 4 - size_t(__builtin_popcount(unsigned(positive)));
  }
#endif
  for (; t < nt; ++t) n += inverted(t);
  return n;
}

}  // namespace kdsm::kernels
