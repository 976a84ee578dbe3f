// The parts of point_in_tet.h both backends share: the BVH's topology, the barycentric
// formula, the pruning rule, and the checks of the kernel interface.
#include "kernels/point_in_tet.h"

#include <chrono>
#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <string>

#include "base/error.h"
#include "kernels/morton.h"

namespace kdsm::kernels {

TetBvh build_tet_bvh(std::span<const float> rest, std::span<const uint32_t> tets, uint32_t leaf_size) {
  const size_t nt = tets.size() / 4;
  TetBvh bvh;
  bvh.leaf_size = std::max(1u, leaf_size);
  std::vector<std::array<float, 3>> centre(nt);
  std::array<float, 3> lo{INFINITY, INFINITY, INFINITY}, hi{-INFINITY, -INFINITY, -INFINITY};
  for (size_t t = 0; t < nt; ++t) {
    for (int a = 0; a < 3; ++a) {
      float s = 0;
      for (int c = 0; c < 4; ++c) s += rest[3 * tets[4 * t + size_t(c)] + size_t(a)];
      centre[t][size_t(a)] = s / 4;
      lo[size_t(a)] = std::min(lo[size_t(a)], centre[t][size_t(a)]);
      hi[size_t(a)] = std::max(hi[size_t(a)], centre[t][size_t(a)]);
    }
  }
  std::vector<uint32_t> code(nt);
  for (size_t t = 0; t < nt; ++t) {
    uint32_t cell[3];
    for (int a = 0; a < 3; ++a) {
      const float extent = hi[size_t(a)] - lo[size_t(a)];
      const float u = extent > 0 ? (centre[t][size_t(a)] - lo[size_t(a)]) / extent : 0.0f;
      cell[a] = morton_cell(u);
    }
    code[t] = morton_code(cell[0], cell[1], cell[2]);
  }
  bvh.leaf_tets.resize(nt);
  std::iota(bvh.leaf_tets.begin(), bvh.leaf_tets.end(), 0u);
  std::sort(bvh.leaf_tets.begin(), bvh.leaf_tets.end(), [&](uint32_t a, uint32_t b) {
    return code[a] != code[b] ? code[a] < code[b] : a < b;
  });

  // Breadth-first: a node covers leaf_tets[lo, hi); split at the middle.
  struct Range {
    uint32_t lo, hi;
  };
  std::vector<Range> level{{0, uint32_t(nt)}};
  bvh.level_start.push_back(0);
  while (!level.empty()) {
    std::vector<Range> next;
    const uint32_t next_first = uint32_t(bvh.first.size() + level.size());
    for (const Range& r : level) {
      const uint32_t n = r.hi - r.lo;
      if (n <= bvh.leaf_size) {
        bvh.first.push_back(r.lo);
        bvh.count.push_back(std::max(n, 0u));
      } else {
        bvh.first.push_back(next_first + uint32_t(next.size()));
        bvh.count.push_back(0);
        const uint32_t mid = r.lo + n / 2;
        // Split at the median along the longest axis of the range's centroids (ties by
        // tet index): tighter boxes than the Morton order's halves alone.
        std::array<float, 3> clo{INFINITY, INFINITY, INFINITY}, chi{-INFINITY, -INFINITY, -INFINITY};
        for (uint32_t i = r.lo; i < r.hi; ++i) {
          for (int a = 0; a < 3; ++a) {
            clo[size_t(a)] = std::min(clo[size_t(a)], centre[bvh.leaf_tets[i]][size_t(a)]);
            chi[size_t(a)] = std::max(chi[size_t(a)], centre[bvh.leaf_tets[i]][size_t(a)]);
          }
        }
        int axis = 0;
        for (int a = 1; a < 3; ++a) {
          if (chi[size_t(a)] - clo[size_t(a)] > chi[size_t(axis)] - clo[size_t(axis)]) axis = a;
        }
        std::nth_element(bvh.leaf_tets.begin() + r.lo, bvh.leaf_tets.begin() + mid,
                         bvh.leaf_tets.begin() + r.hi, [&](uint32_t x, uint32_t y) {
                           const float cx = centre[x][size_t(axis)], cy = centre[y][size_t(axis)];
                           return cx != cy ? cx < cy : x < y;
                         });
        next.push_back({r.lo, mid});
        next.push_back({mid, r.hi});
      }
    }
    bvh.level_start.push_back(uint32_t(bvh.first.size()));
    level = std::move(next);
  }
  return bvh;
}

std::vector<float> refit_tet_bvh(const TetBvh& bvh, std::span<const uint32_t> tets,
                                 std::span<const float> vertices, float margin) {
  std::vector<float> box(bvh.num_nodes() * 6);
  for (size_t d = bvh.depth(); d-- > 0;) {
    const auto n0 = int64_t(bvh.level_start[d]), n1 = int64_t(bvh.level_start[d + 1]);
    // Threads only for the wide levels: a parallel region costs more than a small level.
#pragma omp parallel for schedule(static) if (n1 - n0 >= 8192)
    for (int64_t n = n0; n < n1; ++n) {
      float* b = &box[size_t(n) * 6];
      for (int a = 0; a < 3; ++a) {
        b[a] = INFINITY;
        b[3 + a] = -INFINITY;
      }
      if (bvh.count[size_t(n)] > 0) {
        for (uint32_t i = bvh.first[size_t(n)]; i < bvh.first[size_t(n)] + bvh.count[size_t(n)]; ++i) {
          const uint32_t t = bvh.leaf_tets[i];
          for (int c = 0; c < 4; ++c) {
            const float* v = &vertices[3 * size_t(tets[4 * size_t(t) + size_t(c)])];
            for (int a = 0; a < 3; ++a) {
              b[a] = std::min(b[a], v[a]);
              b[3 + a] = std::max(b[3 + a], v[a]);
            }
          }
        }
        for (int a = 0; a < 3; ++a) {
          b[a] -= margin;
          b[3 + a] += margin;
        }
      } else {
        const float* l = &box[size_t(bvh.first[size_t(n)]) * 6];
        const float* r = l + 6;
        for (int a = 0; a < 3; ++a) {
          b[a] = std::min(l[a], r[a]);
          b[3 + a] = std::max(l[3 + a], r[3 + a]);
        }
      }
    }
  }
  return box;
}

// Compiled with -ffp-contract=off (kernels/CMakeLists.txt) so no multiply-add is fused:
// the shaders mark the same expressions `precise`, and both round every operation alike.
bool point_in_tet_bary(const float* p, const float* a, const float* b, const float* c,
                       const float* d, float* bary) {
  float A[3], B[3], C[3], D[3];
  for (int i = 0; i < 3; ++i) {
    A[i] = a[i] - p[i];
    B[i] = b[i] - p[i];
    C[i] = c[i] - p[i];
    D[i] = d[i] - p[i];
  }
  auto det = [](const float* x, const float* y, const float* z) {
    return x[0] * (y[1] * z[2] - y[2] * z[1]) + x[1] * (y[2] * z[0] - y[0] * z[2]) +
           x[2] * (y[0] * z[1] - y[1] * z[0]);
  };
  const float w[4] = {det(B, C, D), det(A, D, C), det(A, B, D), det(A, C, B)};
  const float sum = (w[0] + w[1]) + (w[2] + w[3]);
  if (!(std::abs(sum) > 1e-30f)) return false;
  for (int i = 0; i < 4; ++i) bary[i] = w[i] / sum;
  return true;
}

void prune_candidates(std::span<const uint32_t> tets, const TetCandidates& in, size_t point,
                      std::vector<uint32_t>& out_tets, std::vector<float>& out_bary) {
  const uint32_t begin = in.offsets[point], end = in.offsets[point + 1];
  const uint32_t n = end - begin;
  if (n <= 1) {  // most points: nothing to prune
    out_tets.insert(out_tets.end(), in.tets.begin() + begin, in.tets.begin() + end);
    out_bary.insert(out_bary.end(), in.bary.begin() + 4 * size_t(begin), in.bary.begin() + 4 * size_t(end));
    return;
  }
  // Order by minimum barycentric, largest first; ties by tet index.
  std::vector<uint32_t> order(n);
  std::vector<float> key(n);
  for (uint32_t i = 0; i < n; ++i) {
    order[i] = i;
    const float* l = &in.bary[4 * size_t(begin + i)];
    key[i] = std::min(std::min(l[0], l[1]), std::min(l[2], l[3]));
  }
  std::sort(order.begin(), order.end(), [&](uint32_t x, uint32_t y) {
    return key[x] != key[y] ? key[x] > key[y] : in.tets[begin + x] < in.tets[begin + y];
  });
  std::vector<uint8_t> gone(n, 0);
  for (uint32_t k = 0; k < n; ++k) {
    if (gone[order[k]]) continue;
    const uint32_t e = begin + order[k];
    const uint32_t t = in.tets[e];
    const float* l = &in.bary[4 * size_t(e)];
    out_tets.push_back(t);
    out_bary.insert(out_bary.end(), l, l + 4);
    int smallest = 0;
    for (int c = 1; c < 4; ++c) smallest = l[c] < l[smallest] ? c : smallest;
    uint32_t face[3];
    for (int c = 0, f = 0; c < 4; ++c) {
      if (c != smallest) face[f++] = tets[4 * size_t(t) + size_t(c)];
    }
    for (uint32_t j = k + 1; j < n; ++j) {
      if (gone[order[j]]) continue;
      const uint32_t* other = &tets[4 * size_t(in.tets[begin + order[j]])];
      bool shares = false;
      for (int c = 0; c < 4 && !shares; ++c) {
        shares = other[c] == face[0] || other[c] == face[1] || other[c] == face[2];
      }
      if (shares) gone[order[j]] = 1;
    }
  }
}

void PointInTetKernel::set_mesh(std::span<const uint32_t> tets, uint32_t num_vertices,
                                const TetBvh& bvh) {
  if (tets.size() % 4 || bvh.leaf_tets.size() != tets.size() / 4) {
    throw Error("embed", ErrorKind::kInput,
                "tets (" + std::to_string(tets.size()) + " indices) and BVH (" +
                    std::to_string(bvh.leaf_tets.size()) + " leaves) disagree");
  }
  for (size_t i = 0; i < tets.size(); ++i) {
    if (tets[i] >= num_vertices) {
      throw Error("embed", ErrorKind::kInput,
                  "tet " + std::to_string(i / 4) + " uses vertex " + std::to_string(tets[i]) +
                      " of " + std::to_string(num_vertices));
    }
  }
  num_vertices_ = num_vertices;
  num_tets_ = uint32_t(tets.size() / 4);
  mesh_tets_.assign(tets.begin(), tets.end());
  do_set_mesh(tets, bvh);
}

namespace {

void check_params(const PointInTetParams& params) {
  if (!(params.epsilon >= 0) || !(params.margin >= 0)) {
    throw Error("embed", ErrorKind::kInput, "point-in-tet: negative epsilon or margin");
  }
  if (!(params.sweep_cell > 0 && params.sweep_cell < 1e3f)) {
    throw Error("embed", ErrorKind::kInput,
                "point-in-tet: sweep cell scale " + std::to_string(params.sweep_cell) + " is outside (0, 1000)");
  }
}

double ms_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

void PointInTetKernel::run(std::span<const float> vertices, std::span<const float> points,
                           const PointInTetParams& params, TetCandidates* candidates,
                           TetCandidates* parents) {
  if (vertices.size() != size_t(num_vertices_) * 3 || points.size() % 3) {
    throw Error("embed", ErrorKind::kInput,
                "point-in-tet: " + std::to_string(vertices.size()) + " vertex floats for " +
                    std::to_string(num_vertices_) + " vertices, " + std::to_string(points.size()) +
                    " point floats");
  }
  check_params(params);
  const auto start = std::chrono::steady_clock::now();
  do_run(vertices, points, params, candidates, parents);
  tally_.add_run(ms_since(start), last_device_ms_);
}

void PointInTetKernel::run_batch(const BatchVertices& vertices, std::span<const std::span<const float>> points,
                                 const PointInTetParams& params, const PointInTetWant& want,
                                 std::span<PointInTetResult> results) {
  const size_t b = points.size(), pose_floats = size_t(num_vertices_) * 3;
  if (results.size() != b) {
    throw Error("embed", ErrorKind::kInput,
                "point-in-tet batch: " + std::to_string(results.size()) + " results for " + std::to_string(b) +
                    " poses");
  }
  if (vertices.floats() != pose_floats && vertices.floats() != b * pose_floats) {
    throw Error("embed", ErrorKind::kInput,
                "point-in-tet batch: " + std::to_string(vertices.floats()) + " vertex floats for " +
                    std::to_string(b) + " poses of " + std::to_string(num_vertices_) + " vertices");
  }
  if (vertices.device && !vertices.host.empty() && vertices.device->bytes() != vertices.host.size_bytes()) {
    throw Error("embed", ErrorKind::kInput,
                "point-in-tet batch: the device's vertices (" + std::to_string(vertices.device->bytes()) +
                    " bytes) are not the host's (" + std::to_string(vertices.host.size_bytes()) + ")");
  }
  for (size_t p = 0; p < b; ++p) {
    if (points[p].size() % 3) {
      throw Error("embed", ErrorKind::kInput,
                  "point-in-tet batch: pose " + std::to_string(p) + " has " + std::to_string(points[p].size()) +
                      " point floats");
    }
  }
  check_params(params);
  if (b == 0) return;
  const auto start = std::chrono::steady_clock::now();
  do_run_batch(vertices, points, params, want, results);
  if (!want.parent_barycentrics) {
    for (PointInTetResult& r : results) r.parents.bary.clear();
  }
  tally_.add_run(ms_since(start), last_device_ms_);
}

void PointInTetKernel::do_run_batch(const BatchVertices& vertices, std::span<const std::span<const float>> points,
                                    const PointInTetParams& params, const PointInTetWant& want,
                                    std::span<PointInTetResult> results) {
  const size_t pose_floats = size_t(num_vertices_) * 3;
  if (vertices.host.empty()) {
    throw Error("embed", ErrorKind::kInternal,
                "point-in-tet batch: the " + std::string(backend_name()) + " backend needs the vertices on the host");
  }
  const bool shared = vertices.host.size() == pose_floats;
  double device_ms = 0.0;
  for (size_t p = 0; p < points.size(); ++p) {
    PointInTetResult& r = results[p];
    const std::span<const float> v = vertices.host.subspan(shared ? 0 : p * pose_floats, pose_floats);
    do_run(v, points[p], params, &r.candidates, want.parents ? &r.parents : nullptr);
    r.inverted_tets = want.inverted_tets ? count_inverted_tets(mesh_tets_, v) : 0;
    if (!want.candidate_lists) {
      r.candidates.tets.clear();
      r.candidates.bary.clear();
    }
    if (!want.parents) r.parents = {};
    device_ms += last_device_ms_;
  }
  last_device_ms_ = device_ms;
}

}  // namespace kdsm::kernels
