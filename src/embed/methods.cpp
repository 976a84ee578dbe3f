// The three methods per pose and Table 1 (methods.h).
#include "embed/methods.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>

#include "error.h"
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
                               bool errors, uint64_t pose_index, MethodStats& s) {
  const size_t np = um.size() / 3;
  if (errors) {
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
  }
  for (const auto& [a, b] : edges_) {
    if (std::isnan(d[3 * a]) || std::isnan(d[3 * b])) continue;
    const double dd = std::hypot(d[3 * a] - d[3 * b], d[3 * a + 1] - d[3 * b + 1], d[3 * a + 2] - d[3 * b + 2]);
    if (dd > s.max_dd) {
      s.max_dd = dd;
      s.worst_pose = pose_index;
      s.worst_a = a;
      s.worst_b = b;
    }
    s.sum_dd += dd;
    ++s.edges;
  }
}

PoseMethods MethodsRunner::run(const body::Pose& pose, std::span<const float> gt, uint64_t pose_index,
                               bool errors) {
  using Clock = std::chrono::steady_clock;
  auto ms = [](Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double, std::milli>(b - a).count();
  };
  const auto t0 = Clock::now();
  std::vector<float> transforms;
  body::append_skinning_transforms(kdsm_.body.skeleton, pose, transforms);
  const kernels::LbsRig lbs{kdsm_.tets.vertices, kdsm_.joints, kdsm_.weights, kdsm_.influences,
                            uint32_t(kdsm_.body.skeleton.size())};
  std::vector<float> deformed(kdsm_.tets.vertices.size());
  kernels::lbs_cpu(lbs, transforms, {}, deformed);
  PoseMethods m;
  m.method1 = run_method1(kernel_, kdsm_.tets.tets, kdsm_.tets.vertices, deformed, gt, rest_cloth_,
                          seed_, pose_index);
  const auto t1 = Clock::now();
  m.method2 = run_method2(kdsm_.body.mesh, pose_body(kdsm_.body, pose), anchors_, gt, rest_cloth_);
  const auto t2 = Clock::now();
  m.hybrid = run_hybrid(hybrid_, m.method1.parents, kdsm_.tets.tets, kdsm_.tets.vertices,
                        deformed, gt, m.method2.um, rest_cloth_, triangles_, jacobi_, &laplacian_);
  const auto t3 = Clock::now();
  Table1& t = m.table;
  accumulate(m.method1.um, m.method1.d, deformed, gt, errors, pose_index, t.method1);
  accumulate(m.method2.um, m.method2.d, deformed, gt, errors, pose_index, t.method2);
  accumulate(m.hybrid.um, m.hybrid.d, deformed, gt, errors, pose_index, t.hybrid);
  if (t.hybrid.edges > 0) {
    t.worst_state_a = m.hybrid.state[t.hybrid.worst_a];
    t.worst_state_b = m.hybrid.state[t.hybrid.worst_b];
  }
  t.poses = 1;
  t.evaluated = errors ? 1 : 0;
  t.single = m.hybrid.single;
  t.chosen = m.hybrid.chosen;
  t.validated = m.hybrid.validated;
  t.morphed = m.hybrid.morphed;
  t.method1_undefined = m.method1.stats.parents[0];
  t.most_rounds = m.hybrid.rounds;
  table_.add(t);
  m.ms_method1 = ms(t0, t1);
  m.ms_method2 = ms(t1, t2);
  m.ms_hybrid = ms(t2, t3);
  m.ms_table = ms(t3, Clock::now());
  return m;
}

namespace {

void add_stats(MethodStats& a, const MethodStats& b) {
  a.max_error = std::max(a.max_error, b.max_error);
  a.sum_error += b.sum_error;
  a.vertices += b.vertices;
  if (b.max_dd > a.max_dd) {
    a.max_dd = b.max_dd;
    a.worst_pose = b.worst_pose;
    a.worst_a = b.worst_a;
    a.worst_b = b.worst_b;
  }
  a.sum_dd += b.sum_dd;
  a.edges += b.edges;
}

}  // namespace

void Table1::add(const Table1& o) {
  if (o.hybrid.max_dd > hybrid.max_dd) {
    worst_state_a = o.worst_state_a;
    worst_state_b = o.worst_state_b;
  }
  add_stats(method1, o.method1);
  add_stats(method2, o.method2);
  add_stats(hybrid, o.hybrid);
  poses += o.poses;
  evaluated += o.evaluated;
  single += o.single;
  chosen += o.chosen;
  validated += o.validated;
  morphed += o.morphed;
  method1_undefined += o.method1_undefined;
  most_rounds = std::max(most_rounds, o.most_rounds);
}

std::string Table1::serialize() const {
  std::ostringstream o;
  o.precision(17);
  o << poses << ' ' << evaluated << ' ' << single << ' ' << chosen << ' ' << validated << ' ' << morphed << ' '
    << method1_undefined << ' ' << most_rounds << ' ' << int(worst_state_a) << ' ' << int(worst_state_b);
  for (const MethodStats* m : {&method1, &method2, &hybrid}) {
    o << ' ' << m->max_error << ' ' << m->sum_error << ' ' << m->max_dd << ' ' << m->sum_dd << ' '
      << m->vertices << ' ' << m->edges << ' ' << m->worst_pose << ' ' << m->worst_a << ' ' << m->worst_b;
  }
  return o.str();
}

Table1 Table1::parse(const std::string& line) {
  std::istringstream in(line);
  Table1 t;
  int a = 0, b = 0;
  in >> t.poses >> t.evaluated >> t.single >> t.chosen >> t.validated >> t.morphed >> t.method1_undefined >>
      t.most_rounds >> a >> b;
  for (MethodStats* m : {&t.method1, &t.method2, &t.hybrid}) {
    in >> m->max_error >> m->sum_error >> m->max_dd >> m->sum_dd >> m->vertices >> m->edges >> m->worst_pose >>
        m->worst_a >> m->worst_b;
  }
  std::string rest;
  if (!in || (in >> rest) || a < 0 || a > 3 || b < 0 || b > 3) {
    throw Error("table", ErrorKind::kInput, "malformed Table 1 record: " + line.substr(0, 80));
  }
  t.worst_state_a = HybridState(a);
  t.worst_state_b = HybridState(b);
  return t;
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
  o << "\n" << poses << " poses";
  if (evaluated != poses) o << " (vertex errors over " << evaluated << " of them)";
  o << ". Hybrid: " << 100 * double(single) / total << " % single parent, "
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
  o << "{\n  \"poses\": " << poses << ", \"evaluated_poses\": " << evaluated << ",\n";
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
