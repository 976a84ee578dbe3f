// CPU oracle of the Poisson morph's Jacobi sweeps (poisson_jacobi.h): two buffers, every
// free vertex read from the old and written to the new, OpenMP over vertices — the order a
// GPU kernel follows, so the iterates match. Compiled with -ffp-contract=off
// (kernels/CMakeLists.txt): no multiply-add is fused, each operation rounds as the shader's
// `precise` expressions do (compute_shaders/poisson_jacobi.comp).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <utility>

#include "kernels/poisson_jacobi.h"

namespace kdsm::kernels {

PoissonJacobiSystem uniform_laplacian(std::span<const uint32_t> triangles, size_t num_vertices) {
  std::vector<std::pair<uint32_t, uint32_t>> edges;
  edges.reserve(triangles.size() * 2);
  for (size_t f = 0; f + 2 < triangles.size(); f += 3) {
    for (int c = 0; c < 3; ++c) {
      const uint32_t a = triangles[f + size_t(c)], b = triangles[f + size_t((c + 1) % 3)];
      edges.emplace_back(a, b);
      edges.emplace_back(b, a);
    }
  }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  PoissonJacobiSystem s;
  s.offsets.assign(num_vertices + 1, 0);
  for (const auto& [a, b] : edges) ++s.offsets[a + 1];
  for (size_t v = 0; v < num_vertices; ++v) s.offsets[v + 1] += s.offsets[v];
  s.neighbours.reserve(edges.size());
  for (const auto& e : edges) s.neighbours.push_back(e.second);
  s.weights.assign(edges.size(), 1.0f);
  s.fixed.assign(num_vertices, 0);
  return s;
}

PoissonJacobiSystem cotangent_laplacian(std::span<const float> v, std::span<const uint32_t> triangles,
                                 float floor) {
  const size_t nv = v.size() / 3;
  PoissonJacobiSystem s = uniform_laplacian(triangles, nv);
  // Σ ½ cot of the angle opposite each directed edge, accumulated per neighbour entry.
  std::fill(s.weights.begin(), s.weights.end(), 0.0f);
  auto entry = [&](uint32_t a, uint32_t b) {
    const auto first = s.neighbours.begin() + s.offsets[a], last = s.neighbours.begin() + s.offsets[a + 1];
    return size_t(std::lower_bound(first, last, b) - s.neighbours.begin());
  };
  for (size_t f = 0; f + 2 < triangles.size(); f += 3) {
    for (int c = 0; c < 3; ++c) {
      const uint32_t o = triangles[f + size_t(c)], a = triangles[f + size_t((c + 1) % 3)],
                     b = triangles[f + size_t((c + 2) % 3)];
      double e1[3], e2[3];
      for (int k = 0; k < 3; ++k) {
        e1[k] = double(v[3 * size_t(a) + size_t(k)]) - v[3 * size_t(o) + size_t(k)];
        e2[k] = double(v[3 * size_t(b) + size_t(k)]) - v[3 * size_t(o) + size_t(k)];
      }
      const double dot = e1[0] * e2[0] + e1[1] * e2[1] + e1[2] * e2[2];
      const double cx = e1[1] * e2[2] - e1[2] * e2[1], cy = e1[2] * e2[0] - e1[0] * e2[2],
                   cz = e1[0] * e2[1] - e1[1] * e2[0];
      const double cross = std::sqrt(cx * cx + cy * cy + cz * cz);
      const float half_cot = cross > 0 ? float(0.5 * dot / cross) : 0.0f;
      s.weights[entry(a, b)] += half_cot;
      s.weights[entry(b, a)] += half_cot;
    }
  }
  for (float& w : s.weights) w = std::max(w, floor);
  return s;
}

PoissonJacobiReport jacobi_cpu(const PoissonJacobiSystem& s, std::span<float> x, const PoissonJacobiParams& params) {
  const size_t nv = s.num_vertices();
  // Only free vertices change: both iterates start as x, so a sweep visits the free list
  // and the fixed entries stay equal in both without being copied.
  std::vector<uint32_t> free;
  for (size_t v = 0; v < nv; ++v) {
    if (!s.fixed[v]) free.push_back(uint32_t(v));
  }
  std::vector<float> next(x.begin(), x.end());
  PoissonJacobiReport report;
  float* cur = x.data();
  float* out = next.data();
  const auto nf = int64_t(free.size());
  while (report.sweeps < params.max_sweeps) {
    const bool check = (report.sweeps + 1) % params.check_every == 0;
    float change = 0;
    // Threads only where a sweep outweighs a parallel region's cost.
#pragma omp parallel for schedule(static) reduction(max : change) if (nf >= 4096)
    for (int64_t i = 0; i < nf; ++i) {
      const size_t v = free[size_t(i)];
      float sum[3] = {0, 0, 0}, w = 0;
      for (uint32_t k = s.offsets[v]; k < s.offsets[v + 1]; ++k) {
        const float wk = s.weights[k];
        const float* n = &cur[3 * size_t(s.neighbours[k])];
        for (int c = 0; c < 3; ++c) sum[c] += wk * n[c];
        w += wk;
      }
      for (int c = 0; c < 3; ++c) {
        const float old = cur[3 * v + size_t(c)];
        const float value = w > 0 ? (1 - params.omega) * old + params.omega * (sum[c] / w) : old;
        out[3 * v + size_t(c)] = value;
        change = std::max(change, std::abs(value - old));
      }
    }
    std::swap(cur, out);
    ++report.sweeps;
    if (check) {
      report.last_change = change;
      if (change < params.tolerance) {
        report.converged = true;
        break;
      }
    }
  }
  if (cur != x.data()) std::copy(cur, cur + x.size(), x.data());
  return report;
}

namespace {

class CpuPoissonJacobiKernel final : public PoissonJacobiKernel {
 public:
  std::string_view backend_name() const override { return "cpu"; }

 protected:
  void do_set_system(const PoissonJacobiSystem& system) override { system_ = system; }
  void do_set_fixed(std::span<const uint8_t> fixed) override { system_.fixed.assign(fixed.begin(), fixed.end()); }

  PoissonJacobiReport do_run(std::span<float> x, const PoissonJacobiParams& params) override {
    const auto t0 = std::chrono::steady_clock::now();
    const PoissonJacobiReport report = jacobi_cpu(system_, x, params);
    last_device_ms_ =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return report;
  }

  // The fields in turn, each on its own mask (the kept one put back after).
  std::vector<PoissonJacobiReport> do_run_batch(std::span<const std::span<const uint8_t>> masks,
                                         std::span<const std::span<float>> xs, const PoissonJacobiParams& params) override {
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<uint8_t> kept = system_.fixed;
    std::vector<PoissonJacobiReport> reports;
    for (size_t b = 0; b < xs.size(); ++b) {
      system_.fixed.assign(masks[b].begin(), masks[b].end());
      reports.push_back(jacobi_cpu(system_, xs[b], params));
    }
    system_.fixed = std::move(kept);
    last_device_ms_ =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return reports;
  }

 private:
  PoissonJacobiSystem system_;
};

}  // namespace

std::unique_ptr<PoissonJacobiKernel> make_jacobi_cpu() { return std::make_unique<CpuPoissonJacobiKernel>(); }

}  // namespace kdsm::kernels
