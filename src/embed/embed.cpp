// Rest embedding and Method 1 (embed.h; paper §5–6).
#include "embed/embed.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace kdsm::embed {
namespace {

float min_of(const float* l) { return std::min(std::min(l[0], l[1]), std::min(l[2], l[3])); }

// splitmix64 of a key: Method 1's reproducible choice.
uint64_t mix(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

}  // namespace

void barycentric_double(const uint32_t* c, std::span<const float> v, const float* p, double* l) {
  double e[3][3], q[3];
  for (int a = 0; a < 3; ++a) {
    const double o = v[3 * size_t(c[0]) + size_t(a)];
    for (int k = 0; k < 3; ++k) e[k][a] = double(v[3 * size_t(c[k + 1]) + size_t(a)]) - o;
    q[a] = double(p[a]) - o;
  }
  auto det = [](const double* x, const double* y, const double* z) {
    return x[0] * (y[1] * z[2] - y[2] * z[1]) + x[1] * (y[2] * z[0] - y[0] * z[2]) +
           x[2] * (y[0] * z[1] - y[1] * z[0]);
  };
  const double full = det(e[0], e[1], e[2]);
  l[1] = det(q, e[1], e[2]) / full;
  l[2] = det(e[0], q, e[2]) / full;
  l[3] = det(e[0], e[1], q) / full;
  l[0] = 1.0 - l[1] - l[2] - l[3];
}


std::vector<Embedding> embed_points_batch(kernels::PointInTetKernel& kernel, std::span<const uint32_t> tets,
                                          std::span<const float> vertices,
                                          std::span<const std::span<const float>> point_sets,
                                          const kernels::PointInTetParams& params) {
  const size_t sets = point_sets.size();
  std::vector<Embedding> out(sets);
  std::vector<kernels::PointInTetResult> found(sets);
  const kernels::PointInTetWant lists{true, false};
  kernel.run_batch({vertices}, point_sets, params, lists, found);
  std::vector<std::vector<uint32_t>> missing(sets);
  for (size_t s = 0; s < sets; ++s) {
    const std::span<const float> points = point_sets[s];
    const kernels::TetCandidates& cand = found[s].candidates;
    Embedding& e = out[s];
    const size_t np = points.size() / 3;
    e.tet.assign(np, std::numeric_limits<uint32_t>::max());
    e.bary.assign(4 * np, 0.0f);
    for (size_t p = 0; p < np; ++p) {
      float best = -INFINITY;
      for (uint32_t i = cand.offsets[p]; i < cand.offsets[p + 1]; ++i) {
        const float m = min_of(&cand.bary[4 * size_t(i)]);
        if (m > best) {  // ties: the first, i.e. the lower tet index
          best = m;
          e.tet[p] = cand.tets[i];
          std::copy_n(&cand.bary[4 * size_t(i)], 4, &e.bary[4 * p]);
        }
      }
      if (cand.count(p) == 0) missing[s].push_back(uint32_t(p));
    }
  }
  // Outside every tet: the least-outside tet near it, clamped (every set's missing points
  // in one batch per margin).
  kernels::PointInTetParams wide = params;
  wide.epsilon = std::numeric_limits<float>::max();
  auto any_missing = [&] {
    return std::any_of(missing.begin(), missing.end(), [](const auto& m) { return !m.empty(); });
  };
  for (float margin = 0.02f; any_missing() && margin <= 0.64f; margin *= 2) {
    wide.margin = margin;
    std::vector<std::vector<float>> queries(sets);
    std::vector<std::span<const float>> spans(sets);
    for (size_t s = 0; s < sets; ++s) {
      for (uint32_t p : missing[s]) {
        queries[s].insert(queries[s].end(), &point_sets[s][3 * size_t(p)], &point_sets[s][3 * size_t(p)] + 3);
      }
      spans[s] = queries[s];
    }
    kernel.run_batch({vertices}, spans, wide, lists, found);
    for (size_t s = 0; s < sets; ++s) {
      const std::span<const float> points = point_sets[s];
      const kernels::TetCandidates& cand = found[s].candidates;
      Embedding& e = out[s];
      std::vector<uint32_t> still;
      for (size_t k = 0; k < missing[s].size(); ++k) {
        const uint32_t p = missing[s][k];
        if (cand.count(k) == 0) {
          still.push_back(p);
          continue;
        }
        // The tet whose clamped, renormalised barycentric point is nearest to p.
        double best = INFINITY;
        for (uint32_t i = cand.offsets[k]; i < cand.offsets[k + 1]; ++i) {
          float l[4], sum = 0;
          for (int c = 0; c < 4; ++c) sum += (l[c] = std::max(cand.bary[4 * size_t(i) + size_t(c)], 0.0f));
          double d2 = 0;
          for (int a = 0; a < 3; ++a) {
            double x = 0;
            for (int c = 0; c < 4; ++c) {
              x += double(l[c] / sum) * vertices[3 * size_t(tets[4 * size_t(cand.tets[i]) + size_t(c)]) + size_t(a)];
            }
            d2 += (x - points[3 * size_t(p) + size_t(a)]) * (x - points[3 * size_t(p) + size_t(a)]);
          }
          if (d2 < best) {
            best = d2;
            e.tet[p] = cand.tets[i];
            for (int c = 0; c < 4; ++c) e.bary[4 * size_t(p) + size_t(c)] = l[c] / sum;
          }
        }
        ++e.clamped;
      }
      missing[s] = std::move(still);
    }
  }
  // Farther than 64 cm from every tet: the first tet, its centroid (still counted).
  for (size_t s = 0; s < sets; ++s) {
    for (uint32_t p : missing[s]) {
      out[s].tet[p] = 0;
      std::fill_n(&out[s].bary[4 * size_t(p)], 4, 0.25f);
      ++out[s].clamped;
    }
  }
  return out;
}

Embedding embed_points(kernels::PointInTetKernel& kernel, std::span<const uint32_t> tets,
                       std::span<const float> vertices, std::span<const float> points,
                       const kernels::PointInTetParams& params) {
  const std::span<const float> one[1] = {points};
  return std::move(embed_points_batch(kernel, tets, vertices, one, params)[0]);
}

std::vector<float> apply_embedding(const Embedding& e, std::span<const uint32_t> tets,
                                   std::span<const float> vertices) {
  std::vector<float> out(3 * e.tet.size(), 0.0f);
  for (size_t p = 0; p < e.tet.size(); ++p) {
    for (int c = 0; c < 4; ++c) {
      const float* v = &vertices[3 * size_t(tets[4 * size_t(e.tet[p]) + size_t(c)])];
      for (int a = 0; a < 3; ++a) out[3 * p + size_t(a)] += e.bary[4 * p + size_t(c)] * v[a];
    }
  }
  return out;
}

Method1Result run_method1(kernels::PointInTetKernel& kernel, std::span<const uint32_t> tets,
                          std::span<const float> rest_vertices,
                          std::span<const float> deformed_vertices, std::span<const float> gt,
                          std::span<const float> rest_cloth, uint64_t seed, uint64_t pose,
                          const kernels::PointInTetParams& params) {
  const std::span<const float> points[1] = {gt};
  kernels::PointInTetResult found[1];
  kernel.run_batch({deformed_vertices}, points, params, kernels::PointInTetWant{false, true, false, true}, found);
  return method1_from(std::move(found[0]), tets, rest_vertices, deformed_vertices, gt, rest_cloth, seed, pose);
}

Method1Result method1_from(kernels::PointInTetResult&& found, std::span<const uint32_t> tets,
                           std::span<const float> rest_vertices, std::span<const float> deformed_vertices,
                           std::span<const float> gt, std::span<const float> rest_cloth, uint64_t seed,
                           uint64_t pose) {
  const size_t np = gt.size() / 3;
  Method1Result r;
  const kernels::TetCandidates& cand = found.candidates;
  r.parents = std::move(found.parents);
  r.um.assign(3 * np, NAN);
  r.d.assign(3 * np, NAN);
  r.parent.assign(np, std::numeric_limits<uint32_t>::max());
  r.parent_bary.assign(4 * np, NAN);
  r.stats.inverted_tets = found.inverted_tets;
  // First the counts and each point's chosen parent, in point order (the lists are read
  // in order); then the arithmetic, whose tets and corners lie anywhere in the mesh: each
  // point prefetches the tet of a point kAhead later and the corners of one kAhead / 2
  // later, whose tet it prefetched before. The same operations in the same order.
  for (size_t p = 0; p < np; ++p) {
    const size_t nc = cand.count(p), npar = r.parents.count(p);
    ++r.stats.candidates[std::min<size_t>(nc, 2)];
    ++r.stats.parents[std::min<size_t>(npar, 2)];
    r.stats.largest_list = std::max(r.stats.largest_list, nc);
    if (npar == 0) continue;
    const uint64_t pick = mix(mix(mix(seed) ^ pose) ^ p) % npar;
    r.parent[p] = r.parents.tets[r.parents.offsets[p] + uint32_t(pick)];
  }
  constexpr size_t kAhead = 16;
  const uint32_t none = std::numeric_limits<uint32_t>::max();
  for (size_t p = 0; p < np; ++p) {
    if (p + kAhead < np && r.parent[p + kAhead] != none) {
      __builtin_prefetch(&tets[4 * size_t(r.parent[p + kAhead])]);
    }
    if (p + kAhead / 2 < np && r.parent[p + kAhead / 2] != none) {
      const uint32_t* c = &tets[4 * size_t(r.parent[p + kAhead / 2])];
      for (int k = 0; k < 4; ++k) {
        __builtin_prefetch(&deformed_vertices[3 * size_t(c[k])]);
        __builtin_prefetch(&rest_vertices[3 * size_t(c[k])]);
      }
    }
    const uint32_t t = r.parent[p];
    if (t == none) continue;
    // The chosen parent's barycentrics again in double (the query's float ones found it):
    // u^m is then exact to float rounding, as the paper's round trip asks.
    double l[4];
    barycentric_double(&tets[4 * size_t(t)], deformed_vertices, &gt[3 * p], l);
    for (int c = 0; c < 4; ++c) r.parent_bary[4 * p + size_t(c)] = float(l[c]);
    for (int a = 0; a < 3; ++a) {
      double u = 0;
      for (int c = 0; c < 4; ++c) u += l[c] * rest_vertices[3 * size_t(tets[4 * size_t(t) + size_t(c)]) + size_t(a)];
      r.um[3 * p + size_t(a)] = float(u);
      r.d[3 * p + size_t(a)] = float(u - rest_cloth[3 * p + size_t(a)]);
    }
  }
  return r;
}

}  // namespace kdsm::embed
