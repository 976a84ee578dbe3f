// Ground truth by simulation (ground_truth.h): the drive from the rest pose, the hold, the
// plausibility figures.
#include "sim/ground_truth.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cmath>

#include "base/error.h"
#include "body/closest_point.h"
#include "body/pose_batch.h"
#include "body/skeleton.h"
#include "kernels/lbs.h"
#include "sim/collision_body.h"
#include "sim/delta_mush.h"
#include "sim/piercing.h"

namespace kdsm::sim {
namespace {

[[noreturn]] void fail(ErrorKind kind, const std::string& what) { throw Error("sim", kind, what); }

double ease(double tau) {
  tau = std::clamp(tau, 0.0, 1.0);
  return tau * tau * (3 - 2 * tau);
}

}  // namespace

std::string implausible(const GroundTruthStats& s, const PlausibilityLimits& l) {
  std::string why;
  auto add = [&](const std::string& m) { why += (why.empty() ? "" : "; ") + m; };
  if (s.body_piercing > l.max_body_piercing) {
    add(std::to_string(s.body_piercing) + " cloth edges pierce the body (limit " + std::to_string(l.max_body_piercing) + ")");
  }
  if (s.self_piercing > l.max_self_piercing) {
    add(std::to_string(s.self_piercing) + " cloth edges pierce the cloth (limit " + std::to_string(l.max_self_piercing) + ")");
  }
  if (!(s.strain.max <= l.max_strain)) {
    add("a triangle is stretched by " + std::to_string(s.strain.max) + " (limit " + std::to_string(l.max_strain) + ")");
  }
  if (l.require_settled && s.simulated && !s.settled) add("not settled after " + std::to_string(s.frames) + " frames");
  if (s.body_self_piercing > l.max_body_self_piercing) {
    add("the body intersects itself under the cloth: " + std::to_string(s.body_self_piercing) + " body edges (limit " +
        std::to_string(l.max_body_self_piercing) + ")" + (s.simulated ? "" : "; not simulated"));
  }
  return why;
}

const char* const kGroundTruthCsvColumns =
    "gt_frames,gt_drive_frames,gt_settled,gt_moving_share,gt_body_piercing,gt_self_piercing,gt_depth_mm,"
    "gt_strain_max,gt_strain_min,gt_strain_p99,gt_seconds,gt_body_self_piercing,gt_simulated";

std::string ground_truth_csv(const GroundTruthStats& s) {
  char line[256];
  std::snprintf(line, sizeof line, "%d,%d,%d,%.4f,%u,%u,%.3f,%.4f,%.4f,%.4f,%.3f,%u,%d", s.frames, s.drive_frames,
                s.settled ? 1 : 0, s.moving_share, s.body_piercing, s.self_piercing, 1e3 * s.max_penetration,
                s.strain.max, s.strain.min, s.strain.p99_abs, s.seconds, s.body_self_piercing, s.simulated ? 1 : 0);
  return line;
}

GroundTruthRig::GroundTruthRig(const body::Body& body, std::span<const float> cloth_vertices,
                               std::span<const uint32_t> cloth_triangles, const GroundTruthConfig& config,
                               const CollisionBody* proxy)
    : config_(config),
      skeleton_(body.skeleton),
      body_rest_(body.mesh.vertices),
      body_joints_(body.mesh.joints),
      body_weights_(body.mesh.weights),
      rest_(cloth_vertices.begin(), cloth_vertices.end()),
      triangles_(cloth_triangles.begin(), cloth_triangles.end()) {
  if (!(config_.drive_time >= 0 && config_.max_body_step > 0 && config_.max_settle_frames >= 0 &&
        config_.min_settle_frames >= 0 && config_.body_smoothing >= 0 && config_.settle_motion >= 0 && config_.settle_share >= 0 &&
        config_.collision.triangles > 0 && config_.under_cloth >= 0)) {
    fail(ErrorKind::kInput, "ground-truth settings out of range");
  }
  prototype_ = std::make_unique<ClothSim>(rest_, triangles_, config_.sim);
  prototype_->prepare();  // every pose's copy shares the factor
  edges_ = mesh_edges(triangles_);
  // The collision body: the body decimated (collision_body.h).
  const CollisionBody made = proxy ? CollisionBody{} : make_collision_body(body, config_.collision);
  if (!proxy) proxy = &made;
  for (uint32_t v : proxy->vertices) {
    if (v >= body_rest_.size() / 3) fail(ErrorKind::kInput, "the collision body names a vertex the body lacks");
  }
  body_vertex_ = proxy->vertices;
  body_triangles_ = proxy->triangles;
  if (body_triangles_.empty()) fail(ErrorKind::kInput, "the body has no triangles");
  if (config_.body_smoothing > 0) {
    mush_ = std::make_unique<DeltaMush>(skin_body(body::Pose::rest(skeleton_)), body_triangles_, config_.body_smoothing);
  }
  // The body under the cloth: collision vertices within under_cloth of the rest cloth.
  const std::vector<float> rest_body = skin_body(body::Pose::rest(skeleton_));
  const body::ClosestPointQuery near_cloth(rest_, triangles_);
  std::vector<uint8_t> under(rest_body.size() / 3);
  for (size_t v = 0; v < under.size(); ++v) {
    const Eigen::Vector3d p(rest_body[3 * v], rest_body[3 * v + 1], rest_body[3 * v + 2]);
    under[v] = near_cloth.closest(p, config_.under_cloth).triangle != body::ClosestPointQuery::kNoTriangle;
  }
  const std::vector<uint32_t> edges = mesh_edges(body_triangles_);
  for (size_t e = 0; e < edges.size(); e += 2) {
    if (under[edges[e]] && under[edges[e + 1]]) under_cloth_edges_.insert(under_cloth_edges_.end(), {edges[e], edges[e + 1]});
  }
}

uint32_t GroundTruthRig::body_self_piercing(const body::Pose& pose) const {
  const std::vector<float> bf = skin_body(pose);
  const std::vector<double> bd(bf.begin(), bf.end());
  return count_piercing_edges(bd, under_cloth_edges_, bd, body_triangles_, true);
}

GroundTruthRig::~GroundTruthRig() = default;

void GroundTruthRig::check_pose(const body::Pose& pose) const {
  if (pose.local_rotations.size() != skeleton_.size()) {
    fail(ErrorKind::kInput, "a pose with " + std::to_string(pose.local_rotations.size()) + " joint rotations for a " +
                                std::to_string(skeleton_.size()) + "-joint skeleton");
  }
  for (const Eigen::Quaterniond& q : pose.local_rotations) {
    if (!q.coeffs().allFinite()) fail(ErrorKind::kInput, "a pose has a non-finite rotation");
  }
  if (!pose.root_translation.allFinite()) fail(ErrorKind::kInput, "a pose has a non-finite root translation");
}

std::vector<float> GroundTruthRig::skin_body(const body::Pose& pose) const {
  const kernels::LbsRig rig{body_rest_, body_joints_, body_weights_, body::kBodyInfluences, uint32_t(skeleton_.size())};
  std::vector<float> transforms;
  body::append_skinning_transforms(skeleton_, pose, transforms);
  std::vector<float> out(body_vertex_.size() * 3);
  kernels::lbs_cpu(rig, transforms, body_vertex_, out);
  if (mush_) mush_->apply(out);
  return out;
}

body::Pose GroundTruthRig::blend(const body::Pose& from, const body::Pose& to, double s) {
  body::Pose p;
  p.local_rotations.resize(to.local_rotations.size());
  for (size_t j = 0; j < to.local_rotations.size(); ++j) {
    p.local_rotations[j] = from.local_rotations[j].slerp(s, to.local_rotations[j]).normalized();
  }
  p.root_translation = (1 - s) * from.root_translation + s * to.root_translation;
  return p;
}

int GroundTruthRig::drive_frames(const body::Pose& from, const body::Pose& to, double seconds) const {
  const SimConfig& sc = config_.sim;
  int frames = std::max(1, int(std::ceil(seconds * sc.frame_rate - 1e-9)));
  // The body's largest move in a frame of the eased drive, measured at frame ends; the
  // drive is stretched until a substep's share of it is within max_body_step.
  for (int attempt = 0; attempt < 8; ++attempt) {
    std::vector<float> last = skin_body(from);
    double worst = 0;
    for (int f = 1; f <= frames; ++f) {
      const std::vector<float> now = skin_body(blend(from, to, ease(double(f) / frames)));
      for (size_t v = 0; v < now.size(); v += 3) {
        const double d = std::hypot(now[v] - last[v], now[v + 1] - last[v + 1], now[v + 2] - last[v + 2]);
        worst = std::max(worst, d);
      }
      last = now;
    }
    const double per_substep = worst / sc.substeps;
    if (per_substep <= config_.max_body_step) return frames;
    frames = int(std::ceil(frames * per_substep / config_.max_body_step * 1.05));
  }
  return frames;
}

// One frame of substeps. A moving body is skinned at the frame's end and goes there in a
// straight line, vertex by vertex, over the substeps (its surface velocity the chord's):
// one skinning a frame instead of one a substep, and a substep's move exactly 1/substeps of
// the frame's, the figure drive_frames bounds.
struct GroundTruthRig::Drive {
  const GroundTruthRig& rig;
  ClothSim& cloth;
  MeshCollider& body;
  std::vector<float> body_x;
  bool body_still = false;
  double body_seconds = 0;  // moving the collider

  // body_end: the body at the frame's end (empty: it stays where it is).
  void frame(std::span<const float> body_end) {
    const double h = cloth.config().substep();
    const int n = cloth.config().substeps;
    const std::vector<float> start = body_x;
    if (!body_end.empty()) {
      const auto t0 = std::chrono::steady_clock::now();
      body.sweep_to(body_end);  // the frame's substeps go there in a straight line
      body_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
    for (int k = 0; k < n; ++k) {
      const auto t0 = std::chrono::steady_clock::now();
      if (!body_end.empty()) {
        const float w = float(k + 1) / float(n);
        for (size_t i = 0; i < body_x.size(); ++i) body_x[i] = k + 1 == n ? body_end[i] : start[i] + w * (body_end[i] - start[i]);
        body.move_to(body_x, h);
        body_still = false;
      } else if (!body_still) {
        body.move_to(body_x, h);  // at rest: its surface velocity is zero from here
        body_still = true;
      }
      body_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      cloth.substep();
    }
    for (double x : cloth.positions()) {
      if (!std::isfinite(x)) fail(ErrorKind::kInternal, "the cloth's positions are no longer finite");
    }
  }
};

// A simulation from rest: the cloth at rest on the body in its rest pose, the body its
// collider, the drive over both.
struct GroundTruthRig::FromRest {
  std::vector<float> rest_body;
  ClothSim cloth;
  MeshCollider body;
  Drive drive;
  explicit FromRest(const GroundTruthRig& rig)
      : rest_body(rig.skin_body(body::Pose::rest(rig.skeleton_))),
        cloth(*rig.prototype_),
        body(rest_body, rig.body_triangles_),
        drive{rig, cloth, body, rest_body} {
    cloth.add_collider(&body);
  }
};

void GroundTruthRig::lead_in(Drive& d, const body::Pose& pose, GroundTruthStats& s, const FrameObserver& observe) const {
  using Clock = std::chrono::steady_clock;
  const body::Pose rest = body::Pose::rest(skeleton_);
  Clock::time_point t0 = Clock::now();
  const int drive = config_.drive_time > 0 ? drive_frames(rest, pose, config_.drive_time) : 0;
  s.drive_frames = drive;
  for (int f = 0; f < drive; ++f) {
    const std::vector<float> end = skin_body(blend(rest, pose, ease(double(f + 1) / drive)));
    s.body_seconds += std::chrono::duration<double>(Clock::now() - t0).count();
    d.frame(end);
    t0 = Clock::now();
    ++s.frames;
    if (observe) observe({f, true, d.cloth.positions(), d.body_x});
  }
  if (drive == 0) d.body.move_to(d.body_x = skin_body(pose), 0);
  s.body_seconds += std::chrono::duration<double>(Clock::now() - t0).count();
  hold(d, config_.max_settle_frames, s, observe);
  s.body_seconds += d.body_seconds;
  s.substep_times = d.cloth.times();
}

void GroundTruthRig::hold(Drive& d, int cap, GroundTruthStats& s, const FrameObserver& observe) const {
  const size_t nv = num_vertices();
  std::vector<double> before;
  for (int f = 0; f < cap; ++f) {
    before.assign(d.cloth.positions().begin(), d.cloth.positions().end());
    d.frame({});
    if (observe) observe({s.frames, false, d.cloth.positions(), d.body_x});
    ++s.frames;
    size_t fast = 0;
    const std::span<const double> x = d.cloth.positions();
    for (size_t v = 0; v < nv; ++v) {
      const double m = std::hypot(x[3 * v] - before[3 * v], x[3 * v + 1] - before[3 * v + 1], x[3 * v + 2] - before[3 * v + 2]);
      fast += m > config_.settle_motion ? 1 : 0;
    }
    s.moving_share = double(fast) / double(nv);
    s.settled = s.moving_share <= config_.settle_share;
    if (s.settled && f + 1 >= config_.min_settle_frames) break;
  }
}

void GroundTruthRig::judge_into(std::span<const double> cloth, const body::Pose& pose, GroundTruthStats& s) const {
  const GroundTruthStats judged = judge(cloth, pose);
  s.body_piercing = judged.body_piercing;
  s.body_self_piercing = judged.body_self_piercing;
  s.self_piercing = judged.self_piercing;
  s.max_penetration = judged.max_penetration;
  s.strain = judged.strain;
}

GroundTruthResult GroundTruthRig::simulate(const body::Pose& pose, const FrameObserver& observe) const {
  const auto t0 = std::chrono::steady_clock::now();
  check_pose(pose);
  GroundTruthResult r;
  r.stats.body_self_piercing = body_self_piercing(pose);
  if (r.stats.body_self_piercing > config_.limits.max_body_self_piercing) {  // no cloth can lie there
    r.stats.simulated = false;
    r.rejected = implausible(r.stats, config_.limits);
    r.stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return r;
  }
  FromRest run(*this);
  ClothSim& cloth = run.cloth;
  Drive& d = run.drive;
  lead_in(d, pose, r.stats, observe);
  const auto t_judge = std::chrono::steady_clock::now();
  judge_into(cloth.positions(), pose, r.stats);
  r.stats.judge_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_judge).count();
  r.positions.assign(cloth.positions().begin(), cloth.positions().end());
  r.rejected = implausible(r.stats, config_.limits);
  r.stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

GroundTruthStats GroundTruthRig::simulate_motion(const body::Animation& clip, const MotionObserver& each, int judge_every) const {
  const auto t0 = std::chrono::steady_clock::now();
  if (clip.frames.empty()) fail(ErrorKind::kInput, "a motion with no frames");
  if (clip.times.size() != clip.frames.size()) fail(ErrorKind::kInput, "a motion whose times and frames differ in number");
  for (const body::Pose& p : clip.frames) check_pose(p);
  for (size_t i = 0; i < clip.times.size(); ++i) {
    if (!std::isfinite(clip.times[i]) || (i > 0 && !(clip.times[i] >= clip.times[i - 1]))) {
      fail(ErrorKind::kInput, "motion frame " + std::to_string(i) + "'s time is not finite and non-decreasing");
    }
  }
  FromRest run(*this);
  ClothSim& cloth = run.cloth;
  Drive& d = run.drive;
  GroundTruthStats lead;
  lead_in(d, clip.frames[0], lead, {});
  const double h = config_.sim.substep();
  const int every = std::max(judge_every, 0);
  for (size_t i = 0; i < clip.frames.size(); ++i) {
    MotionFrame m;
    m.index = i;
    if (i > 0) {
      // The substeps the clip's time gives, more while a body vertex would move more than
      // max_body_step in one: the motion is slowed there, never let through the cloth. The
      // body goes from frame to frame in a straight line, vertex by vertex (as a frame of
      // the drive does), so a substep moves a vertex 1/n of its chord.
      const double dt = clip.times[i] - clip.times[i - 1];
      int n = std::max(1, int(std::lround(dt / h)));
      const std::vector<float> next = skin_body(clip.frames[i]);
      const std::vector<float> start = d.body_x;
      double worst = 0;
      for (size_t v = 0; v < next.size(); v += 3) {
        worst = std::max(worst, double(std::hypot(next[v] - start[v], next[v + 1] - start[v + 1], next[v + 2] - start[v + 2])));
      }
      n = std::max(n, int(std::ceil(worst / config_.max_body_step)));
      m.substeps = n;
      m.slowed = n > std::max(1, int(std::lround(dt / h)));
      run.body.sweep_to(next);
      for (int k = 1; k <= n; ++k) {
        const float w = float(k) / float(n);
        for (size_t c = 0; c < next.size(); ++c) d.body_x[c] = k == n ? next[c] : start[c] + w * (next[c] - start[c]);
        run.body.move_to(d.body_x, h);
        cloth.substep();
      }
      for (double x : cloth.positions()) {
        if (!std::isfinite(x)) fail(ErrorKind::kInternal, "the cloth's positions are no longer finite at motion frame " + std::to_string(i));
      }
    }
    m.judged = every > 0 && i % size_t(every) == 0;
    if (m.judged) judge_into(cloth.positions(), clip.frames[i], m.stats);
    m.cloth = cloth.positions();
    m.body = d.body_x;
    if (each) each(m);
  }
  lead.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return lead;
}

GroundTruthStats GroundTruthRig::judge(std::span<const double> cloth, const body::Pose& pose) const {
  GroundTruthStats s;
  const std::vector<float> bf = skin_body(pose);
  const std::vector<double> bd(bf.begin(), bf.end());
  s.body_piercing = count_piercing_edges(cloth, edges_, bd, body_triangles_, false);
  s.self_piercing = count_piercing_edges(cloth, edges_, cloth, triangles_, true);
  s.body_self_piercing = count_piercing_edges(bd, under_cloth_edges_, bd, body_triangles_, true);
  const MeshCollider body(bf, body_triangles_);
  // Depth inside the body: where the pseudo-normal says inside, confirmed by the winding
  // number (a body folded by skinning can point a pseudo-normal the wrong way).
  for (size_t v = 0; v < cloth.size() / 3; ++v) {
    const Eigen::Vector3d p(cloth[3 * v], cloth[3 * v + 1], cloth[3 * v + 2]);
    const SurfaceContact c = body.query(p, 0.05);
    if (-c.distance > s.max_penetration && body.winding_number(p) > 0.5) s.max_penetration = -c.distance;
  }
  ClothSim at(*prototype_);
  at.set_positions(cloth);
  s.strain = at.strain();
  return s;
}

void run_ground_truth(const GroundTruthRig& rig, std::span<const body::Pose> poses, int threads,
                      const std::function<void(size_t, GroundTruthResult&&)>& done,
                      const std::function<FrameObserver(size_t)>& observe) {
  body::run_pose_batch<GroundTruthResult>(
      poses.size(), threads, true, [&](size_t i) { return rig.simulate(poses[i], observe ? observe(i) : FrameObserver{}); },
      [&](size_t i, GroundTruthResult&& r) {
        if (done) done(i, std::move(r));
      });
}

}  // namespace kdsm::sim
