// The Poisson morph's Jacobi solve (kernels/poisson_jacobi.h) against an Eigen direct solve
// of the same Dirichlet problem, on the sample shirt with free patches like the hybrid
// method's undefined regions.
#include <gtest/gtest.h>

#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <cstring>
#include <random>

#include "body/mannequin.h"
#include "cloth/tshirt.h"
#include "poisson_jacobi.h"

namespace kdsm {
namespace {

struct Problem {
  cloth::Tshirt shirt;
  kernels::JacobiSystem system;
  std::vector<float> x;  // fixed values, free entries 0
};

// Free patches of `radius` around `patches` random vertices; the fixed vertices carry a
// smooth field (a few centimetres, like Method 1 − Method 2 corrections).
Problem make_problem(uint32_t seed, int patches, float radius) {
  static const cloth::Tshirt shirt = cloth::make_tshirt({}, body::make_mannequin());
  Problem p;
  p.shirt = shirt;
  const size_t nv = shirt.vertices.size() / 3;
  p.system = kernels::uniform_laplacian(shirt.triangles, nv);
  std::mt19937 rng(seed);
  std::uniform_int_distribution<size_t> pick(0, nv - 1);
  std::vector<size_t> centres;
  for (int i = 0; i < patches; ++i) centres.push_back(pick(rng));
  p.x.assign(3 * nv, 0.0f);
  for (size_t v = 0; v < nv; ++v) {
    const float* q = &shirt.vertices[3 * v];
    bool free = false;
    for (size_t c : centres) {
      const float* o = &shirt.vertices[3 * c];
      free |= std::hypot(q[0] - o[0], q[1] - o[1], q[2] - o[2]) < radius;
    }
    p.system.fixed[v] = !free;
    if (!free) {
      p.x[3 * v] = 0.03f * std::sin(7 * q[1]);
      p.x[3 * v + 1] = 0.02f * std::cos(5 * q[0]);
      p.x[3 * v + 2] = 0.01f * q[2];
    }
  }
  return p;
}

// The same system in double by a sparse LDLT over the free vertices.
std::vector<double> direct(const Problem& p) {
  const size_t nv = p.system.num_vertices();
  std::vector<int> index(nv, -1);
  int nf = 0;
  for (size_t v = 0; v < nv; ++v) {
    if (!p.system.fixed[v]) index[v] = nf++;
  }
  std::vector<Eigen::Triplet<double>> t;
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(nf, 3);
  for (size_t v = 0; v < nv; ++v) {
    if (index[v] < 0) continue;
    double w = 0;
    for (uint32_t k = p.system.offsets[v]; k < p.system.offsets[v + 1]; ++k) {
      const uint32_t n = p.system.neighbours[k];
      const double wk = p.system.weights[k];
      w += wk;
      if (index[n] >= 0) {
        t.emplace_back(index[v], index[n], -wk);
      } else {
        for (int c = 0; c < 3; ++c) rhs(index[v], c) += wk * p.x[3 * n + c];
      }
    }
    t.emplace_back(index[v], index[v], w);
  }
  Eigen::SparseMatrix<double> a(nf, nf);
  a.setFromTriplets(t.begin(), t.end());
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(a);
  EXPECT_EQ(solver.info(), Eigen::Success);
  const Eigen::MatrixXd sol = solver.solve(rhs);
  std::vector<double> out(3 * nv);
  for (size_t v = 0; v < nv; ++v) {
    for (int c = 0; c < 3; ++c) out[3 * v + c] = index[v] >= 0 ? sol(index[v], c) : p.x[3 * v + c];
  }
  return out;
}

TEST(PoissonJacobi, ConvergesToTheDirectSolveAndNeverMovesDirichletVertices) {
  for (uint32_t seed : {1u, 2u}) {
    Problem p = make_problem(seed, 20, 0.04f);
    const std::vector<float> before = p.x;
    kernels::JacobiParams params;
    params.tolerance = 1e-8f;
    const kernels::JacobiReport r = kernels::jacobi_cpu(p.system, p.x, params);
    EXPECT_TRUE(r.converged) << r.sweeps << " sweeps, last change " << r.last_change;
    const std::vector<double> want = direct(p);
    double worst = 0, scale = 0;
    size_t free = 0;
    for (size_t v = 0; v < p.system.num_vertices(); ++v) {
      for (int c = 0; c < 3; ++c) {
        const size_t i = 3 * v + size_t(c);
        scale = std::max(scale, std::abs(want[i]));
        if (p.system.fixed[v]) {
          EXPECT_EQ(std::memcmp(&p.x[i], &before[i], sizeof(float)), 0) << "vertex " << v;
        } else {
          worst = std::max(worst, std::abs(double(p.x[i]) - want[i]));
        }
      }
      free += !p.system.fixed[v];
    }
    std::printf("seed %u: %zu free vertices, %u sweeps, max |jacobi − direct| %.3g m (field %.3g m)\n",
                seed, free, r.sweeps, worst, scale);
    EXPECT_GT(free, 200u);
    // The stop rule bounds the change per sweep, not the error: the error is the change
    // over (1 − spectral radius); for these 4 cm patches measured 1.7–1.9e-7 m.
    EXPECT_LT(worst, 1e-6);
  }
}

TEST(PoissonJacobi, AFieldThatIsAlreadyTheSolutionStaysPut) {
  Problem p = make_problem(3, 10, 0.03f);
  const std::vector<double> want = direct(p);
  for (size_t i = 0; i < p.x.size(); ++i) p.x[i] = float(want[i]);
  const std::vector<float> start = p.x;
  kernels::JacobiParams params;
  params.tolerance = 1e-6f;
  const kernels::JacobiReport r = kernels::jacobi_cpu(p.system, p.x, params);
  EXPECT_TRUE(r.converged);
  EXPECT_EQ(r.sweeps, params.check_every);  // converged at the first check
  for (size_t i = 0; i < p.x.size(); ++i) EXPECT_NEAR(p.x[i], start[i], 1e-6f);
}

}  // namespace
}  // namespace kdsm
