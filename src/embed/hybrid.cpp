// The Hybrid method (hybrid.h; paper §6).
#include "embed/hybrid.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "base/error.h"
#include "embed/embed.h"
#include "embed/morph_laplacian.h"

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

kernels::PoissonJacobiSystem morph_laplacian(const HybridConfig& config, std::span<const float> rest_cloth,
                                      std::span<const uint32_t> triangles) {
  return config.cotangent ? cotangent_laplacian(rest_cloth, triangles)
                          : uniform_laplacian(triangles, rest_cloth.size() / 3);
}

HybridResult run_hybrid(const HybridConfig& config, const kernels::TetCandidates& parents,
                        std::span<const uint32_t> tets, std::span<const float> rest_vertices,
                        std::span<const float> deformed_vertices, std::span<const float> gt,
                        std::span<const float> um2, std::span<const float> rest_cloth,
                        std::span<const uint32_t> triangles, kernels::PoissonJacobiKernel& jacobi,
                        const kernels::PoissonJacobiSystem* laplacian) {
  const HybridInputs one[1] = {{&parents, deformed_vertices, gt, um2}};
  return std::move(
      run_hybrid_batch(config, one, tets, rest_vertices, rest_cloth, triangles, jacobi, laplacian)[0]);
}

std::vector<HybridResult> run_hybrid_batch(const HybridConfig& config, std::span<const HybridInputs> poses,
                                           std::span<const uint32_t> tets, std::span<const float> rest_vertices,
                                           std::span<const float> rest_cloth, std::span<const uint32_t> triangles,
                                           kernels::PoissonJacobiKernel& jacobi,
                                           const kernels::PoissonJacobiSystem* laplacian, int threads) {
  threads = std::max(threads, 1);
  const size_t np = rest_cloth.size() / 3;
  kernels::PoissonJacobiSystem system = laplacian ? *laplacian : morph_laplacian(config, rest_cloth, triangles);
  if (system.num_vertices() != np) {
    throw Error("hybrid", ErrorKind::kInput,
                "the morph Laplacian has " + std::to_string(system.num_vertices()) + " vertices, the cloth " +
                    std::to_string(np));
  }
  for (const HybridInputs& in : poses) {
    if (in.um2.size() != 3 * np || in.gt.size() != 3 * np) {
      throw Error("hybrid", ErrorKind::kInput,
                  "a pose of " + std::to_string(in.um2.size() / 3) + " Method 2 vertices and " +
                      std::to_string(in.gt.size() / 3) + " ground-truth vertices for a cloth of " +
                      std::to_string(np));
    }
  }
  // Per pose: its result, fixed mask (the vertices defined so far) and δ, fixed at them.
  struct Pose {
    Mesh mesh;
    const HybridInputs* in = nullptr;
    HybridResult r;
    std::vector<uint8_t> fixed;
    std::vector<float> field;
  };
  std::vector<Pose> all(poses.size());
  for (size_t k = 0; k < poses.size(); ++k) {
    Pose& s = all[k];
    const HybridInputs& in = poses[k];
    s.in = &in;
    s.mesh = Mesh{tets, rest_vertices, in.deformed_vertices, in.gt};
    s.r.um.assign(in.um2.begin(), in.um2.end());
    s.r.state.assign(np, HybridState::kMorphed);
    s.fixed.assign(np, 0);
    s.field.assign(3 * np, 0.0f);
  }
  auto define = [](Pose& s, size_t p, uint32_t e, HybridState state) {
    const Vec3 u = material(*s.in->parents, p, e, s.mesh);
    for (int c = 0; c < 3; ++c) s.r.um[3 * p + size_t(c)] = float(u[c]);
    s.r.state[p] = state;
    s.fixed[p] = 1;
  };
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
  for (int64_t k = 0; k < int64_t(all.size()); ++k) {
    Pose& s = all[size_t(k)];
    const kernels::TetCandidates& parents = *s.in->parents;
    for (size_t p = 0; p < np; ++p) {
      const size_t n = parents.count(p);
      if (n == 1) {
        define(s, p, parents.offsets[p], HybridState::kSingle);
      } else if (n > 1) {
        const auto [e, d] = nearest(parents, p, at(s.in->um2, p), s.mesh);
        if (d <= config.threshold) define(s, p, e, HybridState::kChosen);
      }
    }
  }
  // Rounds of morph and validation, every pose still going solved in one batch a round.
  std::fill(system.fixed.begin(), system.fixed.end(), uint8_t(0));
  if (!all.empty() && config.max_rounds > 0) jacobi.set_system(system);
  std::vector<Pose*> going;
  for (Pose& s : all) going.push_back(&s);
  int round = 0;
  for (; round < config.max_rounds && !going.empty(); ++round) {
    std::vector<std::span<const uint8_t>> masks;
    std::vector<std::span<float>> fields;
    for (Pose* s : going) {
      for (size_t p = 0; p < np; ++p) {
        for (int c = 0; c < 3; ++c) {
          const size_t i = 3 * p + size_t(c);
          if (s->fixed[p]) s->field[i] = s->r.um[i] - s->in->um2[i];
        }
      }
      masks.emplace_back(s->fixed);
      fields.emplace_back(s->field);
    }
    const std::vector<kernels::PoissonJacobiReport> solves = jacobi.run_batch(masks, fields, config.jacobi);
    // Each pose's validation on its own (its result, mask and field alone), then the poses
    // that go on, in order.
    std::vector<size_t> validated_in(going.size(), 0);
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
    for (int64_t kk = 0; kk < int64_t(going.size()); ++kk) {
      const size_t k = size_t(kk);
      Pose& s = *going[k];
      HybridResult& r = s.r;
      ++r.morph_solves;
      r.morph_unconverged += !solves[k].converged;
      r.morph_most_sweeps = std::max(r.morph_most_sweeps, solves[k].sweeps);
      const kernels::TetCandidates& parents = *s.in->parents;
      size_t validated = 0;
      for (size_t p = 0; p < np; ++p) {
        if (s.fixed[p]) continue;
        const Vec3 morphed = at(s.in->um2, p) + at(s.field, p);
        for (int c = 0; c < 3; ++c) r.um[3 * p + size_t(c)] = float(morphed[c]);
        if (config.validation == HybridValidation::kMorphNearMethod2) {
          // δ itself is the morph's distance from Method 2; the vertex keeps its morphed value.
          if (at(s.field, p).norm() <= config.threshold) {
            r.state[p] = HybridState::kValidated;
            s.fixed[p] = 1;
            ++validated;
          }
          continue;
        }
        if (parents.count(p) == 0) continue;
        const auto [e, d] = nearest(parents, p, morphed, s.mesh);
        if (d <= config.threshold) {
          define(s, p, e, HybridState::kValidated);
          ++validated;
        }
      }
      validated_in[k] = validated;
    }
    std::vector<Pose*> still;
    for (size_t k = 0; k < going.size(); ++k) {
      Pose& s = *going[k];
      if (validated_in[k] == 0) {
        s.r.rounds = round;  // the round that validated nothing ends the pose's rounds
      } else {
        still.push_back(&s);
      }
    }
    going = std::move(still);
  }
  for (Pose* s : going) s->r.rounds = round;  // stopped at config.max_rounds
  std::vector<HybridResult> out;
  out.reserve(all.size());
  for (Pose& s : all) {
    HybridResult& r = s.r;
    r.d.resize(3 * np);
    for (size_t i = 0; i < r.d.size(); ++i) r.d[i] = r.um[i] - rest_cloth[i];
    for (HybridState st : r.state) {
      r.single += st == HybridState::kSingle;
      r.chosen += st == HybridState::kChosen;
      r.validated += st == HybridState::kValidated;
      r.morphed += st == HybridState::kMorphed;
    }
    out.push_back(std::move(r));
  }
  return out;
}

}  // namespace kdsm::embed
