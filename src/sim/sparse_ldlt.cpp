// SparseLdlt3 (sparse_ldlt.h): Eigen's factor, its three-column solve interleaved.
#include "sim/sparse_ldlt.h"

#include <Eigen/SparseCholesky>

#include "base/error.h"

namespace kdsm::sim {

SparseLdlt3::SparseLdlt3(const Eigen::SparseMatrix<double>& a) {
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> f(a);
  if (f.info() != Eigen::Success) throw Error("sim", ErrorKind::kInternal, "the global step's matrix has no LDLT factor");
  const Eigen::Index n = a.rows();
  const auto& p = f.permutationP().indices();
  perm_.assign(p.data(), p.data() + p.size());
  if (perm_.empty()) {
    perm_.resize(size_t(n));
    for (Eigen::Index i = 0; i < n; ++i) perm_[size_t(i)] = int(i);
  }
  // L (unit lower, column-major, strictly-lower entries in LDLᵀ form).
  const Eigen::SparseMatrix<double> l = f.matrixL();
  start_.assign(1, 0);
  for (Eigen::Index j = 0; j < n; ++j) {
    for (Eigen::SparseMatrix<double>::InnerIterator it(l, j); it; ++it) {
      if (it.row() <= j) continue;  // the unit diagonal is implied
      row_.push_back(int(it.row()));
      value_.push_back(it.value());
    }
    start_.push_back(int(row_.size()));
  }
  if (n <= 65536) {
    row16_.assign(row_.begin(), row_.end());
    row_.clear();
    row_.shrink_to_fit();
  }
  inv_diag_.resize(size_t(n));
  for (Eigen::Index i = 0; i < n; ++i) inv_diag_[size_t(i)] = 1.0 / f.vectorD()[i];
}

template <class Row>
void SparseLdlt3::sweep(double* y, const Row* row) const {
  const size_t n = size();
  // Forward by columns: column j's entries scatter into the rows below (independent
  // updates, where a row-by-row dot product would wait on one sum).
  for (size_t j = 0; j < n; ++j) {  // L y = P b
    const double a = y[3 * j], b = y[3 * j + 1], c = y[3 * j + 2];
    for (int k = start_[j]; k < start_[j + 1]; ++k) {
      double* r = y + 3 * size_t(row[k]);
      const double l = value_[size_t(k)];
      r[0] -= l * a;
      r[1] -= l * b;
      r[2] -= l * c;
    }
  }
  for (size_t j = 0; j < n; ++j) {  // D⁻¹
    for (size_t c = 0; c < 3; ++c) y[3 * j + c] *= inv_diag_[j];
  }
  for (size_t j = n; j-- > 0;) {  // Lᵀ z = y
    double a = y[3 * j], b = y[3 * j + 1], c = y[3 * j + 2];
    for (int k = start_[j]; k < start_[j + 1]; ++k) {
      const double* r = y + 3 * size_t(row[k]);
      const double l = value_[size_t(k)];
      a -= l * r[0];
      b -= l * r[1];
      c -= l * r[2];
    }
    y[3 * j] = a;
    y[3 * j + 1] = b;
    y[3 * j + 2] = c;
  }
}

void SparseLdlt3::solve(std::span<double> x, std::vector<double>& work) const {
  const size_t n = size();
  if (x.size() != 3 * n) throw Error("sim", ErrorKind::kInternal, "SparseLdlt3::solve: wrong right-hand side size");
  work.resize(3 * n);
  double* y = work.data();
  for (size_t i = 0; i < n; ++i) {
    const size_t to = 3 * size_t(perm_[i]);
    y[to] = x[3 * i];
    y[to + 1] = x[3 * i + 1];
    y[to + 2] = x[3 * i + 2];
  }
  if (row16_.empty()) {
    sweep(y, row_.data());
  } else {
    sweep(y, row16_.data());
  }
  for (size_t i = 0; i < n; ++i) {  // Pᵀ
    const size_t from = 3 * size_t(perm_[i]);
    x[3 * i] = y[from];
    x[3 * i + 1] = y[from + 1];
    x[3 * i + 2] = y[from + 2];
  }
}

}  // namespace kdsm::sim
