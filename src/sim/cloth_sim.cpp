// Projective-dynamics cloth (cloth_sim.h): Bouaziz et al. 2014 (membrane and bending
// constraints, the local/global alternation), strain limiting as a clamped projection
// (Wang, O'Brien & Ramamoorthi 2010's limits in PD form), Coulomb friction on contacts as
// position-level corrections bounded by μ times the normal push (Macklin et al. 2014).
#include "sim/cloth_sim.h"

#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <string>

#include "base/error.h"
#include "mesh/topology.h"
#include "sim/sparse_ldlt.h"

namespace kdsm::sim {
namespace {

using Vec3 = Eigen::Vector3d;
using Vec2 = Eigen::Vector2d;

[[noreturn]] void fail(const std::string& what) { throw Error("sim", ErrorKind::kInput, what); }

Vec3 at(std::span<const double> x, size_t i) { return {x[3 * i], x[3 * i + 1], x[3 * i + 2]}; }

// F = U Σ Vᵀ of a 3×2 deformation gradient, by the eigenvectors of FᵀF (closed form):
// u1, u2 orthonormal even when F is rank-deficient.
struct Svd32 {
  Vec3 u1, u2;
  Vec2 v1, v2;
  double s1 = 1, s2 = 1;
};

Svd32 svd32(const Eigen::Matrix<double, 3, 2>& f) {
  const double p = f.col(0).squaredNorm(), q = f.col(0).dot(f.col(1)), r = f.col(1).squaredNorm();
  const double mean = 0.5 * (p + r), half = std::sqrt(0.25 * (p - r) * (p - r) + q * q);
  Svd32 s;
  const double l1 = mean + half, l2 = std::max(mean - half, 0.0);
  if (std::abs(q) > 1e-300 && half > 0) {
    s.v1 = Vec2(l1 - r, q);
    if (s.v1.squaredNorm() < 1e-300) s.v1 = Vec2(q, l1 - p);
    s.v1.normalize();
  } else {
    s.v1 = p >= r ? Vec2(1, 0) : Vec2(0, 1);
  }
  s.v2 = Vec2(-s.v1.y(), s.v1.x());
  s.s1 = std::sqrt(l1);
  s.s2 = std::sqrt(l2);
  const Vec3 a = f * s.v1, b = f * s.v2;
  s.u1 = a.norm() > 1e-300 ? Vec3(a.normalized()) : Vec3::UnitX();
  Vec3 c = b - s.u1.dot(b) * s.u1;
  if (c.norm() < 1e-12 * std::max(1.0, s.s1)) {
    c = s.u1.cross(std::abs(s.u1.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY());
  }
  s.u2 = c.normalized();
  return s;
}

// The inverse of a list of vertex indices, as CSR: vertex v's positions in `of` are
// items[start[v] .. start[v+1]), in increasing order.
void invert_incidence(std::span<const uint32_t> of, size_t num_vertices, std::vector<uint32_t>& start,
                      std::vector<uint32_t>& items) {
  start.assign(num_vertices + 1, 0);
  for (uint32_t v : of) ++start[v + 1];
  for (size_t v = 0; v < num_vertices; ++v) start[v + 1] += start[v];
  items.resize(of.size());
  std::vector<uint32_t> fill(start.begin(), start.end() - 1);
  for (size_t i = 0; i < of.size(); ++i) items[fill[of[i]]++] = uint32_t(i);
}

}  // namespace

struct ClothSim::Factor {
  std::vector<float> extra;  // the pin diagonal it was made with
  SparseLdlt3 ldlt;
};

SurfaceContact BoxCollider::query(const Eigen::Vector3d& p, double) const {
  const Vec3 d = p - centre_;
  const Vec3 q = d.cwiseAbs() - half_;
  const Vec3 outside = q.cwiseMax(0.0);
  SurfaceContact c;
  if (outside.squaredNorm() > 0) {
    c.distance = outside.norm();
    c.normal = outside.cwiseProduct(d.cwiseSign()).normalized();
  } else {
    int axis = 0;
    q.maxCoeff(&axis);
    c.distance = q[axis];
    c.normal = Vec3::Zero();
    c.normal[axis] = d[axis] >= 0 ? 1.0 : -1.0;
  }
  return c;
}

ClothSim::ClothSim(std::span<const float> rest, std::span<const uint32_t> triangles, const SimConfig& config)
    : config_(config), triangles_(triangles.begin(), triangles.end()), rest_(rest.begin(), rest.end()) {
  const size_t nv = rest.size() / 3;
  if (rest.size() % 3 || triangles.size() % 3 || triangles.empty()) fail("the cloth needs #V×3 positions and #F×3 triangles");
  for (double v : rest_) {
    if (!std::isfinite(v)) fail("the rest cloth has a non-finite position");
  }
  for (uint32_t t : triangles_) {
    if (t >= nv) fail("triangle index " + std::to_string(t) + " ≥ " + std::to_string(nv) + " vertices");
  }
  const Fabric& f = config_.fabric;
  if (!(f.density > 0 && f.stretch > 0 && f.strain_limit > 0 && f.bending >= 0 && f.friction >= 0) ||
      !(config_.frame_rate > 0 && config_.substeps > 0 && config_.iterations > 0 && config_.chebyshev > 0 &&
        config_.damping >= 0 && config_.contact_thickness >= 0 && config_.contact_reach >= 0 && config_.limit_weight >= 0 &&
        config_.contact_weight > 0 && config_.self_reach >= 0 && config_.self_passes >= 0 && config_.self_margin >= 0 && f.thickness >= 0 &&
        config_.strain_passes >= 0 && config_.strain_passes <= 64 && config_.strain_relaxation > 0 && config_.strain_relaxation < 2 &&
        config_.strain_margin >= 0 && config_.strain_margin < f.strain_limit)) {
    fail("simulation settings out of range");
  }
  x_ = rest_;
  v_.assign(rest_.size(), 0.0);
  pinned_.assign(nv, 0);
  pin_target_.assign(rest_.size(), 0.0);
  build_system();
  if (config_.self_collision && config_.self_passes > 0) self_.emplace(rest_, triangles_);
}

void ClothSim::build_system() {
  const size_t nv = num_vertices(), nf = triangles_.size() / 3;
  const Fabric& fab = config_.fabric;
  const double h = config_.substep(), inv_h2 = 1.0 / (h * h);
  mass_.assign(nv, 0.0);
  area_.resize(nf);
  grad_.resize(6 * nf);
  std::map<std::pair<uint32_t, uint32_t>, double> off;  // the matrix's off-diagonal entries
  std::vector<double> diag(nv, 0.0);
  auto add = [&](uint32_t a, uint32_t b, double w) {
    if (a == b) {
      diag[a] += w;
    } else {
      off[{a, b}] += w;
    }
  };
  const double w_membrane = fab.stretch * (1.0 + config_.limit_weight);
  for (size_t t = 0; t < nf; ++t) {
    const uint32_t* c = &triangles_[3 * t];
    const Vec3 x0 = at(rest_, c[0]), e1 = at(rest_, c[1]) - x0, e2 = at(rest_, c[2]) - x0;
    const Vec3 n = e1.cross(e2);
    const double area = 0.5 * n.norm();
    if (!(area > 1e-14)) fail("triangle " + std::to_string(t) + " is degenerate");
    const Vec3 t1 = e1.normalized(), t2 = n.normalized().cross(t1);
    Eigen::Matrix2d dm;
    dm << e1.dot(t1), e2.dot(t1), e1.dot(t2), e2.dot(t2);
    const Eigen::Matrix2d inv = dm.inverse();
    const Vec2 g1 = inv.row(0).transpose(), g2 = inv.row(1).transpose(), g0 = -g1 - g2;
    const Vec2 g[3] = {g0, g1, g2};
    area_[t] = area;
    for (int k = 0; k < 3; ++k) {
      grad_[6 * t + 2 * size_t(k)] = g[k].x();
      grad_[6 * t + 2 * size_t(k) + 1] = g[k].y();
      mass_[c[k]] += fab.density * area / 3.0;
    }
    for (int a = 0; a < 3; ++a) {
      for (int b = 0; b < 3; ++b) add(c[a], c[b], w_membrane * area * g[a].dot(g[b]));
    }
  }
  // The rest corners in each triangle's 2D frame (the strain limit's).
  rest2d_.resize(6 * nf);
  for (size_t t = 0; t < nf; ++t) {
    const uint32_t* c = &triangles_[3 * t];
    const Vec3 x0 = at(rest_, c[0]), e1 = at(rest_, c[1]) - x0, e2 = at(rest_, c[2]) - x0;
    const Vec3 t1 = e1.normalized(), t2 = e1.cross(e2).normalized().cross(t1);
    const double corner[6] = {0, 0, e1.dot(t1), 0, e2.dot(t1), e2.dot(t2)};
    std::copy(corner, corner + 6, &rest2d_[6 * t]);
  }
  // Vertex → (triangle, corner).
  invert_incidence(triangles_, nv, corner_start_, corner_of_);
  // Bending stencils: cotangent weights, interior vertices only (a boundary vertex's
  // Laplacian is not a curvature).
  // ½ (cot α + cot β) of the angles opposite each edge: the order of a sum of two does
  // not change its value.
  const mesh::Topology topology(triangles_, nv, "sim", "the cloth");
  const std::vector<uint8_t>& boundary = topology.boundary_vertices();
  std::vector<std::vector<std::pair<uint32_t, double>>> ring(nv);
  for (const mesh::Edge& e : topology.edges()) {
    double w = 0;
    for (uint32_t o : e.opposite) {
      if (o == mesh::kNone) continue;
      const Vec3 ea = at(rest_, e.a) - at(rest_, o), eb = at(rest_, e.b) - at(rest_, o);
      w += 0.5 * (ea.dot(eb) / std::max(ea.cross(eb).norm(), 1e-300));
    }
    ring[e.a].emplace_back(e.b, w);
    ring[e.b].emplace_back(e.a, w);
  }
  bend_vertex_.clear();
  bend_start_.assign(1, 0);
  bend_index_.clear();
  bend_coeff_.clear();
  bend_area_.clear();
  bend_rest_.clear();
  if (config_.bending && fab.bending > 0) {
    for (size_t i = 0; i < nv; ++i) {
      if (boundary[i] || ring[i].empty()) continue;
      double area = 0;
      Vec3 normal = Vec3::Zero();
      for (uint32_t k = corner_start_[i]; k < corner_start_[i + 1]; ++k) {
        const size_t t = corner_of_[k] / 3;
        area += area_[t] / 3.0;
        const uint32_t* c = &triangles_[3 * t];
        normal += (at(rest_, c[1]) - at(rest_, c[0])).cross(at(rest_, c[2]) - at(rest_, c[0]));
      }
      double sum = 0;
      Vec3 lap = Vec3::Zero();
      bend_vertex_.push_back(uint32_t(i));
      bend_index_.push_back(uint32_t(i));
      bend_coeff_.push_back(0.0);
      const size_t self = bend_coeff_.size() - 1;
      for (const auto& [j, w] : ring[i]) {
        bend_index_.push_back(j);
        bend_coeff_.push_back(w);
        sum += w;
        lap += w * (at(rest_, j) - at(rest_, i));
      }
      bend_coeff_[self] = -sum;
      bend_start_.push_back(uint32_t(bend_index_.size()));
      bend_area_.push_back(area);
      bend_rest_.push_back(lap.dot(normal.normalized()) / area);
      const size_t s0 = bend_start_[bend_start_.size() - 2], s1 = bend_start_.back();
      for (size_t a = s0; a < s1; ++a) {
        for (size_t b = s0; b < s1; ++b) add(bend_index_[a], bend_index_[b], fab.bending / area * bend_coeff_[a] * bend_coeff_[b]);
      }
    }
  }
  bend_owner_.resize(bend_index_.size());
  for (size_t q = 0; q + 1 < bend_start_.size(); ++q) {
    for (uint32_t k = bend_start_[q]; k < bend_start_[q + 1]; ++k) bend_owner_[k] = uint32_t(q);
  }
  // Vertex → (stencil entry), for gathering.
  invert_incidence(bend_index_, nv, bend_in_start_, bend_in_);
  // The matrix, CSR, and its eigenvalue interval (pd_chebyshev.h).
  kernels::PdChebyshevSystem& s = system_;
  s.offsets.assign(nv + 1, 0);
  s.neighbours.clear();
  s.values.clear();
  s.diagonal.resize(nv);
  for (const auto& [e, w] : off) ++s.offsets[e.first + 1];
  for (size_t v = 0; v < nv; ++v) s.offsets[v + 1] += s.offsets[v];
  for (const auto& [e, w] : off) {  // the map's order is row-major: rows fill in order
    s.neighbours.push_back(e.second);
    s.values.push_back(float(w));
  }
  double lower = 1.0, upper = 1.0;
  for (size_t v = 0; v < nv; ++v) {
    if (!(mass_[v] > 0)) fail("vertex " + std::to_string(v) + " is in no triangle");
    const double d = mass_[v] * inv_h2 + diag[v];
    s.diagonal[v] = float(d);
    double row = 0;
    for (uint32_t k = s.offsets[v]; k < s.offsets[v + 1]; ++k) row += std::abs(double(s.values[k]));
    lower = std::min(lower, mass_[v] * inv_h2 / double(s.diagonal[v]));
    upper = std::max(upper, (double(s.diagonal[v]) + row) / double(s.diagonal[v]));
  }
  // float rounding of the stored entries: widen the interval by a few ulps' worth.
  s.lower = lower * (1 - 1e-5);
  s.upper = upper * (1 + 1e-5);
  kernels::validate_pd_system(s);
}

void ClothSim::pin(uint32_t v, const Eigen::Vector3d& target) {
  if (v >= num_vertices()) fail("pin: vertex " + std::to_string(v) + " out of range");
  pinned_[v] = 1;
  for (int c = 0; c < 3; ++c) pin_target_[3 * v + size_t(c)] = target[c];
}

void ClothSim::unpin(uint32_t v) {
  if (v < num_vertices()) pinned_[v] = 0;
}

void ClothSim::set_positions(std::span<const double> x) {
  if (x.size() != x_.size()) fail("set_positions: " + std::to_string(x.size() / 3) + " positions for " +
                                  std::to_string(num_vertices()) + " vertices");
  x_.assign(x.begin(), x.end());
  std::fill(v_.begin(), v_.end(), 0.0);
  clearance_.clear();
}

void ClothSim::limit_strain() {
  const size_t nv = num_vertices(), nf = triangles_.size() / 3;
  const double limit = config_.fabric.strain_limit - config_.strain_margin;
  const double lo = 1 - limit, hi = 1 + limit;
  const bool parallel = nv >= kernels::kPdParallelVertices;
  limit_delta_.resize(9 * nf);
  limit_on_.assign(nf, 0);
  limit_seen_.assign(nv, 0);
  // The triangles to look at: all of them first, then those with a corner the last pass moved.
  std::vector<uint32_t>& active = limit_active_;
  active.resize(nf);
  for (size_t t = 0; t < nf; ++t) active[t] = uint32_t(t);
  std::vector<uint32_t>& moved = limit_moved_;
  for (int pass = 0; pass < config_.strain_passes && !active.empty(); ++pass) {
    const uint8_t mark = uint8_t(pass + 1);  // limit_on_[t] == mark: corrected in this pass
#pragma omp parallel for schedule(static) if (parallel && active.size() >= kernels::kPdParallelVertices)
    for (ptrdiff_t i = 0; i < ptrdiff_t(active.size()); ++i) {
      const size_t t = active[size_t(i)];
      const uint32_t* c = &triangles_[3 * t];
      Eigen::Matrix<double, 3, 2> f = Eigen::Matrix<double, 3, 2>::Zero();
      for (int a = 0; a < 3; ++a) f += at(x_, c[a]) * Vec2(grad_[6 * t + 2 * size_t(a)], grad_[6 * t + 2 * size_t(a) + 1]).transpose();
      // The principal stretches from FᵀF's eigenvalues first: most triangles are within the limit.
      const double p = f.col(0).squaredNorm(), q = f.col(0).dot(f.col(1)), r = f.col(1).squaredNorm();
      const double mean = 0.5 * (p + r), half = std::sqrt(0.25 * (p - r) * (p - r) + q * q);
      if (mean + half <= hi * hi && mean - half >= lo * lo) continue;
      const Svd32 d = svd32(f);
      const Eigen::Matrix<double, 3, 2> want = std::clamp(d.s1, lo, hi) * d.u1 * d.v1.transpose() +
                                               std::clamp(d.s2, lo, hi) * d.u2 * d.v2.transpose();
      // About the mass centre (momentum kept), or the pinned corners' centre when it has
      // any (a pin's mass is infinite: the shape is placed where the pins hold it).
      const bool pins = pinned_[c[0]] || pinned_[c[1]] || pinned_[c[2]];
      Vec3 centre = Vec3::Zero();
      Vec2 rest_centre = Vec2::Zero();
      double m = 0;
      for (int a = 0; a < 3; ++a) {
        const double w = pins ? double(pinned_[c[a]] != 0) : mass_[c[a]];
        centre += w * at(x_, c[a]);
        rest_centre += w * Vec2(rest2d_[6 * t + 2 * size_t(a)], rest2d_[6 * t + 2 * size_t(a) + 1]);
        m += w;
      }
      centre /= m;
      rest_centre /= m;
      for (int a = 0; a < 3; ++a) {
        const Vec2 corner = Vec2(rest2d_[6 * t + 2 * size_t(a)], rest2d_[6 * t + 2 * size_t(a) + 1]) - rest_centre;
        const Vec3 delta = centre + want * corner - at(x_, c[a]);
        for (int k = 0; k < 3; ++k) limit_delta_[9 * t + 3 * size_t(a) + size_t(k)] = delta[k];
      }
      limit_on_[t] = mark;
    }
    // The corners of the corrected triangles, each once, in order.
    moved.clear();
    for (uint32_t t : active) {
      if (limit_on_[t] != mark) continue;
      for (int a = 0; a < 3; ++a) {
        const uint32_t v = triangles_[3 * size_t(t) + size_t(a)];
        if (limit_seen_[v] != mark) {
          limit_seen_[v] = mark;
          moved.push_back(v);
        }
      }
    }
    if (moved.empty()) break;
    std::sort(moved.begin(), moved.end());
    // Each moves by the mean of its corrected triangles' corrections (Jacobi), over-relaxed.
    std::vector<double>& step = limit_step_;
    step.resize(3 * moved.size());
    for (size_t i = 0; i < moved.size(); ++i) {
      const uint32_t v = moved[i];
      Vec3 sum = Vec3::Zero();
      int count = 0;
      for (uint32_t e = corner_start_[v]; e < corner_start_[v + 1]; ++e) {
        const size_t t = corner_of_[e] / 3, corner = corner_of_[e] % 3;
        if (limit_on_[t] != mark) continue;
        sum += Eigen::Map<const Vec3>(&limit_delta_[9 * t + 3 * corner]);
        ++count;
      }
      const Vec3 d = config_.strain_relaxation / count * sum;
      for (int k = 0; k < 3; ++k) step[3 * i + size_t(k)] = d[k];
    }
    for (size_t i = 0; i < moved.size(); ++i) {
      if (pinned_[moved[i]]) continue;
      for (int k = 0; k < 3; ++k) x_[3 * size_t(moved[i]) + size_t(k)] += step[3 * i + size_t(k)];
    }
    // Next: the triangles around the moved vertices.
    active.clear();
    for (uint32_t v : moved) {
      for (uint32_t e = corner_start_[v]; e < corner_start_[v + 1]; ++e) active.push_back(corner_of_[e] / 3);
    }
    std::sort(active.begin(), active.end());
    active.erase(std::unique(active.begin(), active.end()), active.end());
  }
}

SurfaceContact ClothSim::nearest(const Eigen::Vector3d& p, size_t v) {
  SurfaceContact best;
  const double reach = config_.contact_thickness + config_.contact_reach;
  const size_t nv = num_vertices();
  for (size_t k = 0; k < colliders_.size(); ++k) {
    uint32_t& hint = hint_[k * nv + v];
    const SurfaceContact q = colliders_[k]->query(p, reach, hint);
    hint = q.feature;
    if (q.distance < best.distance) best = q;
  }
  return best;
}

SurfaceContact ClothSim::nearest(const Eigen::Vector3d& p) const {
  SurfaceContact best;
  const double reach = config_.contact_thickness + config_.contact_reach;
  for (const Collider* c : colliders_) {
    const SurfaceContact q = c->query(p, reach);
    if (q.distance < best.distance) best = q;
  }
  return best;
}

void ClothSim::ensure_factor(const std::vector<float>& extra) const {
  if (factor_ && factor_->extra == extra) return;
  const size_t nv = num_vertices();
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(system_.neighbours.size() + nv);
  for (size_t v = 0; v < nv; ++v) {
    t.emplace_back(int(v), int(v), double(system_.diagonal[v]) + double(extra[v]));
    for (uint32_t e = system_.offsets[v]; e < system_.offsets[v + 1]; ++e) {
      t.emplace_back(int(v), int(system_.neighbours[e]), double(system_.values[e]));
    }
  }
  Eigen::SparseMatrix<double> a{Eigen::Index(nv), Eigen::Index(nv)};
  a.setFromTriplets(t.begin(), t.end());
  factor_ = std::make_shared<const Factor>(Factor{extra, SparseLdlt3(a)});
}

void ClothSim::prepare() {
  if (config_.solver != GlobalSolver::kDirect) return;
  std::vector<float> extra(num_vertices(), 0.0f);
  for (size_t v = 0; v < extra.size(); ++v) {
    if (pinned_[v]) extra[v] = float(config_.contact_weight * double(system_.diagonal[v]));
  }
  ensure_factor(extra);
}

void ClothSim::substep() {
  using Clock = std::chrono::steady_clock;
  const Clock::time_point t_start = Clock::now();
  auto lap = [last = t_start](double& into) mutable {
    const Clock::time_point now = Clock::now();
    into += std::chrono::duration<double>(now - last).count();
    last = now;
  };
  const size_t nv = num_vertices();
  const double h = config_.substep(), inv_h2 = 1.0 / (h * h);
  const double thickness = config_.contact_thickness, mu = config_.fabric.friction;
  const std::vector<double> x_prev = x_;
  const ptrdiff_t n = ptrdiff_t(nv);
  const bool parallel = nv >= kernels::kPdParallelVertices;
  std::vector<double> s(3 * nv);
  for (size_t i = 0; i < 3 * nv; ++i) s[i] = x_[i] + h * v_[i] + h * h * config_.gravity[int(i % 3)];
  const Fabric& fab = config_.fabric;
  const double k = fab.stretch, kl = fab.stretch * config_.limit_weight, lo = 1 - fab.strain_limit,
               hi = 1 + fab.strain_limit;
  const size_t nf = triangles_.size() / 3;
  std::vector<double> proj(6 * nf), bend_target(3 * bend_vertex_.size()), rhs(3 * nv), residual(3 * nv);
  std::vector<float> extra(nv), b(3 * nv), dx(3 * nv);
  std::vector<double> solution, work;  // the direct solve's
  // The first guess is the last position, not the prediction: at a static equilibrium the
  // guess is then the solution, so an inexact solve leaves equilibria where they are.
  for (int iteration = 0; iteration < config_.iterations; ++iteration) {
    // Local: every triangle's weighted projections A·(k·R + k_l·clamped), 3×2.
#pragma omp parallel for schedule(static) if (parallel)
    for (ptrdiff_t t = 0; t < ptrdiff_t(nf); ++t) {
      const uint32_t* c = &triangles_[3 * size_t(t)];
      Eigen::Matrix<double, 3, 2> f = Eigen::Matrix<double, 3, 2>::Zero();
      for (int a = 0; a < 3; ++a) {
        f += at(x_, c[a]) * Vec2(grad_[6 * size_t(t) + 2 * size_t(a)], grad_[6 * size_t(t) + 2 * size_t(a) + 1]).transpose();
      }
      const Svd32 d = svd32(f);
      const Eigen::Matrix<double, 3, 2> rot = d.u1 * d.v1.transpose() + d.u2 * d.v2.transpose();
      const Eigen::Matrix<double, 3, 2> lim = std::clamp(d.s1, lo, hi) * d.u1 * d.v1.transpose() +
                                              std::clamp(d.s2, lo, hi) * d.u2 * d.v2.transpose();
      const Eigen::Matrix<double, 3, 2> p = area_[size_t(t)] * (k * rot + kl * lim);
      std::copy(p.data(), p.data() + 6, &proj[6 * size_t(t)]);
    }
    // Bending targets: the rest curvature along the current vertex normal.
#pragma omp parallel for schedule(static) if (parallel)
    for (ptrdiff_t q = 0; q < ptrdiff_t(bend_vertex_.size()); ++q) {
      const uint32_t i = bend_vertex_[size_t(q)];
      Vec3 normal = Vec3::Zero();
      for (uint32_t e = corner_start_[i]; e < corner_start_[i + 1]; ++e) {
        const uint32_t* c = &triangles_[3 * (corner_of_[e] / 3)];
        normal += (at(x_, c[1]) - at(x_, c[0])).cross(at(x_, c[2]) - at(x_, c[0]));
      }
      const Vec3 target = bend_rest_[size_t(q)] * normal.normalized();
      for (int c = 0; c < 3; ++c) bend_target[3 * size_t(q) + size_t(c)] = target[c];
    }
    // Gather the right-hand side per vertex; contacts and pins on the diagonal.
#pragma omp parallel for schedule(static) if (parallel)
    for (ptrdiff_t i = 0; i < n; ++i) {
      const size_t v = size_t(i);
      Vec3 r = mass_[v] * inv_h2 * at(s, v);
      for (uint32_t e = corner_start_[v]; e < corner_start_[v + 1]; ++e) {
        const size_t t = corner_of_[e] / 3, corner = corner_of_[e] % 3;
        const Eigen::Map<const Eigen::Matrix<double, 3, 2>> p(&proj[6 * t]);
        r += p * Vec2(grad_[6 * t + 2 * corner], grad_[6 * t + 2 * corner + 1]);
      }
      for (uint32_t e = bend_in_start_[v]; e < bend_in_start_[v + 1]; ++e) {
        const uint32_t entry = bend_in_[e];
        const size_t q = bend_owner_[entry];
        r += fab.bending * bend_coeff_[entry] * Vec3(bend_target[3 * q], bend_target[3 * q + 1], bend_target[3 * q + 2]);
      }
      float e_diag = 0;
      if (pinned_[v]) {
        const double w = config_.contact_weight * double(system_.diagonal[v]);
        r += w * at(pin_target_, v);
        e_diag += float(w);
      }
      extra[v] = e_diag;
      for (int c = 0; c < 3; ++c) rhs[3 * v + size_t(c)] = r[c];
    }
    // Global: solve for the correction from the prediction, (A + E)(x − s) = rhs − (A + E)s,
    // so float carries millimetres, not metres.
#pragma omp parallel for schedule(static) if (parallel)
    for (ptrdiff_t i = 0; i < n; ++i) {
      const size_t v = size_t(i);
      const double d = double(system_.diagonal[v]) + double(extra[v]);
      for (int c = 0; c < 3; ++c) {
        double acc = d * s[3 * v + size_t(c)];
        for (uint32_t e = system_.offsets[v]; e < system_.offsets[v + 1]; ++e) {
          acc += double(system_.values[e]) * s[3 * system_.neighbours[e] + size_t(c)];
        }
        b[3 * v + size_t(c)] = float(rhs[3 * v + size_t(c)] - acc);
        dx[3 * v + size_t(c)] = float(x_[3 * v + size_t(c)] - s[3 * v + size_t(c)]);
      }
    }
    lap(times_.local);
    if (config_.solver == GlobalSolver::kChebyshev) {
      kernels::pd_chebyshev_cpu(system_, extra, b, dx, uint32_t(config_.chebyshev));
    } else {
      ensure_factor(extra);
      solution.assign(b.begin(), b.end());
      factor_->ldlt.solve(solution, work);
      for (size_t i = 0; i < 3 * nv; ++i) dx[i] = float(solution[i]);
    }
    for (size_t i = 0; i < 3 * nv; ++i) x_[i] = s[i] + double(dx[i]);
    lap(times_.solve);
  }
  // Contacts, after the solve: a vertex nearer a collider than the contact distance is
  // pushed out along the normal by d, and its substep's tangential motion relative to the
  // surface is cut by μ·d, all of it when it is smaller (static friction): Coulomb's law on
  // the impulse the push stands for. Pins are exact.
  if (!colliders_.empty()) {
    // A vertex whose last query found the colliders farther than the contact distance by
    // more than it and they have moved since is skipped (conservative: its clearance shrinks
    // by its own move and the colliders' largest move every substep).
    double collider_step = 0;
    for (const Collider* c : colliders_) collider_step = std::max(collider_step, c->last_step());
    if (clearance_.size() != nv) clearance_.assign(nv, -1.0);
    if (hint_.size() != nv * colliders_.size()) hint_.assign(nv * colliders_.size(), SurfaceContact::kNoFeature);
    const double reach = thickness + config_.contact_reach;
#pragma omp parallel for schedule(static) if (parallel)
    for (ptrdiff_t i = 0; i < n; ++i) {
      const size_t v = size_t(i);
      Vec3 p = at(x_, v);
      double& clear = clearance_[v];
      double near_step = 0;  // the colliders' largest move near p (at most collider_step)
      for (const Collider* c : colliders_) near_step = std::max(near_step, c->last_step_near(p));
      clear -= (p - at(x_prev, v)).norm() + near_step;
      if (clear > 0) continue;
      const SurfaceContact q = nearest(p, v);
      clear = std::min(q.distance, reach) - thickness;
      if (q.distance >= thickness) continue;
      const double depth = thickness - q.distance;
      p += depth * q.normal;
      Vec3 slip = (p - at(x_prev, v)) - h * q.velocity;
      slip -= slip.dot(q.normal) * q.normal;
      const double len = slip.norm(), budget = mu * depth;
      p -= len <= budget ? slip : Vec3(slip * (budget / len));
      for (int c = 0; c < 3; ++c) x_[3 * v + size_t(c)] = p[c];
      clear = 0;  // it moved by the push: queried again next substep
    }
  }
  lap(times_.contact);
  // The strain limit after the body contacts, whose friction would otherwise take its
  // tangential corrections back, and before the cloth–cloth contacts, which it would
  // otherwise push through (measured: RESULTS.md, issue 18, ninth part).
  limit_strain();
  lap(times_.limit);
  if (self_) {
    std::vector<double> inv_mass(nv), moved(nv, 0.0);
    for (size_t v = 0; v < nv; ++v) inv_mass[v] = pinned_[v] ? 0.0 : 1.0 / mass_[v];
    const SelfContactConfig sc{fab.thickness, config_.self_reach, config_.self_passes, config_.self_edges,
                               config_.self_margin};
    self_contacts_ = self_->resolve(x_, x_prev, inv_mass, sc, moved);
    if (clearance_.size() == nv) {
      for (size_t v = 0; v < nv; ++v) clearance_[v] -= moved[v];  // moved since its query
    }
  }
  for (size_t v = 0; v < nv; ++v) {
    if (!pinned_[v]) continue;
    for (int c = 0; c < 3; ++c) x_[3 * v + size_t(c)] = pin_target_[3 * v + size_t(c)];
  }
  lap(times_.self);
  const double keep = std::exp(-config_.damping * h);
  for (size_t i = 0; i < 3 * nv; ++i) v_[i] = (x_[i] - x_prev[i]) / h * keep;
  times_.total += std::chrono::duration<double>(Clock::now() - t_start).count();
  ++times_.substeps;
}

void ClothSim::frame() {
  for (int i = 0; i < config_.substeps; ++i) substep();
}

double ClothSim::kinetic_energy() const {
  double e = 0;
  for (size_t v = 0; v < num_vertices(); ++v) e += 0.5 * mass_[v] * at(v_, v).squaredNorm();
  return e;
}

double ClothSim::max_speed() const {
  double s = 0;
  for (size_t v = 0; v < num_vertices(); ++v) s = std::max(s, at(v_, v).norm());
  return s;
}

StrainStats ClothSim::strain() const {
  StrainStats st;
  const size_t nf = triangles_.size() / 3;
  std::vector<double> worst(nf);
  for (size_t t = 0; t < nf; ++t) {
    const uint32_t* c = &triangles_[3 * t];
    Eigen::Matrix<double, 3, 2> f = Eigen::Matrix<double, 3, 2>::Zero();
    for (int a = 0; a < 3; ++a) f += at(x_, c[a]) * Vec2(grad_[6 * t + 2 * size_t(a)], grad_[6 * t + 2 * size_t(a) + 1]).transpose();
    const Svd32 d = svd32(f);
    st.max = std::max(st.max, d.s1 - 1);
    st.min = std::min(st.min, d.s2 - 1);
    worst[t] = std::max(std::abs(d.s1 - 1), std::abs(d.s2 - 1));
  }
  std::sort(worst.begin(), worst.end());
  st.p99_abs = worst[std::min(nf - 1, nf * 99 / 100)];
  return st;
}

double ClothSim::deepest_penetration() const {
  double deepest = 0;
  for (size_t v = 0; v < num_vertices(); ++v) {
    deepest = std::max(deepest, -nearest(at(x_, v)).distance);
  }
  return deepest;
}

}  // namespace kdsm::sim
