// Tet vertex skinning weights (tet_weights.h).
#include "skinning/tet_weights.h"

#include <Eigen/Sparse>
#include <Eigen/CholmodSupport>
#include <algorithm>
#include <cmath>
#include <queue>

#include "base/error.h"
#include "body/closest_point.h"

namespace kdsm::skinning {

TetWeights run_tet_weights(const TetWeightsConfig& config, const tetmesh::TetMesh& mesh,
                           const body::Body& body, const levelset::LevelSet& ls) {
  if (config.influences < 1 || config.influences > body::kBodyInfluences) {
    throw Error("skinning", ErrorKind::kUsage, "influences must be 1..8");
  }
  const size_t nv = mesh.num_vertices();
  const size_t nj = body.skeleton.size();
  const body::BodyMesh& bm = body.mesh;
  auto position = [&](size_t v) { return Eigen::Map<const Eigen::Vector3f>(&mesh.vertices[3 * v]).cast<double>(); };

  // Dense weights per vertex: nearest-surface ones now, harmonic ones after the solve.
  Eigen::MatrixXd w = Eigen::MatrixXd::Zero(Eigen::Index(nv), Eigen::Index(nj));
  std::vector<char> fixed(nv, 0);
  const body::ClosestPointQuery query(bm.vertices, bm.triangles);
  auto nearest_surface = [&](size_t v) {
    const body::ClosestPoint cp = query.closest(position(v));
    for (int k = 0; k < 3; ++k) {
      const uint32_t bv = bm.triangles[3 * cp.triangle + uint32_t(k)];
      for (uint32_t i = 0; i < body::kBodyInfluences; ++i) {
        w(Eigen::Index(v), bm.joints[bv * body::kBodyInfluences + i]) +=
            cp.barycentric[k] * bm.weights[bv * body::kBodyInfluences + i];
      }
    }
    fixed[v] = 1;
  };
  for (size_t v = 0; v < nv; ++v) {
    const double phi = ls.phi.sample(position(v));
    if (phi < config.near_distance && (config.shell <= 0 || phi > -config.shell)) nearest_surface(v);
  }

  // Edge graph of the tets.
  std::vector<std::pair<uint32_t, uint32_t>> edges;
  edges.reserve(mesh.num_tets() * 6);
  for (size_t t = 0; t < mesh.num_tets(); ++t) {
    for (int i = 0; i < 4; ++i) {
      for (int j = i + 1; j < 4; ++j) {
        uint32_t a = mesh.tets[4 * t + size_t(i)], b = mesh.tets[4 * t + size_t(j)];
        if (a > b) std::swap(a, b);
        edges.emplace_back(a, b);
      }
    }
  }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());

  // Free vertices that cannot reach a fixed one (an island of air) take nearest-surface
  // weights too; otherwise their Laplace problem has no boundary.
  std::vector<std::vector<uint32_t>> adjacent(nv);
  for (const auto& [a, b] : edges) {
    adjacent[a].push_back(b);
    adjacent[b].push_back(a);
  }
  std::vector<char> reached(fixed.begin(), fixed.end());
  std::queue<uint32_t> frontier;
  for (size_t v = 0; v < nv; ++v) {
    if (fixed[v]) frontier.push(uint32_t(v));
  }
  while (!frontier.empty()) {
    const uint32_t v = frontier.front();
    frontier.pop();
    for (uint32_t u : adjacent[v]) {
      if (!reached[u]) {
        reached[u] = 1;
        frontier.push(u);
      }
    }
  }
  for (size_t v = 0; v < nv; ++v) {
    if (!reached[v]) nearest_surface(v);
  }

  // Laplace on the free vertices: L_ff W_f = −L_fb W_b.
  std::vector<int64_t> free_index(nv, -1);
  int64_t n_free = 0;
  for (size_t v = 0; v < nv; ++v) {
    if (!fixed[v]) free_index[v] = n_free++;
  }
  TetWeights out;
  out.near_vertices = nv - size_t(n_free);
  out.harmonic_vertices = size_t(n_free);
  if (n_free > 0) {
    std::vector<Eigen::Triplet<double>> triplets;
    Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(n_free, Eigen::Index(nj));
    for (const auto& [a, b] : edges) {
      const double k = 1.0 / (position(a) - position(b)).squaredNorm();
      for (const auto& [p, q] : {std::pair{a, b}, std::pair{b, a}}) {
        if (free_index[p] < 0) continue;
        triplets.emplace_back(free_index[p], free_index[p], k);
        if (free_index[q] >= 0) {
          triplets.emplace_back(free_index[p], free_index[q], -k);
        } else {
          rhs.row(free_index[p]) += k * w.row(Eigen::Index(q));
        }
      }
    }
    Eigen::SparseMatrix<double> lap(n_free, n_free);
    lap.setFromTriplets(triplets.begin(), triplets.end());
    // CHOLMOD's supernodal Cholesky (SuiteSparse): the factor's work in dense blocks, ~3.5×
    // faster than Eigen's simplicial LDLᵀ here and, in float, the same weights on the sample
    // (bench/RESULTS.md, issue 20).
    Eigen::CholmodSupernodalLLT<Eigen::SparseMatrix<double>> solver(lap);
    if (solver.info() != Eigen::Success) {
      throw Error("skinning", ErrorKind::kInternal, "the weight Laplacian could not be factored");
    }
    const Eigen::MatrixXd solved = solver.solve(rhs);
    for (size_t v = 0; v < nv; ++v) {
      if (free_index[v] >= 0) w.row(Eigen::Index(v)) = solved.row(free_index[v]);
    }
  }

  // Keep the K largest, renormalised.
  const uint32_t kk = config.influences;
  out.influences = kk;
  out.joints.resize(nv * kk);
  out.weights.resize(nv * kk);
  std::vector<std::pair<double, uint32_t>> row(nj);
  for (size_t v = 0; v < nv; ++v) {
    for (size_t j = 0; j < nj; ++j) row[j] = {std::max(0.0, w(Eigen::Index(v), Eigen::Index(j))), uint32_t(j)};
    std::partial_sort(row.begin(), row.begin() + std::min<size_t>(kk, nj), row.end(),
                      [](const auto& a, const auto& b) { return a.first > b.first || (a.first == b.first && a.second < b.second); });
    double sum = 0.0;
    for (uint32_t k = 0; k < kk && k < nj; ++k) sum += row[k].first;
    for (uint32_t k = 0; k < kk; ++k) {
      const bool real = k < nj && sum > 0;
      out.joints[v * kk + k] = k < nj ? row[k].second : 0;
      out.weights[v * kk + k] = real ? float(row[k].first / sum) : (k == 0 ? 1.0f : 0.0f);
    }
  }
  return out;
}

}  // namespace kdsm::skinning
