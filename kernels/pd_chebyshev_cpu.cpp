// Preconditioned Chebyshev iteration for the projective-dynamics global step
// (pd_chebyshev.h). Sums run in double per vertex in CSR order, so the result is the same
// for any thread count.
#include <algorithm>
#include <cmath>
#include <string>

#include "base/error.h"
#include "kernels/pd_chebyshev.h"

namespace kdsm::kernels {

void validate_pd_system(const PdChebyshevSystem& s) {
  auto fail = [](const std::string& what) { throw Error("sim", ErrorKind::kInput, "PD system: " + what); };
  const size_t n = s.num_vertices();
  if (s.offsets.size() != n + 1 || s.offsets.front() != 0 || s.offsets.back() != s.neighbours.size() ||
      s.values.size() != s.neighbours.size()) {
    fail("offsets, columns and values do not agree");
  }
  for (size_t i = 0; i < n; ++i) {
    if (s.offsets[i] > s.offsets[i + 1]) fail("offsets decrease at vertex " + std::to_string(i));
    if (!(s.diagonal[i] > 0) || !std::isfinite(s.diagonal[i])) fail("diagonal not positive at vertex " + std::to_string(i));
    for (uint32_t k = s.offsets[i]; k < s.offsets[i + 1]; ++k) {
      if (s.neighbours[k] >= n || s.neighbours[k] == i || !std::isfinite(s.values[k])) {
        fail("bad entry " + std::to_string(k) + " of vertex " + std::to_string(i));
      }
    }
  }
  if (!(s.lower > 0 && s.lower <= 1 && s.upper >= 1 && std::isfinite(s.upper))) fail("bad eigenvalue interval");
}

namespace {

// out = D⁻¹ ((A + E) v) or D⁻¹ (b − (A + E) v) (with_b), per vertex and coordinate.
void apply(const PdChebyshevSystem& s, std::span<const float> extra, const float* b, const double* v, double* out) {
  const ptrdiff_t n = ptrdiff_t(s.num_vertices());
  const bool parallel = s.num_vertices() >= kPdParallelVertices;
#pragma omp parallel for schedule(static) if (parallel)
  for (ptrdiff_t i = 0; i < n; ++i) {
    const double d = double(s.diagonal[size_t(i)]) + (extra.empty() ? 0.0 : double(extra[size_t(i)]));
    double acc[3] = {d * v[3 * i], d * v[3 * i + 1], d * v[3 * i + 2]};
    for (uint32_t k = s.offsets[size_t(i)]; k < s.offsets[size_t(i) + 1]; ++k) {
      const double a = s.values[k];
      const size_t j = s.neighbours[k];
      for (int c = 0; c < 3; ++c) acc[c] += a * v[3 * j + size_t(c)];
    }
    for (int c = 0; c < 3; ++c) {
      out[3 * i + c] = (b ? double(b[3 * i + c]) - acc[c] : acc[c]) / d;
    }
  }
}

// The coarse correction over uniform translations: x += t with t (one 3-vector) minimising
// the energy error along them, t = Σ_i r_i / Σ_ij (A + E)_ij, r the residual b − (A + E)x.
// Sums in vertex order: the same bytes for any thread count.
void translate(const PdChebyshevSystem& s, std::span<const float> extra, std::span<const float> b, std::vector<double>& x,
               double weight_sum) {
  const size_t n = s.num_vertices();
  double moved[3] = {0, 0, 0};
  for (size_t i = 0; i < n; ++i) {
    const double d = double(s.diagonal[i]) + (extra.empty() ? 0.0 : double(extra[i]));
    for (int c = 0; c < 3; ++c) {
      double acc = d * x[3 * i + size_t(c)];
      for (uint32_t k = s.offsets[i]; k < s.offsets[i + 1]; ++k) acc += double(s.values[k]) * x[3 * s.neighbours[k] + size_t(c)];
      moved[c] += double(b[3 * i + size_t(c)]) - acc;
    }
  }
  for (size_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) x[3 * i + size_t(c)] += moved[c] / weight_sum;
  }
}

}  // namespace

void pd_chebyshev_cpu(const PdChebyshevSystem& s, std::span<const float> extra, std::span<const float> b, std::span<float> x,
                      uint32_t iterations) {
  const size_t n3 = 3 * s.num_vertices();
  std::vector<double> xd(x.begin(), x.end()), r(n3), d(n3), ad(n3);
  // 1ᵀ(A + E)1: every entry of the matrix.
  double weight_sum = 0;
  for (size_t i = 0; i < s.num_vertices(); ++i) {
    weight_sum += double(s.diagonal[i]) + (extra.empty() ? 0.0 : double(extra[i]));
    for (uint32_t k = s.offsets[i]; k < s.offsets[i + 1]; ++k) weight_sum += double(s.values[k]);
  }
  translate(s, extra, b, xd, weight_sum);
  const double theta = 0.5 * (s.upper + s.lower), delta = 0.5 * (s.upper - s.lower);
  apply(s, extra, b.data(), xd.data(), r.data());
  if (delta <= 0) {  // D⁻¹A = I: one Jacobi step is exact
    for (size_t i = 0; i < n3; ++i) x[i] = float(xd[i] + r[i]);
    return;
  }
  const double sigma = theta / delta;
  double rho = 1.0 / sigma;
  for (size_t i = 0; i < n3; ++i) d[i] = r[i] / theta;
  for (uint32_t k = 0; k < iterations; ++k) {
    for (size_t i = 0; i < n3; ++i) xd[i] += d[i];
    if (k + 1 == iterations) break;
    apply(s, extra, nullptr, d.data(), ad.data());
    const double next = 1.0 / (2.0 * sigma - rho);
    for (size_t i = 0; i < n3; ++i) {
      r[i] -= ad[i];
      d[i] = next * rho * d[i] + 2.0 * next / delta * r[i];
    }
    rho = next;
  }
  translate(s, extra, b, xd, weight_sum);
  for (size_t i = 0; i < n3; ++i) x[i] = float(xd[i]);
}

double pd_residual(const PdChebyshevSystem& s, std::span<const float> extra, std::span<const float> b,
                   std::span<const float> x) {
  double worst = 0;
  for (size_t i = 0; i < s.num_vertices(); ++i) {
    const double dg = double(s.diagonal[i]) + (extra.empty() ? 0.0 : double(extra[i]));
    for (int c = 0; c < 3; ++c) {
      double acc = dg * x[3 * i + size_t(c)];
      for (uint32_t k = s.offsets[i]; k < s.offsets[i + 1]; ++k) acc += double(s.values[k]) * x[3 * s.neighbours[k] + size_t(c)];
      worst = std::max(worst, std::abs(acc - double(b[3 * i + size_t(c)])));
    }
  }
  return worst;
}

}  // namespace kdsm::kernels
