// CPU backend of the point-in-tet query (point_in_tet.h): the oracle the Vulkan kernel is
// checked against. Refit level by level, then every point traverses the tree with a
// stack, points taken in Morton order (OpenMP over blocks of them), each block listing its
// hits; the lists are scattered back into point order, so the CSR does not depend on the
// thread count.
#include <immintrin.h>
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include "morton.h"
#include "point_in_tet.h"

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
      cell[a] = uint32_t(std::clamp(u, 0.0f, 1.0f) * 1023.0f);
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

class PointInTetCpu final : public PointInTetKernel {
 public:
  std::string_view backend_name() const override { return "cpu"; }

 private:
  void do_set_mesh(std::span<const uint32_t> tets, const TetBvh& bvh) override {
    tets_.assign(tets.begin(), tets.end());
    bvh_ = bvh;
    wide_ = collapse(bvh_);
    box_vertices_.clear();
  }

  void do_run(std::span<const float> vertices, std::span<const float> points,
              const PointInTetParams& params, TetCandidates* candidates,
              TetCandidates* parents) override {
    const auto t0 = std::chrono::steady_clock::now();
    // The refit, unless these are the last call's vertices and margin (the rest KDSM that
    // every rest embedding queries): comparing costs ~1 % of refitting.
    if (!(params.margin == box_margin_ && vertices.size() == box_vertices_.size() &&
          std::equal(vertices.begin(), vertices.end(), box_vertices_.begin()))) {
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
    if (parents) {
      TetCandidates pruned;
      pruned.offsets.reserve(np + 1);
      pruned.offsets.push_back(0);
      for (size_t p = 0; p < np; ++p) {
        prune_candidates(tets_, all, p, pruned.tets, pruned.bary);
        pruned.offsets.push_back(uint32_t(pruned.tets.size()));
      }
      *parents = std::move(pruned);
    }
    if (candidates) *candidates = std::move(all);
    last_device_ms_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  }

  std::vector<uint32_t> tets_;
  TetBvh bvh_;
  Bvh4 wide_;
  std::vector<float> box_, wide_box_, box_vertices_;  // the last refit (binary, 4-wide) and its vertices
  float box_margin_ = NAN;
};

}  // namespace

std::unique_ptr<PointInTetKernel> make_point_in_tet_cpu() { return std::make_unique<PointInTetCpu>(); }

}  // namespace kdsm::kernels
