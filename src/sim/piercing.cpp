// Piercing edges (piercing.h): a dense grid of triangle boxes, each edge's box looked up.
#include "sim/piercing.h"

#include <algorithm>
#include <array>
#include <cmath>

namespace kdsm::sim {
namespace {

// Six times the signed volume of (a, b, c, d): positive when d is on the side abc's normal
// (counter-clockwise) points to.
double orient(const double* a, const double* b, const double* c, const double* d) {
  const double ab[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
  const double ac[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
  const double ad[3] = {d[0] - a[0], d[1] - a[1], d[2] - a[2]};
  return ab[0] * (ac[1] * ad[2] - ac[2] * ad[1]) - ab[1] * (ac[0] * ad[2] - ac[2] * ad[0]) +
         ab[2] * (ac[0] * ad[1] - ac[1] * ad[0]);
}

}  // namespace

std::vector<uint32_t> mesh_edges(std::span<const uint32_t> triangles) {
  std::vector<std::pair<uint32_t, uint32_t>> e;
  e.reserve(triangles.size());
  for (size_t f = 0; f + 2 < triangles.size(); f += 3) {
    for (int k = 0; k < 3; ++k) e.push_back(std::minmax(triangles[f + size_t(k)], triangles[f + size_t((k + 1) % 3)]));
  }
  std::sort(e.begin(), e.end());
  e.erase(std::unique(e.begin(), e.end()), e.end());
  std::vector<uint32_t> out;
  out.reserve(2 * e.size());
  for (const auto& [a, b] : e) {
    out.push_back(a);
    out.push_back(b);
  }
  return out;
}

bool segment_pierces_triangle(const double* p, const double* q, const double* a, const double* b, const double* c) {
  const double sp = orient(a, b, c, p), sq = orient(a, b, c, q);
  if (!((sp > 0 && sq < 0) || (sp < 0 && sq > 0))) return false;
  // The line pq passes inside abc when it turns the same way around all three edges.
  const double u = orient(p, q, a, b), v = orient(p, q, b, c), w = orient(p, q, c, a);
  return (u > 0 && v > 0 && w > 0) || (u < 0 && v < 0 && w < 0);
}

uint32_t count_piercing_edges(std::span<const double> ev, std::span<const uint32_t> edges, std::span<const double> tv,
                              std::span<const uint32_t> triangles, bool same_mesh) {
  const size_t nf = triangles.size() / 3, ne = edges.size() / 2;
  if (nf == 0 || ne == 0) return 0;
  // The grid: the triangles' bounds, cells about twice the mean triangle box, at most
  // ~2M cells.
  std::array<double, 3> lo{INFINITY, INFINITY, INFINITY}, hi{-INFINITY, -INFINITY, -INFINITY};
  double extent = 0;
  for (size_t f = 0; f < nf; ++f) {
    std::array<double, 3> tlo{INFINITY, INFINITY, INFINITY}, thi{-INFINITY, -INFINITY, -INFINITY};
    for (int k = 0; k < 3; ++k) {
      for (int d = 0; d < 3; ++d) {
        const double x = tv[3 * triangles[3 * f + size_t(k)] + size_t(d)];
        tlo[size_t(d)] = std::min(tlo[size_t(d)], x);
        thi[size_t(d)] = std::max(thi[size_t(d)], x);
      }
    }
    for (size_t d = 0; d < 3; ++d) {
      lo[d] = std::min(lo[d], tlo[d]);
      hi[d] = std::max(hi[d], thi[d]);
      extent += thi[d] - tlo[d];
    }
  }
  if (!(std::isfinite(lo[0]) && std::isfinite(lo[1]) && std::isfinite(lo[2]) && std::isfinite(hi[0]) &&
        std::isfinite(hi[1]) && std::isfinite(hi[2]))) {
    return 0;
  }
  double cell = std::max(2 * extent / (3 * double(nf)), 1e-6);
  std::array<int64_t, 3> dims{};
  for (;;) {
    for (size_t d = 0; d < 3; ++d) dims[d] = int64_t((hi[d] - lo[d]) / cell) + 1;
    if (dims[0] * dims[1] * dims[2] <= (int64_t(1) << 21)) break;
    cell *= 1.5;
  }
  auto cell_of = [&](double x, size_t d) {
    return std::clamp(int64_t(std::floor((x - lo[d]) / cell)), int64_t(0), dims[d] - 1);
  };
  auto index = [&](int64_t i, int64_t j, int64_t k) { return size_t((k * dims[1] + j) * dims[0] + i); };
  const size_t cells = size_t(dims[0] * dims[1] * dims[2]);
  std::vector<uint32_t> start(cells + 1, 0), items;
  auto each_cell = [&](const std::array<double, 3>& blo, const std::array<double, 3>& bhi, auto&& fn) {
    const int64_t i0 = cell_of(blo[0], 0), i1 = cell_of(bhi[0], 0), j0 = cell_of(blo[1], 1), j1 = cell_of(bhi[1], 1),
                  k0 = cell_of(blo[2], 2), k1 = cell_of(bhi[2], 2);
    for (int64_t k = k0; k <= k1; ++k) {
      for (int64_t j = j0; j <= j1; ++j) {
        for (int64_t i = i0; i <= i1; ++i) fn(index(i, j, k));
      }
    }
  };
  auto tri_box = [&](size_t f, std::array<double, 3>& blo, std::array<double, 3>& bhi) {
    blo = {INFINITY, INFINITY, INFINITY};
    bhi = {-INFINITY, -INFINITY, -INFINITY};
    for (int k = 0; k < 3; ++k) {
      for (size_t d = 0; d < 3; ++d) {
        const double x = tv[3 * triangles[3 * f + size_t(k)] + d];
        blo[d] = std::min(blo[d], x);
        bhi[d] = std::max(bhi[d], x);
      }
    }
  };
  std::array<double, 3> blo{}, bhi{};
  for (size_t f = 0; f < nf; ++f) {
    tri_box(f, blo, bhi);
    each_cell(blo, bhi, [&](size_t c) { ++start[c + 1]; });
  }
  for (size_t c = 0; c < cells; ++c) start[c + 1] += start[c];
  items.resize(start[cells]);
  {
    std::vector<uint32_t> fill(start.begin(), start.end() - 1);
    for (size_t f = 0; f < nf; ++f) {
      tri_box(f, blo, bhi);
      each_cell(blo, bhi, [&](size_t c) { items[fill[c]++] = uint32_t(f); });
    }
  }
  uint32_t count = 0;
  for (size_t e = 0; e < ne; ++e) {
    const uint32_t a = edges[2 * e], b = edges[2 * e + 1];
    const double* p = &ev[3 * size_t(a)];
    const double* q = &ev[3 * size_t(b)];
    for (size_t d = 0; d < 3; ++d) {
      blo[d] = std::min(p[d], q[d]);
      bhi[d] = std::max(p[d], q[d]);
    }
    if (!(std::isfinite(blo[0]) && std::isfinite(blo[1]) && std::isfinite(blo[2]) && std::isfinite(bhi[0]) &&
          std::isfinite(bhi[1]) && std::isfinite(bhi[2]))) {
      continue;
    }
    bool hit = false;
    each_cell(blo, bhi, [&](size_t c) {
      for (uint32_t i = start[c]; i < start[c + 1] && !hit; ++i) {
        const uint32_t f = items[i];
        const uint32_t* t = &triangles[3 * size_t(f)];
        if (same_mesh && (t[0] == a || t[1] == a || t[2] == a || t[0] == b || t[1] == b || t[2] == b)) continue;
        hit = segment_pierces_triangle(p, q, &tv[3 * size_t(t[0])], &tv[3 * size_t(t[1])], &tv[3 * size_t(t[2])]);
      }
    });
    count += hit ? 1 : 0;
  }
  return count;
}

}  // namespace kdsm::sim
