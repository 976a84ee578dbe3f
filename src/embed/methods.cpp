// The three methods per pose and Table 1 (methods.h).
#include "embed/methods.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "lbs.h"

namespace kdsm::embed {

MethodsRunner::MethodsRunner(const build::Kdsm& kdsm, std::span<const float> rest_cloth,
                             std::span<const uint32_t> triangles, kernels::PointInTetKernel& kernel,
                             uint64_t seed, const HybridConfig& hybrid, kernels::JacobiKernel* jacobi)
    : kdsm_(kdsm), rest_cloth_(rest_cloth), triangles_(triangles), kernel_(kernel), jacobi_(jacobi),
      seed_(seed), hybrid_(hybrid) {
  kernel_.set_mesh(kdsm.tets.tets, uint32_t(kdsm.tets.num_vertices()),
                   kernels::build_tet_bvh(kdsm.tets.vertices, kdsm.tets.tets));
  anchors_ = make_anchors(kdsm.body.mesh, rest_cloth);
  laplacian_ = morph_laplacian(hybrid, rest_cloth, triangles);
  for (size_t f = 0; f + 2 < triangles.size(); f += 3) {
    for (int c = 0; c < 3; ++c) {
      const auto e = std::minmax(triangles[f + size_t(c)], triangles[f + size_t((c + 1) % 3)]);
      edges_.emplace_back(e.first, e.second);
    }
  }
  std::sort(edges_.begin(), edges_.end());
  edges_.erase(std::unique(edges_.begin(), edges_.end()), edges_.end());
}

void MethodsRunner::accumulate(std::span<const float> um, std::span<const float> d,
                               std::span<const float> deformed, std::span<const float> gt,
                               MethodStats& s) {
  const size_t np = um.size() / 3;
  std::vector<float> defined(um.begin(), um.end());
  for (float& x : defined) x = std::isnan(x) ? 0.0f : x;
  const Embedding e = embed_points(kernel_, kdsm_.tets.tets, kdsm_.tets.vertices, defined);
  const std::vector<float> world = apply_embedding(e, kdsm_.tets.tets, deformed);
  for (size_t p = 0; p < np; ++p) {
    if (std::isnan(um[3 * p])) continue;
    const double err = std::hypot(world[3 * p] - gt[3 * p], world[3 * p + 1] - gt[3 * p + 1],
                                  world[3 * p + 2] - gt[3 * p + 2]);
    s.max_error = std::max(s.max_error, err);
    s.sum_error += err;
    ++s.vertices;
  }
  for (const auto& [a, b] : edges_) {
    if (std::isnan(d[3 * a]) || std::isnan(d[3 * b])) continue;
    const double dd = std::hypot(d[3 * a] - d[3 * b], d[3 * a + 1] - d[3 * b + 1], d[3 * a + 2] - d[3 * b + 2]);
    if (dd > s.max_dd) {
      s.max_dd = dd;
      s.worst_pose = table_.poses;
      s.worst_a = a;
      s.worst_b = b;
    }
    s.sum_dd += dd;
    ++s.edges;
  }
}

PoseMethods MethodsRunner::run(const body::Pose& pose, std::span<const float> gt, uint64_t pose_index) {
  std::vector<float> transforms;
  body::append_skinning_transforms(kdsm_.body.skeleton, pose, transforms);
  const kernels::LbsRig lbs{kdsm_.tets.vertices, kdsm_.joints, kdsm_.weights, kdsm_.influences,
                            uint32_t(kdsm_.body.skeleton.size())};
  std::vector<float> deformed(kdsm_.tets.vertices.size());
  kernels::lbs_cpu(lbs, transforms, {}, deformed);
  PoseMethods m;
  m.method1 = run_method1(kernel_, kdsm_.tets.tets, kdsm_.tets.vertices, deformed, gt, rest_cloth_,
                          seed_, pose_index);
  m.method2 = run_method2(kdsm_.body.mesh, pose_body(kdsm_.body, pose), anchors_, gt, rest_cloth_);
  m.hybrid = run_hybrid(hybrid_, m.method1.parents, kdsm_.tets.tets, kdsm_.tets.vertices,
                        deformed, gt, m.method2.um, rest_cloth_, triangles_, jacobi_, &laplacian_);
  accumulate(m.method1.um, m.method1.d, deformed, gt, table_.method1);
  accumulate(m.method2.um, m.method2.d, deformed, gt, table_.method2);
  const double worst = table_.hybrid.max_dd;
  accumulate(m.hybrid.um, m.hybrid.d, deformed, gt, table_.hybrid);
  if (table_.hybrid.max_dd > worst) {
    table_.worst_state_a = m.hybrid.state[table_.hybrid.worst_a];
    table_.worst_state_b = m.hybrid.state[table_.hybrid.worst_b];
  }
  ++table_.poses;
  table_.single += m.hybrid.single;
  table_.chosen += m.hybrid.chosen;
  table_.validated += m.hybrid.validated;
  table_.morphed += m.hybrid.morphed;
  table_.method1_undefined += m.method1.stats.parents[0];
  table_.most_rounds = std::max(table_.most_rounds, m.hybrid.rounds);
  return m;
}

std::string Table1::markdown() const {
  std::ostringstream o;
  o.precision(4);
  o << "| method | max vertex error (cm) | mean vertex error (cm) | max ‖Δd‖ (cm) | mean ‖Δd‖ (cm) |\n"
    << "|---|---|---|---|---|\n";
  auto row = [&](const char* name, const MethodStats& s) {
    o << "| " << name << " | " << 1e2 * s.max_error << " | " << 1e2 * s.mean_error() << " | "
      << 1e2 * s.max_dd << " | " << 1e2 * s.mean_dd() << " |\n";
  };
  row("Method 1", method1);
  row("Method 2", method2);
  row("Hybrid", hybrid);
  const double total = double(single + chosen + validated + morphed);
  o << "\n" << poses << " poses. Hybrid: " << 100 * double(single) / total << " % single parent, "
    << 100 * double(chosen) / total << " % chosen (several parents, one within 1 cm of Method 2), "
    << 100 * double(validated) / total << " % validated, " << 100 * double(morphed) / total
    << " % morphed; at most " << most_rounds << " rounds. Method 1 undefined (no candidate) on "
    << method1_undefined << " vertex·poses, left out of its row. Hybrid's largest ‖Δd‖: pose "
    << hybrid.worst_pose << ", edge " << hybrid.worst_a << " (" << state_name(worst_state_a) << ") – "
    << hybrid.worst_b << " (" << state_name(worst_state_b) << ").\n";
  return o.str();
}

std::string Table1::json() const {
  std::ostringstream o;
  o.precision(6);
  auto method = [&](const char* name, const MethodStats& s) {
    o << "  \"" << name << "\": {\"max_error_cm\": " << 1e2 * s.max_error
      << ", \"mean_error_cm\": " << 1e2 * s.mean_error() << ", \"max_dd_cm\": " << 1e2 * s.max_dd
      << ", \"mean_dd_cm\": " << 1e2 * s.mean_dd() << ", \"vertices\": " << s.vertices
      << ", \"edges\": " << s.edges << ", \"max_dd_at\": {\"pose\": " << s.worst_pose
      << ", \"edge\": [" << s.worst_a << ", " << s.worst_b << "]}},\n";
  };
  o << "{\n  \"poses\": " << poses << ",\n";
  method("method1", method1);
  method("method2", method2);
  method("hybrid", hybrid);
  o << "  \"hybrid_states\": {\"single\": " << single << ", \"chosen\": " << chosen
    << ", \"validated\": " << validated << ", \"morphed\": " << morphed << "},\n"
    << "  \"hybrid_most_rounds\": " << most_rounds << ",\n  \"method1_undefined\": "
    << method1_undefined << ",\n  \"hybrid_max_dd_states\": [\"" << state_name(worst_state_a)
    << "\", \"" << state_name(worst_state_b) << "\"]\n}\n";
  return o.str();
}

}  // namespace kdsm::embed
