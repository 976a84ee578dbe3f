// The Hybrid method (hybrid.h; paper §6).
#include "embed/hybrid.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "embed/embed.h"
#include "error.h"

namespace kdsm::embed {
namespace {

using Vec3 = Eigen::Vector3d;

Vec3 at(std::span<const float> a, size_t i) { return Vec3(a[3 * i], a[3 * i + 1], a[3 * i + 2]); }

struct Mesh {
  std::span<const uint32_t> tets;
  std::span<const float> rest, deformed, gt;
};

// u^m of parent entry e of vertex p: Σ λ_k v_k^m, λ of the GT vertex in the deformed tet.
Vec3 material(const kernels::TetCandidates& parents, size_t p, uint32_t e, const Mesh& m) {
  const uint32_t* t = &m.tets[4 * size_t(parents.tets[e])];
  double l[4];
  barycentric_double(t, m.deformed, &m.gt[3 * p], l);
  Vec3 u = Vec3::Zero();
  for (int c = 0; c < 4; ++c) u += l[c] * at(m.rest, t[c]);
  return u;
}

// The parent entry of vertex p nearest `to`, and its distance.
std::pair<uint32_t, double> nearest(const kernels::TetCandidates& parents, size_t p, const Vec3& to,
                                    const Mesh& m) {
  std::pair<uint32_t, double> best{UINT32_MAX, INFINITY};
  for (uint32_t e = parents.offsets[p]; e < parents.offsets[p + 1]; ++e) {
    const double d = (material(parents, p, e, m) - to).norm();
    if (d < best.second) best = {e, d};
  }
  return best;
}

}  // namespace

kernels::JacobiSystem morph_laplacian(const HybridConfig& config, std::span<const float> rest_cloth,
                                      std::span<const uint32_t> triangles) {
  return config.cotangent ? kernels::cotangent_laplacian(rest_cloth, triangles)
                          : kernels::uniform_laplacian(triangles, rest_cloth.size() / 3);
}

HybridResult run_hybrid(const HybridConfig& config, const kernels::TetCandidates& parents,
                        std::span<const uint32_t> tets, std::span<const float> rest_vertices,
                        std::span<const float> deformed_vertices, std::span<const float> gt,
                        std::span<const float> um2, std::span<const float> rest_cloth,
                        std::span<const uint32_t> triangles, kernels::JacobiKernel& jacobi,
                        const kernels::JacobiSystem* laplacian) {
  const Mesh mesh{tets, rest_vertices, deformed_vertices, gt};
  const size_t np = um2.size() / 3;
  HybridResult r;
  r.um.assign(um2.begin(), um2.end());
  r.state.assign(np, HybridState::kMorphed);
  kernels::JacobiSystem system = laplacian ? *laplacian : morph_laplacian(config, rest_cloth, triangles);
  if (system.num_vertices() != np) {
    throw Error("hybrid", ErrorKind::kInput,
                "the morph Laplacian has " + std::to_string(system.num_vertices()) + " vertices, the cloth " +
                    std::to_string(np));
  }
  std::fill(system.fixed.begin(), system.fixed.end(), uint8_t(0));
  auto define = [&](size_t p, uint32_t e, HybridState s) {
    const Vec3 u = material(parents, p, e, mesh);
    for (int c = 0; c < 3; ++c) r.um[3 * p + size_t(c)] = float(u[c]);
    r.state[p] = s;
    system.fixed[p] = 1;
  };
  for (size_t p = 0; p < np; ++p) {
    const size_t n = parents.count(p);
    if (n == 1) {
      define(p, parents.offsets[p], HybridState::kSingle);
    } else if (n > 1) {
      const auto [e, d] = nearest(parents, p, at(um2, p), mesh);
      if (d <= config.threshold) define(p, e, HybridState::kChosen);
    }
  }
  // Rounds of morph and validation. δ lives in `field`: fixed at defined vertices.
  std::vector<float> field(3 * np, 0.0f);
  for (r.rounds = 0; r.rounds < config.max_rounds; ++r.rounds) {
    for (size_t p = 0; p < np; ++p) {
      for (int c = 0; c < 3; ++c) {
        const size_t i = 3 * p + size_t(c);
        if (system.fixed[p]) field[i] = r.um[i] - um2[i];
      }
    }
    jacobi.set_system(system);
    const kernels::JacobiReport solve = jacobi.run(field, config.jacobi);
    ++r.morph_solves;
    r.morph_unconverged += !solve.converged;
    r.morph_most_sweeps = std::max(r.morph_most_sweeps, solve.sweeps);
    size_t validated = 0;
    for (size_t p = 0; p < np; ++p) {
      if (system.fixed[p]) continue;
      const Vec3 morphed = at(um2, p) + at(field, p);
      for (int c = 0; c < 3; ++c) r.um[3 * p + size_t(c)] = float(morphed[c]);
      if (parents.count(p) == 0) continue;
      const auto [e, d] = nearest(parents, p, morphed, mesh);
      if (d <= config.threshold) {
        define(p, e, HybridState::kValidated);
        ++validated;
      }
    }
    if (validated == 0) break;
  }
  r.d.resize(3 * np);
  for (size_t i = 0; i < r.d.size(); ++i) r.d[i] = r.um[i] - rest_cloth[i];
  for (HybridState s : r.state) {
    r.single += s == HybridState::kSingle;
    r.chosen += s == HybridState::kChosen;
    r.validated += s == HybridState::kValidated;
    r.morphed += s == HybridState::kMorphed;
  }
  return r;
}

}  // namespace kdsm::embed
