// Ground-truth drape: quasi-static projective dynamics (drape.h; Bouaziz et al. 2014).
#include "cloth/drape.h"

#include <Eigen/Geometry>
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>

#include "base/error.h"
#include "body/closest_point.h"
#include "body/pose_batch.h"
#include "kernels/lbs.h"
#include "mesh/topology.h"
#include "tetmesh/tet_locator.h"

namespace kdsm::cloth {

struct DrapeRig::Factor {
  Eigen::SparseMatrix<double> matrix;  // I + k_s L_s + k_b D_b (D_b: bending degrees)
  std::vector<Eigen::Index> diagonal;  // position of (v, v) in matrix.valuePtr()
};

DrapeRig::~DrapeRig() = default;

namespace {

using Vec3 = Eigen::Vector3f;

Vec3 at(std::span<const float> a, size_t i) { return {a[3 * i], a[3 * i + 1], a[3 * i + 2]}; }

// CSR lists from (key, value) pairs over keys 0..n−1, values in pair order.
void csr(size_t n, std::vector<std::pair<uint32_t, uint32_t>> pairs, std::vector<uint32_t>& start,
         std::vector<uint32_t>& items) {
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  start.assign(n + 1, 0);
  for (const auto& [k, v] : pairs) ++start[k + 1];
  for (size_t k = 0; k < n; ++k) start[k + 1] += start[k];
  items.resize(pairs.size());
  for (size_t i = 0; i < pairs.size(); ++i) items[i] = pairs[i].second;
}

std::vector<float> skin(const kernels::LbsRig& rig, const body::Skeleton& skeleton,
                        const body::Pose& pose, std::span<const uint32_t> indices) {
  std::vector<float> transforms;
  body::append_skinning_transforms(skeleton, pose, transforms);
  std::vector<float> out(indices.size() * 3);
  kernels::lbs_cpu(rig, transforms, indices, out);
  return out;
}

}  // namespace

DrapeRig::DrapeRig(const build::Kdsm& kdsm, std::span<const float> cloth_vertices,
                   std::span<const uint32_t> cloth_triangles, const DrapeConfig& config)
    : kdsm_(kdsm),
      rest_(cloth_vertices.begin(), cloth_vertices.end()),
      triangles_(cloth_triangles.begin(), cloth_triangles.end()) {
  const size_t nv = rest_.size() / 3;
  if (triangles_.empty() || nv == 0 || rest_.size() % 3 || triangles_.size() % 3) {
    throw Error("drape", ErrorKind::kInput, "the cloth has no triangles");
  }
  for (uint32_t v : triangles_) {
    if (v >= nv) {
      throw Error("drape", ErrorKind::kInput, "cloth triangle index " + std::to_string(v) +
                                                  " ≥ " + std::to_string(nv) + " vertices");
    }
  }

  // The rest embedding λ^{m_o}: one containing tet per vertex (the deepest if several).
  const tetmesh::TetLocator locator(kdsm.tets);
  std::vector<int64_t> local(kdsm.tets.num_vertices(), -1);
  embed_corner_.resize(4 * nv);
  embed_bary_.resize(4 * nv);
  size_t outside = 0, first_outside = 0;
  for (size_t v = 0; v < nv; ++v) {
    Eigen::Vector4d bary;
    const int64_t t = locator.locate(at(rest_, v).cast<double>(), 1e-6, &bary);
    if (t < 0) {
      if (outside++ == 0) first_outside = v;
      continue;
    }
    for (int c = 0; c < 4; ++c) {
      const uint32_t k = kdsm.tets.tets[4 * size_t(t) + size_t(c)];
      if (local[k] < 0) {
        local[k] = int64_t(kdsm_indices_.size());
        kdsm_indices_.push_back(k);
      }
      embed_corner_[4 * v + size_t(c)] = uint32_t(local[k]);
      embed_bary_[4 * v + size_t(c)] = float(bary[c]);
    }
  }
  if (outside) {
    const Vec3 p = at(rest_, first_outside) * 100.0f;
    throw Error("drape", ErrorKind::kInput,
                std::to_string(outside) + " of " + std::to_string(nv) +
                    " rest cloth vertices lie outside the KDSM (first: vertex " +
                    std::to_string(first_outside) + " at (" + std::to_string(p.x()) + ", " +
                    std::to_string(p.y()) + ", " + std::to_string(p.z()) +
                    ") cm); build the KDSM with a larger --thickness");
  }

  // Edges with the vertices opposite them: stretch on every edge, bending across every
  // edge two triangles share.
  auto length = [&](uint32_t a, uint32_t b) { return (at(rest_, a) - at(rest_, b)).norm(); };
  const mesh::Topology topology(triangles_, nv, "drape", "the cloth");
  for (const mesh::Edge& e : topology.edges()) {
    stretch_.push_back({e.a, e.b, length(e.a, e.b)});
    const uint32_t c = std::min(e.opposite[0], e.opposite[1]), d = std::max(e.opposite[0], e.opposite[1]);
    if (!e.boundary() && c != d) bending_.push_back({c, d, length(c, d)});
  }
  // The collision body: triangles with a corner within body_reach of the cloth's box.
  const body::BodyMesh& mesh = kdsm.body.mesh;
  Vec3 lo = Vec3::Constant(INFINITY), hi = -lo;
  for (size_t v = 0; v < nv; ++v) {
    lo = lo.cwiseMin(at(rest_, v));
    hi = hi.cwiseMax(at(rest_, v));
  }
  lo.array() -= float(config.body_reach);
  hi.array() += float(config.body_reach);
  std::vector<int64_t> body_local(mesh.num_vertices(), -1);
  for (size_t f = 0; f < mesh.num_triangles(); ++f) {
    bool near = false;
    for (int c = 0; c < 3; ++c) {
      const Vec3 p = at(mesh.vertices, mesh.triangles[3 * f + size_t(c)]);
      near |= (p.array() >= lo.array()).all() && (p.array() <= hi.array()).all();
    }
    if (!near) continue;
    for (int c = 0; c < 3; ++c) {
      const uint32_t k = mesh.triangles[3 * f + size_t(c)];
      if (body_local[k] < 0) {
        body_local[k] = int64_t(body_vertex_.size());
        body_vertex_.push_back(k);
      }
      body_triangles_.push_back(uint32_t(body_local[k]));
    }
  }
  if (body_triangles_.empty()) {
    throw Error("drape", ErrorKind::kInput, "no body triangle lies near the cloth");
  }
  const size_t nb = body_vertex_.size();
  std::vector<std::pair<uint32_t, uint32_t>> nbr, tri;
  for (size_t f = 0; f < body_triangles_.size() / 3; ++f) {
    for (int c = 0; c < 3; ++c) {
      const uint32_t a = body_triangles_[3 * f + size_t(c)];
      nbr.emplace_back(a, body_triangles_[3 * f + size_t((c + 1) % 3)]);
      nbr.emplace_back(a, body_triangles_[3 * f + size_t((c + 2) % 3)]);
      tri.emplace_back(a, uint32_t(f));
    }
  }
  csr(nb, std::move(nbr), body_nbr_start_, body_nbr_);
  csr(nb, std::move(tri), body_tri_start_, body_tri_);

  // Each cloth vertex's nearest collision vertex at rest: the walk's first start.
  std::vector<float> body_rest(3 * nb);
  for (size_t b = 0; b < nb; ++b) {
    for (int c = 0; c < 3; ++c) body_rest[3 * b + size_t(c)] = mesh.vertices[3 * body_vertex_[b] + size_t(c)];
  }
  const body::ClosestPointQuery query(body_rest, body_triangles_);
  rest_nearest_.resize(nv);
  for (size_t v = 0; v < nv; ++v) {
    const Eigen::Vector3d p = at(rest_, v).cast<double>();
    const body::ClosestPoint cp = query.closest(p);
    int best = 0;
    for (int c = 1; c < 3; ++c) best = cp.barycentric[c] > cp.barycentric[best] ? c : best;
    rest_nearest_[v] = body_triangles_[3 * cp.triangle + uint32_t(best)];
  }

  // The global step's matrix: I (unit masses over h², scaled out) + k_s L_s + k_b D_b.
  std::vector<Eigen::Triplet<double>> entries;
  for (size_t v = 0; v < nv; ++v) entries.emplace_back(int(v), int(v), 1.0);
  auto add = [&](const std::vector<Link>& links, double k) {
    for (const Link& l : links) {
      entries.emplace_back(int(l.a), int(l.a), k);
      entries.emplace_back(int(l.b), int(l.b), k);
      entries.emplace_back(int(l.a), int(l.b), -k);
      entries.emplace_back(int(l.b), int(l.a), -k);
    }
  };
  add(stretch_, config.stretch_weight);
  // Bending enters the matrix by its diagonal only (the coupling is taken from the current
  // iterate, a Jacobi splitting): the factor keeps the edge graph's sparsity, and k_b ≪ k_s.
  for (const Link& l : bending_) {
    entries.emplace_back(int(l.a), int(l.a), config.bending_weight);
    entries.emplace_back(int(l.b), int(l.b), config.bending_weight);
  }
  factor_ = std::make_unique<Factor>();
  Eigen::SparseMatrix<double>& a = factor_->matrix;
  a.resize(Eigen::Index(nv), Eigen::Index(nv));
  a.setFromTriplets(entries.begin(), entries.end());
  a.makeCompressed();
  factor_->diagonal.resize(nv);
  for (Eigen::Index c = 0; c < a.outerSize(); ++c) {
    for (Eigen::Index k = a.outerIndexPtr()[c]; k < a.outerIndexPtr()[c + 1]; ++k) {
      if (a.innerIndexPtr()[k] == c) factor_->diagonal[size_t(c)] = k;
    }
  }
  factor_dt_ = config.dt;
  factor_ks_ = config.stretch_weight;
  factor_kb_ = config.bending_weight;
}

std::vector<float> DrapeRig::skin_through_kdsm(const body::Pose& pose) const {
  const kernels::LbsRig rig{kdsm_.tets.vertices, kdsm_.joints, kdsm_.weights, kdsm_.influences,
                            uint32_t(kdsm_.body.skeleton.size())};
  const std::vector<float> skinned = skin(rig, kdsm_.body.skeleton, pose, kdsm_indices_);
  std::vector<float> out(rest_.size(), 0.0f);
  for (size_t v = 0; v < num_vertices(); ++v) {
    for (int c = 0; c < 4; ++c) {
      const size_t k = embed_corner_[4 * v + size_t(c)];
      const float w = embed_bary_[4 * v + size_t(c)];
      for (int d = 0; d < 3; ++d) out[3 * v + size_t(d)] += w * skinned[3 * k + size_t(d)];
    }
  }
  return out;
}

std::vector<float> DrapeRig::skin_body(const body::Pose& pose) const {
  const body::BodyMesh& mesh = kdsm_.body.mesh;
  const kernels::LbsRig rig{mesh.vertices, mesh.joints, mesh.weights, body::kBodyInfluences,
                            uint32_t(kdsm_.body.skeleton.size())};
  return skin(rig, kdsm_.body.skeleton, pose, body_vertex_);
}

DrapeResult drape_pose(const DrapeRig& rig, const DrapeConfig& config, const body::Pose& pose) {
  const auto t0 = std::chrono::steady_clock::now();
  const size_t nv = rig.num_vertices();
  const std::vector<float> start = rig.skin_through_kdsm(pose);
  const std::vector<float> body_flat = rig.skin_body(pose);
  const size_t nb = body_flat.size() / 3;
  std::vector<Vec3> body(nb), normal(nb, Vec3::Zero());
  for (size_t b = 0; b < nb; ++b) body[b] = at(body_flat, b);
  for (size_t f = 0; f < rig.body_triangles_.size(); f += 3) {
    const uint32_t a = rig.body_triangles_[f], b = rig.body_triangles_[f + 1], c = rig.body_triangles_[f + 2];
    const Vec3 n = (body[b] - body[a]).cross(body[c] - body[a]);  // area-weighted
    normal[a] += n;
    normal[b] += n;
    normal[c] += n;
  }
  for (Vec3& n : normal) n.normalize();

  std::vector<Vec3> x(nv), prev(nv), vel(nv, Vec3::Zero());
  for (size_t v = 0; v < nv; ++v) x[v] = at(start, v);
  std::vector<uint32_t> nearest = rig.rest_nearest_;
  std::vector<Vec3> plane_q(nv), plane_n(nv);

  // Vertex v's contact plane from its closest point on body triangle t.
  auto set_plane = [&](size_t v, const body::ClosestPoint& closest, const uint32_t* t) {
    plane_q[v] = closest.point.cast<float>();
    // The plane's normal: the direction from the closest point, exact for a distance
    // field, signed by the surface normal there (interpolated; the triangle's own where
    // corners of zero area leave none); the surface normal itself when p is on it.
    Vec3 surface = float(closest.barycentric[0]) * normal[t[0]] +
                   float(closest.barycentric[1]) * normal[t[1]] +
                   float(closest.barycentric[2]) * normal[t[2]];
    if (!(surface.squaredNorm() > 1e-12f)) {
      surface = (body[t[1]] - body[t[0]]).cross(body[t[2]] - body[t[0]]);
      if (!(surface.squaredNorm() > 0)) surface = Vec3::UnitY();
    }
    surface.normalize();
    const Vec3 away = x[v] - plane_q[v];
    const float distance = away.norm();
    plane_n[v] = distance > 1e-5f ? Vec3((away.dot(surface) >= 0 ? 1.0f : -1.0f) / distance * away)
                                  : surface;
  };

  // The contact plane of vertex v: walk to the nearest body vertex, then the closest point
  // on its triangles with the normal interpolated there.
  auto refresh_plane = [&](size_t v) {
    const Vec3 p = x[v];
    uint32_t cur = nearest[v];
    float best = (body[cur] - p).squaredNorm();
    for (int moves = 0; moves < 256; ++moves) {
      uint32_t next = cur;
      for (uint32_t i = rig.body_nbr_start_[cur]; i < rig.body_nbr_start_[cur + 1]; ++i) {
        const uint32_t n = rig.body_nbr_[i];
        const float d = (body[n] - p).squaredNorm();
        if (d < best) {
          best = d;
          next = n;
        }
      }
      if (next == cur) break;
      cur = next;
    }
    nearest[v] = cur;
    const Eigen::Vector3d pd = p.cast<double>();
    body::ClosestPoint closest;
    uint32_t closest_tri = 0;
    closest.distance = INFINITY;
    for (uint32_t i = rig.body_tri_start_[cur]; i < rig.body_tri_start_[cur + 1]; ++i) {
      const uint32_t f = rig.body_tri_[i];
      const uint32_t* t = &rig.body_triangles_[3 * f];
      const body::ClosestPoint cp = body::closest_on_triangle(
          pd, body[t[0]].cast<double>(), body[t[1]].cast<double>(), body[t[2]].cast<double>());
      if (cp.distance < closest.distance) {
        closest = cp;
        closest_tri = f;
      }
    }
    set_plane(v, closest, &rig.body_triangles_[3 * closest_tri]);
  };

  if (config.dt != rig.factor_dt_ || config.stretch_weight != rig.factor_ks_ ||
      config.bending_weight != rig.factor_kb_) {
    throw Error("drape", ErrorKind::kInternal, "drape config differs from the rig's factor");
  }
  const float h = float(config.dt), thickness = float(config.thickness);
  const Vec3 g_h2(0.0f, -float(config.gravity) * h * h, 0.0f);
  const float keep = 1.0f - float(config.damping);
  const double ks = config.stretch_weight, kb = config.bending_weight;
  const double kc = config.contact_weight;
  const float reach = thickness + float(config.contact_margin);
  const float slip = float(std::clamp(config.contact_slip, 0.0, 1.0));
  std::vector<uint8_t> released(nv, 0);
  std::vector<Vec3> target(nv);
  Eigen::MatrixXd rhs(Eigen::Index(nv), 3), solved(Eigen::Index(nv), 3);
  std::vector<Vec3> inertial(nv);
  std::vector<uint8_t> contact(nv, 0);
  Eigen::SparseMatrix<double> matrix = rig.factor_->matrix;
  Eigen::SimplicialLLT<Eigen::SparseMatrix<double>> llt;
  llt.analyzePattern(matrix);

  // k Dᵀp: each link pulls its ends toward its rest length along its current direction.
  auto add_targets = [&](const std::vector<DrapeRig::Link>& links, double k) {
    for (const DrapeRig::Link& l : links) {
      const Vec3 e = x[l.a] - x[l.b];
      const float len = e.norm();
      if (!(len > 1e-9f)) continue;
      const Eigen::Vector3d p = (double(l.rest / len) * e.cast<double>()) * k;
      rhs.row(Eigen::Index(l.a)) += p.transpose();
      rhs.row(Eigen::Index(l.b)) -= p.transpose();
    }
  };
  // x pushed out to the contact distance of its plane, if below it.
  auto pushed_out = [&](size_t v, const Vec3& p) -> Vec3 {
    const float depth = thickness - plane_n[v].dot(p - plane_q[v]);
    return depth > 0 ? Vec3(p + depth * plane_n[v]) : p;
  };

  const int refresh = std::max(1, config.contact_refresh);
  for (int step = 0; step < config.steps; ++step) {
    if (step % refresh == 0) {
      // New contact planes and contact set, and the matrix I + k_s L_s + k_b D_b + k_c C.
      double* diag = matrix.valuePtr();
      const std::vector<uint8_t> last_contact = contact;
      for (size_t v = 0; v < nv; ++v) {
        refresh_plane(v);
        // Predicted: where the step would take the vertex without the cloth's forces.
        const Vec3 predicted = x[v] + keep * h * vel[v] + g_h2;
        contact[v] = !released[v] && plane_n[v].dot(predicted - plane_q[v]) < reach;
        diag[rig.factor_->diagonal[v]] =
            rig.factor_->matrix.valuePtr()[rig.factor_->diagonal[v]] + (contact[v] ? kc : 0.0);
      }
      if (step == 0 || contact != last_contact) {
        llt.factorize(matrix);
        if (llt.info() != Eigen::Success) {
          throw Error("drape", ErrorKind::kInternal, "the global step's factorisation failed");
        }
      }
    }
    for (size_t v = 0; v < nv; ++v) {
      prev[v] = x[v];
      inertial[v] = x[v] + keep * h * vel[v] + g_h2;
      x[v] = inertial[v];
    }
    for (int it = 0; it < config.iterations; ++it) {
      for (size_t v = 0; v < nv; ++v) {
        Eigen::Vector3d r = inertial[v].cast<double>();
        // A contact's target: where it was, moved by `slip` of its motion, pushed out.
        if (contact[v]) {
          target[v] = pushed_out(v, prev[v] + slip * (x[v] - prev[v]));
          r += kc * target[v].cast<double>();
        }
        rhs.row(Eigen::Index(v)) = r.transpose();
      }
      add_targets(rig.stretch_, ks);
      for (const DrapeRig::Link& l : rig.bending_) {  // the splitting's coupling
        const Vec3 e = x[l.a] - x[l.b];
        const float len = e.norm();
        const Vec3 p = len > 1e-9f ? Vec3((l.rest / len) * e) : Vec3::Zero();
        rhs.row(Eigen::Index(l.a)) += (kb * (x[l.b] + p).cast<double>()).transpose();
        rhs.row(Eigen::Index(l.b)) += (kb * (x[l.a] - p).cast<double>()).transpose();
      }
      solved = llt.solve(rhs);
      for (size_t v = 0; v < nv; ++v) {
        const Vec3 s = solved.row(Eigen::Index(v)).transpose().cast<float>();
        // A contact the cloth pulls off the body (the solve leaves it above its target)
        // is released for the next step: contacts push, never pull.
        if (it + 1 == config.iterations) {
          released[v] = contact[v] && plane_n[v].dot(s - target[v]) > 1e-7f;
        }
        x[v] = s;
      }
    }
    for (size_t v = 0; v < nv; ++v) {
      x[v] = pushed_out(v, x[v]);  // no vertex ends a step below its contact distance
      vel[v] = (x[v] - prev[v]) / h;
    }
  }

  // Out of the body against fresh planes too: a vertex that moved in its last step can
  // have a nearer surface than the plane it was held by. And the exact closest point (a
  // grid query over the skinned body, bounded by the walk's), not only the walk's, which
  // can stop at a local minimum where the skinned body folds into itself (armpits). The
  // search reaches kExactReach: a vertex farther from every surface than that keeps the
  // walk's plane (it would have to lie that deep inside another part of the body).
  constexpr double kExactReach = 0.015;
  const body::ClosestPointQuery exact(body_flat, rig.body_triangles_, 0.01);
  for (size_t v = 0; v < nv; ++v) {
    refresh_plane(v);
    const double bound = std::min(double((x[v] - plane_q[v]).norm()), kExactReach);
    const body::ClosestPoint cp = exact.closest(x[v].cast<double>(), bound * (1 - 1e-6));
    if (cp.triangle != body::ClosestPointQuery::kNoTriangle) {
      set_plane(v, cp, &rig.body_triangles_[3 * cp.triangle]);
    }
    x[v] = pushed_out(v, x[v]);
  }

  DrapeResult result;
  result.positions.resize(3 * nv);
  double from_start = 0;
  // Depth below the body and contacts, by the exact closest point within the contact
  // distance (+1 mm): a short, cheap search. After the pass above a vertex is either
  // pushed to the contact distance of its nearest surface (so whatever is now nearest lies
  // within it) or was already that far outside; one farther than kExactReach from every
  // surface counts as outside.
  const float touch = thickness + 1e-3f;
  for (size_t v = 0; v < nv; ++v) {
    const body::ClosestPoint cp = exact.closest(x[v].cast<double>(), touch);
    if (cp.triangle != body::ClosestPointQuery::kNoTriangle) {
      set_plane(v, cp, &rig.body_triangles_[3 * cp.triangle]);
      const float d = plane_n[v].dot(x[v] - plane_q[v]);
      result.stats.max_penetration = std::max(result.stats.max_penetration, double(-d));
      ++result.stats.contacts;
    }
    from_start += (x[v] - at(start, v)).norm();
    for (int c = 0; c < 3; ++c) result.positions[3 * v + size_t(c)] = x[v][c];
  }
  result.stats.mean_from_start = from_start / double(nv);
  for (float c : result.positions) {
    if (!std::isfinite(c)) throw Error("drape", ErrorKind::kInternal, "the drape diverged (non-finite positions)");
  }
  result.stats.max_strain = -INFINITY;
  result.stats.min_strain = INFINITY;
  for (const DrapeRig::Link& l : rig.stretch_) {
    const double strain = double((x[l.a] - x[l.b]).norm() / l.rest) - 1.0;
    result.stats.max_strain = std::max(result.stats.max_strain, strain);
    result.stats.min_strain = std::min(result.stats.min_strain, strain);
    result.stats.mean_abs_strain += std::abs(strain);
  }
  result.stats.mean_abs_strain /= double(rig.stretch_.size());
  result.stats.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

void run_drape(const DrapeRig& rig, const DrapeConfig& config, std::span<const body::Pose> poses,
               int threads, const std::function<void(size_t, DrapeResult&&)>& done) {
  body::run_pose_batch<DrapeResult>(
      poses.size(), threads, false, [&](size_t i) { return drape_pose(rig, config, poses[i]); },
      [&](size_t i, DrapeResult&& r) {
        if (done) done(i, std::move(r));
      });
}

}  // namespace kdsm::cloth
