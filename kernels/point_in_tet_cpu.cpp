// CPU backend of the point-in-tet query (point_in_tet.h): the oracle the Vulkan kernel is
// checked against. Refit level by level, then every point traverses the tree with a
// stack, points taken in Morton order (OpenMP over blocks of them), each block listing its
// hits; the lists are scattered back into point order, so the CSR does not depend on the
// thread count.
#include <omp.h>

#include <algorithm>
#include <chrono>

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

class PointInTetCpu final : public PointInTetKernel {
 public:
  std::string_view backend_name() const override { return "cpu"; }

 private:
  void do_set_mesh(std::span<const uint32_t> tets, const TetBvh& bvh) override {
    tets_.assign(tets.begin(), tets.end());
    bvh_ = bvh;
  }

  void do_run(std::span<const float> vertices, std::span<const float> points,
              const PointInTetParams& params, TetCandidates* candidates,
              TetCandidates* parents) override {
    const auto t0 = std::chrono::steady_clock::now();
    const std::vector<float> box = refit_tet_bvh(bvh_, tets_, vertices, params.margin);
    const size_t np = points.size() / 3;
    const std::vector<uint32_t> order = morton_order(points, box);
    constexpr size_t kBlock = 256;
    const size_t blocks = (np + kBlock - 1) / kBlock;
    std::vector<TetCandidates> part(blocks);
    const float lowest = -params.epsilon;
#pragma omp parallel for schedule(dynamic, 4)
    for (int64_t blk = 0; blk < int64_t(blocks); ++blk) {
      TetCandidates& out = part[size_t(blk)];
      const size_t p0 = size_t(blk) * kBlock, p1 = std::min(np, p0 + kBlock);
      out.offsets.push_back(0);
      uint32_t stack[64];
      for (size_t slot = p0; slot < p1; ++slot) {
        const float* q = &points[3 * size_t(order[slot])];
        const size_t first = out.tets.size();
        auto holds = [&](uint32_t n) {
          const float* b = &box[size_t(n) * 6];
          return !(q[0] < b[0] || q[1] < b[1] || q[2] < b[2] || q[0] > b[3] || q[1] > b[4] || q[2] > b[5]);
        };
        int top = 0;
        if (holds(0)) stack[top++] = 0;
        while (top > 0) {
          const uint32_t n = stack[--top];
          if (bvh_.count[n] == 0) {
            // The two children's boxes are adjacent: test both here, push those that hold q.
            const uint32_t c = bvh_.first[n];
            if (holds(c + 1)) stack[top++] = c + 1;
            if (holds(c)) stack[top++] = c;
            continue;
          }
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
};

}  // namespace

std::unique_ptr<PointInTetKernel> make_point_in_tet_cpu() { return std::make_unique<PointInTetCpu>(); }

}  // namespace kdsm::kernels
