// The accuracy reference of the Jacobi solve (poisson_jacobi.h): the same Dirichlet
// problem in double by Eigen's sparse LDLT over the free vertices.
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>

#include "base/error.h"
#include "kernels/poisson_jacobi.h"

namespace kdsm::kernels {

std::vector<double> solve_direct(const PoissonJacobiSystem& system, std::span<const float> x) {
  const size_t nv = system.num_vertices();
  if (x.size() != 3 * nv) {
    throw Error("morph", ErrorKind::kInput,
                "solve_direct: x has " + std::to_string(x.size()) + " floats, expected 3 × " +
                    std::to_string(nv));
  }
  std::vector<int> index(nv, -1);
  int nf = 0;
  for (size_t v = 0; v < nv; ++v) {
    if (!system.fixed[v]) index[v] = nf++;
  }
  std::vector<double> out(x.begin(), x.end());
  if (nf == 0) return out;
  std::vector<Eigen::Triplet<double>> t;
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(nf, 3);
  for (size_t v = 0; v < nv; ++v) {
    if (index[v] < 0) continue;
    double w = 0;
    for (uint32_t k = system.offsets[v]; k < system.offsets[v + 1]; ++k) {
      const uint32_t n = system.neighbours[k];
      const double wk = system.weights[k];
      w += wk;
      if (index[n] >= 0) {
        t.emplace_back(index[v], index[n], -wk);
      } else {
        for (int c = 0; c < 3; ++c) rhs(index[v], c) += wk * x[3 * n + c];
      }
    }
    t.emplace_back(index[v], index[v], w);
  }
  Eigen::SparseMatrix<double> a(nf, nf);
  a.setFromTriplets(t.begin(), t.end());
  const Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(a);
  if (solver.info() != Eigen::Success) {
    throw Error("morph", ErrorKind::kInput,
                "solve_direct: the LDLT factorisation failed (a free component with no Dirichlet "
                "vertex makes the system singular)");
  }
  const Eigen::MatrixXd sol = solver.solve(rhs);
  for (size_t v = 0; v < nv; ++v) {
    if (index[v] < 0) continue;
    for (int c = 0; c < 3; ++c) out[3 * v + size_t(c)] = sol(index[v], c);
  }
  return out;
}

}  // namespace kdsm::kernels
