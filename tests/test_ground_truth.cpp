// The simulated ground truth (src/sim/ground_truth.h, issue 18): the piercing counts against
// cases worked by hand and against brute force, the decimated collision body against the
// body it stands for, and the rig on a coarse sample shirt — the rest pose settles with
// nothing piercing, a fast arm swing leaves no vertex inside the body, the bytes do not
// depend on the thread count, and the limits reject what they name.
#include <gtest/gtest.h>
#include <omp.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstring>
#include <map>
#include <random>

#include "base/error.h"
#include "body/skeleton.h"
#include "dataset/pose_sampler.h"
#include "embed/methods.h"
#include "sample/mannequin.h"
#include "sample/tshirt.h"
#include "sim/colliders.h"
#include "sim/collision_body.h"
#include "sim/delta_mush.h"
#include "sim/ground_truth.h"
#include "sim/piercing.h"
#include "tests/kdsm_fixture.h"

namespace kdsm {
namespace {

TEST(Piercing, SegmentsAgainstATriangleByHand) {
  const double a[3] = {0, 0, 0}, b[3] = {1, 0, 0}, c[3] = {0, 1, 0};
  auto pierces = [&](std::array<double, 3> p, std::array<double, 3> q) {
    return sim::segment_pierces_triangle(p.data(), q.data(), a, b, c);
  };
  EXPECT_TRUE(pierces({0.2, 0.2, -1}, {0.2, 0.2, 1}));       // straight through the interior
  EXPECT_TRUE(pierces({0.9, -0.5, 1}, {-0.5, 0.9, -1}));     // slanted, crossing at (0.2, 0.2)
  EXPECT_FALSE(pierces({0.6, 0.6, -1}, {0.6, 0.6, 1}));      // beside it: x + y > 1
  EXPECT_FALSE(pierces({0.2, 0.2, 0.5}, {0.2, 0.2, 1}));     // both ends above the plane
  EXPECT_FALSE(pierces({0.2, 0.2, -1}, {0.2, 0.2, 0}));      // ends on the plane: touching
  EXPECT_FALSE(pierces({0.1, 0.1, 0}, {0.3, 0.2, 0}));       // in the plane: coplanar
  EXPECT_FALSE(pierces({0.5, 0, -1}, {0.5, 0, 1}));          // through an edge: not strictly inside
}

// A flat square sheet in z = 0 (n×n cells over [0, 1]²) and a vertical strip in the plane
// x = x0 crossing it: every vertical and diagonal edge of the strip crosses the sheet inside
// one of its triangles (the strip's y values avoid the sheet's grid lines and diagonals).
struct TwoSheets {
  std::vector<double> sheet, strip;
  std::vector<uint32_t> sheet_tris, strip_tris;
};

TwoSheets crossing_sheets(int n, int m) {
  TwoSheets s;
  for (int j = 0; j <= n; ++j) {
    for (int i = 0; i <= n; ++i) s.sheet.insert(s.sheet.end(), {double(i) / n, double(j) / n, 0});
  }
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const uint32_t v = uint32_t(j * (n + 1) + i);
      s.sheet_tris.insert(s.sheet_tris.end(), {v, v + 1, v + uint32_t(n) + 2, v, v + uint32_t(n) + 2, v + uint32_t(n) + 1});
    }
  }
  const double x0 = 0.53 / n + 0.5;  // not on a grid line
  for (int i = 0; i <= m; ++i) {
    const double y = 0.1 + 0.8 * (i + 0.37) / (m + 1);
    s.strip.insert(s.strip.end(), {x0, y, -0.5});
    s.strip.insert(s.strip.end(), {x0, y, 0.5});
  }
  for (uint32_t i = 0; i < uint32_t(m); ++i) {
    const uint32_t lo = 2 * i, hi = 2 * i + 1;
    s.strip_tris.insert(s.strip_tris.end(), {lo, lo + 2, hi, hi, lo + 2, hi + 2});
  }
  return s;
}

TEST(Piercing, CountsTheStripEdgesThatCrossASheet) {
  for (auto [n, m] : {std::pair{4, 3}, std::pair{16, 11}, std::pair{40, 25}}) {
    const TwoSheets s = crossing_sheets(n, m);
    const std::vector<uint32_t> strip_edges = sim::mesh_edges(s.strip_tris);
    // m + 1 vertical edges and m diagonals cross z = 0; the 2m edges along z = ±0.5 do not.
    ASSERT_EQ(strip_edges.size() / 2, size_t(4 * m + 1));
    EXPECT_EQ(sim::count_piercing_edges(s.strip, strip_edges, s.sheet, s.sheet_tris, false), uint32_t(2 * m + 1))
        << n << "×" << m;
    // A flat sheet does not pierce itself, nor does the strip.
    const std::vector<uint32_t> sheet_edges = sim::mesh_edges(s.sheet_tris);
    EXPECT_EQ(sim::count_piercing_edges(s.sheet, sheet_edges, s.sheet, s.sheet_tris, true), 0u);
    EXPECT_EQ(sim::count_piercing_edges(s.strip, strip_edges, s.strip, s.strip_tris, true), 0u);
  }
}

TEST(Piercing, TheGridCountsWhatBruteForceCounts) {
  std::mt19937 rng(1801);
  std::uniform_real_distribution<double> u(0, 1), small(-0.08, 0.08);
  for (int trial = 0; trial < 6; ++trial) {
    // A soup of small random triangles; its edges counted against a second soup.
    std::vector<double> a, b;
    std::vector<uint32_t> ta, tb;
    for (auto* soup : {&a, &b}) {
      std::vector<uint32_t>& t = soup == &a ? ta : tb;
      for (int f = 0; f < 400; ++f) {
        const double cx = u(rng), cy = u(rng), cz = u(rng);
        for (int k = 0; k < 3; ++k) soup->insert(soup->end(), {cx + small(rng), cy + small(rng), cz + small(rng)});
        t.insert(t.end(), {uint32_t(3 * f), uint32_t(3 * f + 1), uint32_t(3 * f + 2)});
      }
    }
    const std::vector<uint32_t> edges = sim::mesh_edges(ta);
    uint32_t brute = 0, brute_self = 0;
    for (size_t e = 0; e < edges.size(); e += 2) {
      const double* p = &a[3 * edges[e]];
      const double* q = &a[3 * edges[e + 1]];
      bool hit = false, hit_self = false;
      for (size_t f = 0; f < tb.size(); f += 3) {
        hit = hit || sim::segment_pierces_triangle(p, q, &b[3 * tb[f]], &b[3 * tb[f + 1]], &b[3 * tb[f + 2]]);
      }
      for (size_t f = 0; f < ta.size(); f += 3) {
        const bool shares = ta[f] == edges[e] || ta[f + 1] == edges[e] || ta[f + 2] == edges[e] ||
                            ta[f] == edges[e + 1] || ta[f + 1] == edges[e + 1] || ta[f + 2] == edges[e + 1];
        hit_self = hit_self || (!shares && sim::segment_pierces_triangle(p, q, &a[3 * ta[f]], &a[3 * ta[f + 1]], &a[3 * ta[f + 2]]));
      }
      brute += hit;
      brute_self += hit_self;
    }
    ASSERT_GT(brute, 0u) << "the soups must cross somewhere for the test to mean anything";
    EXPECT_EQ(sim::count_piercing_edges(a, edges, b, tb, false), brute) << "trial " << trial;
    EXPECT_EQ(sim::count_piercing_edges(a, edges, a, ta, true), brute_self) << "trial " << trial;
  }
}

const body::Body& mannequin() {
  static const body::Body b = sample::make_mannequin();
  return b;
}

// The sample shirt at a coarse spacing (~1.3k vertices) on a coarser collision body, with
// a shorter drive and settle cap than the defaults, so a pose costs a few seconds.
struct Coarse {
  sample::Tshirt shirt;
  sim::CollisionBody proxy;
  sim::GroundTruthConfig config;
  std::unique_ptr<sim::GroundTruthRig> rig;
  double shirt_offset = 0;
};

const Coarse& coarse_rig() {
  static const Coarse c = [] {
    Coarse x;
    sample::TshirtConfig tc;
    tc.spacing = 0.035;
    x.shirt_offset = tc.offset;
    x.shirt = sample::make_tshirt(tc, mannequin());
    x.config.collision.triangles = 8000;
    // At a third of the default budget an aspect limit of 5 costs accuracy (body vertices up
    // to 4.5 mm off the decimated surface); 8 keeps it within 2 mm.
    x.config.collision.max_aspect = 8;
    x.config.drive_time = 0.2;
    x.config.max_settle_frames = 60;  // the eased shirt at rest settles in ~46
    x.proxy = sim::make_collision_body(mannequin(), x.config.collision);
    x.rig = std::make_unique<sim::GroundTruthRig>(mannequin(), x.shirt.vertices, x.shirt.triangles, x.config, &x.proxy);
    return x;
  }();
  return c;
}

TEST(CollisionBody, KeepsBodyVerticesAndStaysWithinItsErrorOfTheBody) {
  const body::Body& body = mannequin();
  const sim::CollisionBodyConfig& config = coarse_rig().config.collision;
  const sim::CollisionBody& cb = coarse_rig().proxy;
  const size_t nb = body.mesh.vertices.size() / 3;
  EXPECT_LE(cb.triangles.size() / 3, size_t(config.triangles * 1.05));
  EXPECT_LT(cb.triangles.size() / 3, body.mesh.triangles.size() / 3 / 4) << "hardly decimated";
  std::vector<float> x;
  for (uint32_t v : cb.vertices) {
    ASSERT_LT(v, nb);
    x.insert(x.end(), {body.mesh.vertices[3 * v], body.mesh.vertices[3 * v + 1], body.mesh.vertices[3 * v + 2]});
  }
  for (uint32_t t : cb.triangles) ASSERT_LT(t, cb.vertices.size());
  // Every edge of the decimated surface is in two triangles where the body's is.
  auto open_edges = [](std::span<const uint32_t> tris, std::span<const uint32_t> map) {
    std::map<std::pair<uint32_t, uint32_t>, int> count;
    for (size_t f = 0; f < tris.size(); f += 3) {
      for (int e = 0; e < 3; ++e) {
        uint32_t p = tris[f + size_t(e)], q = tris[f + size_t(e + 1) % 3];
        if (!map.empty()) p = map[p], q = map[q];
        ++count[std::minmax(p, q)];
      }
    }
    size_t open = 0;
    for (const auto& [e, c] : count) open += c != 2;
    return open;
  };
  EXPECT_EQ(open_edges(cb.triangles, {}), open_edges(body.mesh.triangles, {}));
  // Every 20th body vertex lies within 2 × max_error of the decimated surface (the quadric
  // bounds the distance to the planes of the original faces, a little less than this).
  const sim::MeshCollider proxy(x, cb.triangles);
  double worst = 0;
  for (size_t v = 0; v < nb; v += 20) {
    const Eigen::Vector3d p(body.mesh.vertices[3 * v], body.mesh.vertices[3 * v + 1], body.mesh.vertices[3 * v + 2]);
    worst = std::max(worst, std::abs(proxy.query(p, 0.05).distance));
  }
  EXPECT_LT(worst, 2 * config.max_error);
}

TEST(CollisionBody, TheDefaultBodyHasNoSlivers) {
  // Without the aspect limit the quadric decimater leaves slivers along the limbs and
  // across the shoulders and hips (edges up to 28 cm on the mannequin); they fold flat at
  // the joints under skinning. With it, no edge is longer than 8 cm, and the surface stays
  // within its error of the body.
  const body::Body& body = mannequin();
  const sim::CollisionBodyConfig config;
  EXPECT_GT(config.max_aspect, 0);
  auto longest = [&](const sim::CollisionBody& cb) {
    double l = 0;
    for (size_t f = 0; f < cb.triangles.size(); f += 3) {
      for (int k = 0; k < 3; ++k) {
        const uint32_t a = cb.vertices[cb.triangles[f + size_t(k)]], b = cb.vertices[cb.triangles[f + size_t(k + 1) % 3]];
        const float* p = &body.mesh.vertices[3 * a];
        const float* q = &body.mesh.vertices[3 * b];
        l = std::max(l, double(std::hypot(p[0] - q[0], p[1] - q[1], p[2] - q[2])));
      }
    }
    return l;
  };
  const sim::CollisionBody cb = sim::make_collision_body(body, config);
  sim::CollisionBodyConfig any = config;
  any.max_aspect = 0;
  const double with = longest(cb), without = longest(sim::make_collision_body(body, any));
  std::printf("the longest collision-body edge: %.0f mm, %.0f mm without the aspect limit\n", 1e3 * with, 1e3 * without);
  EXPECT_LT(with, 0.08);
  EXPECT_GT(without, 2 * with) << "the limit must be what removes the slivers";
  std::vector<float> x;
  for (uint32_t v : cb.vertices) x.insert(x.end(), {body.mesh.vertices[3 * v], body.mesh.vertices[3 * v + 1], body.mesh.vertices[3 * v + 2]});
  const sim::MeshCollider proxy(x, cb.triangles);
  double worst = 0;
  for (size_t v = 0; v < body.mesh.vertices.size() / 3; v += 20) {
    const Eigen::Vector3d p(body.mesh.vertices[3 * v], body.mesh.vertices[3 * v + 1], body.mesh.vertices[3 * v + 2]);
    worst = std::max(worst, std::abs(proxy.query(p, 0.05).distance));
  }
  EXPECT_LT(worst, 2 * config.max_error);
}

// The coarse rig's collision body at rest (#B×3), as linear blend skinning gives it.
std::vector<float> rest_collision_body() {
  const Coarse& c = coarse_rig();
  std::vector<float> x;
  for (uint32_t v : c.proxy.vertices) {
    for (int k = 0; k < 3; ++k) x.push_back(mannequin().mesh.vertices[3 * v + size_t(k)]);
  }
  return x;
}

double largest_gap(std::span<const float> a, std::span<const float> b) {
  double worst = 0;
  for (size_t i = 0; i < a.size(); i += 3) {
    worst = std::max(worst, double(std::hypot(a[i] - b[i], a[i + 1] - b[i + 1], a[i + 2] - b[i + 2])));
  }
  return worst;
}

TEST(DeltaMush, KeepsTheRestAndARigidMotionExactly) {
  const std::vector<float> rest = rest_collision_body();
  const sim::DeltaMush mush(rest, coarse_rig().proxy.triangles, 8);
  std::vector<float> x = rest;
  mush.apply(x);
  EXPECT_LT(largest_gap(x, rest), 1e-6);
  // Turned 70° about a tilted axis and moved: smoothing commutes with a rigid motion and
  // every ring's best rotation is the motion's, so the detail comes back turned with it.
  const Eigen::Affine3d m = Eigen::Translation3d(0.3, -0.2, 0.5) * Eigen::AngleAxisd(1.22, Eigen::Vector3d(1, 2, 0.5).normalized());
  std::vector<float> moved(rest.size());
  for (size_t i = 0; i < rest.size(); i += 3) {
    const Eigen::Vector3d p = m * Eigen::Vector3d(rest[i], rest[i + 1], rest[i + 2]);
    for (int k = 0; k < 3; ++k) moved[i + size_t(k)] = float(p[k]);
  }
  x = moved;
  mush.apply(x);
  EXPECT_LT(largest_gap(x, moved), 1e-5);
  const sim::DeltaMush none(rest, coarse_rig().proxy.triangles, 0);
  x = moved;
  none.apply(x);
  EXPECT_EQ(largest_gap(x, moved), 0.0);
}

TEST(DeltaMush, SmoothsAPleatAndLeavesTheBodyFarFromItAlone) {
  // A pleat: the body's vertices within 4 cm of a point on the chest pushed ±3 mm, vertex
  // by vertex (a fold finer than the mesh). The mush must take most of it out and leave
  // every vertex 20 cm away where it was, to 1 % of the pleat (smoothing reaches a ring of
  // neighbours a pass: 8 rings of this coarse body's ~2 cm edges).
  const std::vector<float> rest = rest_collision_body();
  const sim::DeltaMush mush(rest, coarse_rig().proxy.triangles, 8);
  const sim::MeshCollider body(rest, coarse_rig().proxy.triangles);
  Eigen::Vector3d centre(0, 1.25, 0.5);
  centre = centre - body.query(centre, 1.0).distance * body.query(centre, 1.0).normal;  // onto the chest
  std::vector<float> pleated = rest;
  double before = 0, after = 0;
  int inside = 0;
  for (size_t i = 0; i < rest.size(); i += 3) {
    const Eigen::Vector3d p(rest[i], rest[i + 1], rest[i + 2]);
    if ((p - centre).norm() < 0.04) pleated[i + 2] += (i / 3) % 2 ? 0.003f : -0.003f;
  }
  std::vector<float> x = pleated;
  mush.apply(x);
  double far = 0;
  for (size_t i = 0; i < rest.size(); i += 3) {
    const Eigen::Vector3d p(rest[i], rest[i + 1], rest[i + 2]);
    const double e_in = std::abs(pleated[i + 2] - rest[i + 2]);
    const double e_out = std::hypot(x[i] - rest[i], x[i + 1] - rest[i + 1], x[i + 2] - rest[i + 2]);
    if ((p - centre).norm() < 0.04) {
      before += e_in * e_in, after += e_out * e_out;
      ++inside;
    }
    if ((p - centre).norm() > 0.2) far = std::max(far, e_out);
  }
  ASSERT_GT(inside, 5) << "the pleat must cover several vertices";
  std::printf("pleat over %d vertices: rms %.2f mm → %.2f mm\n", inside, 1e3 * std::sqrt(before / inside), 1e3 * std::sqrt(after / inside));
  EXPECT_LT(after, 0.25 * before) << "the pleat's rms must fall by half at least";
  EXPECT_LT(far, 0.01 * 0.003);
}

body::Pose arm_pose(double left_degrees, double right_degrees) {
  const body::Skeleton& s = mannequin().skeleton;
  body::Pose p = body::Pose::rest(s);
  for (size_t j = 0; j < s.size(); ++j) {
    const double deg = s.names[j] == "LeftArm" ? left_degrees : s.names[j] == "RightArm" ? right_degrees : 0;
    p.local_rotations[j] = Eigen::Quaterniond(Eigen::AngleAxisd(deg * M_PI / 180, Eigen::Vector3d::UnitZ()));
  }
  return p;
}

TEST(GroundTruth, TheRestPoseSettlesAtOnceWithNothingPiercing) {
  const sim::GroundTruthRig& rig = *coarse_rig().rig;
  const sim::GroundTruthResult r = rig.simulate(body::Pose::rest(mannequin().skeleton));
  EXPECT_TRUE(r.stats.settled);
  const Coarse& c = coarse_rig();
  EXPECT_EQ(r.stats.drive_frames, int(std::ceil(c.config.drive_time * c.config.sim.frame_rate)))
      << "the body does not move: the drive is not stretched";
  EXPECT_LT(r.stats.frames, r.stats.drive_frames + c.config.max_settle_frames);
  EXPECT_EQ(r.stats.body_piercing, 0u);
  EXPECT_EQ(r.stats.self_piercing, 0u);
  EXPECT_LT(r.stats.max_penetration, 1e-3);
  EXPECT_EQ(r.rejected, "");
  ASSERT_EQ(r.positions.size(), rig.rest_cloth().size());
  // It falls onto the shoulders: the cloth over them (its top 5 cm inside the shoulder
  // joints), 2 cm off the body at rest, ends resting on them — its nearest vertex at the
  // contact distance — having come down by at least a centimetre.
  const body::Skeleton& sk = mannequin().skeleton;
  const double shoulder_x = std::abs(body::global_transforms(sk, body::Pose::rest(sk))[size_t(sk.find("LeftArm"))].translation().x());
  double top = -1e9;
  for (size_t v = 0; v < r.positions.size(); v += 3) {
    if (std::abs(rig.rest_cloth()[v]) < shoulder_x) top = std::max(top, double(rig.rest_cloth()[v + 1]));
  }
  const sim::MeshCollider body(rig.skin_body(body::Pose::rest(sk)), rig.body_triangles());
  double nearest = 1e9, rest_nearest = 1e9, drop = 0;
  for (size_t v = 0; v < r.positions.size(); v += 3) {
    if (!(std::abs(rig.rest_cloth()[v]) < shoulder_x && rig.rest_cloth()[v + 1] > top - 0.05)) continue;
    const Eigen::Vector3d p(r.positions[v], r.positions[v + 1], r.positions[v + 2]);
    const Eigen::Vector3d p0(rig.rest_cloth()[v], rig.rest_cloth()[v + 1], rig.rest_cloth()[v + 2]);
    nearest = std::min(nearest, body.query(p, 0.1).distance);
    rest_nearest = std::min(rest_nearest, body.query(p0, 0.1).distance);
    drop = std::max(drop, p0.y() - p.y());
  }
  const Coarse& cr = coarse_rig();
  std::printf("rest pose: the shoulders' cloth %.1f mm off the body at rest, %.1f mm settled, down %.1f mm\n",
              1e3 * rest_nearest, 1e3 * nearest, 1e3 * drop);
  EXPECT_GT(rest_nearest, 0.5 * cr.shirt_offset);
  EXPECT_LT(nearest, cr.config.sim.contact_thickness + 1e-3);
  EXPECT_GT(nearest, 0.5 * cr.config.sim.contact_thickness);
  EXPECT_GT(drop, 0.01);
}

TEST(GroundTruth, AFastArmSwingLeavesNoVertexInsideTheBody) {
  // Both arms from the T-pose down by 70° in 0.05 s: the wrists would cover ~70 cm in 3
  // frames, 15 cm a substep at the eased drive's fastest. The drive is stretched until no body vertex moves more than max_body_step in a
  // substep, so the contact pushes the sleeves along instead of being overtaken.
  const Coarse& c = coarse_rig();
  sim::GroundTruthConfig config = c.config;
  config.drive_time = 0.05;
  const sim::GroundTruthRig rig(mannequin(), c.shirt.vertices, c.shirt.triangles, config, &c.proxy);
  const body::Pose pose = arm_pose(-70, 70);
  const sim::GroundTruthResult r = rig.simulate(pose);
  const int unstretched = int(std::ceil(config.drive_time * config.sim.frame_rate));
  EXPECT_GT(r.stats.drive_frames, 2 * unstretched);
  // Bound check: the body's largest move per substep over the drive actually taken.
  const std::vector<float> rest = rig.skin_body(body::Pose::rest(mannequin().skeleton));
  const std::vector<float> end = rig.skin_body(pose);
  double travel = 0;
  for (size_t v = 0; v < rest.size(); v += 3) {
    travel = std::max(travel, double(std::hypot(end[v] - rest[v], end[v + 1] - rest[v + 1], end[v + 2] - rest[v + 2])));
  }
  // The eased drive's fastest frame moves 1.5× the mean; at least that must fit the bound.
  EXPECT_LE(travel / (r.stats.drive_frames * config.sim.substeps), config.max_body_step);
  EXPECT_LT(r.stats.max_penetration, 2e-3) << "a vertex was left inside the body";
  // It ends as plausible as the same pose reached at the default pace (0.2 s here): a
  // sleeve overtaken by its arm would leave many more edges through the body.
  const sim::GroundTruthResult slow = c.rig->simulate(pose);
  EXPECT_GT(slow.stats.drive_frames, 0);
  std::printf("fast swing: %d drive frames, %u edges through the body, %.2f mm deep; slow: %d, %u, %.2f mm\n",
              r.stats.drive_frames, r.stats.body_piercing, 1e3 * r.stats.max_penetration, slow.stats.drive_frames,
              slow.stats.body_piercing, 1e3 * slow.stats.max_penetration);
  EXPECT_LE(r.stats.body_piercing, slow.stats.body_piercing + slow.stats.body_piercing / 4 + 2);
  EXPECT_LT(r.stats.strain.max, 1.0);
}

TEST(GroundTruth, APoseWithTheArmsInTheTorsoIsRejectedUnsimulated) {
  const Coarse& c = coarse_rig();
  sim::GroundTruthConfig config = c.config;
  EXPECT_EQ(config.limits.max_body_self_piercing, UINT32_MAX) << "no limit by default";
  const uint32_t limit = config.limits.max_body_self_piercing = 20;
  const sim::GroundTruthRig rig(mannequin(), c.shirt.vertices, c.shirt.triangles, config, &c.proxy);
  const body::Skeleton& sk = mannequin().skeleton;
  // The body under the cloth: some of the body's edges, not all (not the legs, the head).
  const size_t all_edges = sim::mesh_edges(rig.body_triangles()).size() / 2;
  EXPECT_GT(rig.under_cloth_edges().size() / 2, all_edges / 10);
  EXPECT_LT(rig.under_cloth_edges().size() / 2, all_edges * 3 / 4);
  EXPECT_EQ(rig.body_self_piercing(body::Pose::rest(sk)), 0u);
  // Arms 20° off the sides: apart from the torso. Arms 10° past the sides: inside it.
  const uint32_t apart = rig.body_self_piercing(arm_pose(-70, 70)), inside = rig.body_self_piercing(arm_pose(-100, 100));
  // The elbow bent shut folds the forearm into the upper arm, beyond the sleeve: edges
  // through the body, few of them under the cloth.
  body::Pose elbows = body::Pose::rest(sk);
  for (const char* j : {"LeftForeArm", "RightForeArm"}) {
    elbows.local_rotations[size_t(sk.find(j))] = Eigen::Quaterniond(Eigen::AngleAxisd(150 * M_PI / 180, Eigen::Vector3d::UnitY()));
  }
  const std::vector<float> bent = rig.skin_body(elbows);
  const std::vector<double> bd(bent.begin(), bent.end());
  const uint32_t elbow_all = sim::count_piercing_edges(bd, sim::mesh_edges(rig.body_triangles()), bd, rig.body_triangles(), true);
  const uint32_t elbow_under = rig.body_self_piercing(elbows);
  std::printf("body edges through the body under the cloth: arms apart %u, in the torso %u; elbows shut %u (%u in all)\n",
              apart, inside, elbow_under, elbow_all);
  EXPECT_LE(apart, limit);
  EXPECT_GT(inside, 2 * limit);
  EXPECT_GT(elbow_all, 2 * limit);
  EXPECT_LT(elbow_under, elbow_all / 2);

  const sim::GroundTruthResult r = rig.simulate(arm_pose(-100, 100));
  EXPECT_FALSE(r.stats.simulated);
  EXPECT_EQ(r.stats.frames, 0);
  EXPECT_TRUE(r.positions.empty());
  EXPECT_EQ(r.stats.body_self_piercing, inside);
  EXPECT_NE(r.rejected.find("the body intersects itself under the cloth: " + std::to_string(inside)), std::string::npos) << r.rejected;
  EXPECT_NE(r.rejected.find("not simulated"), std::string::npos) << r.rejected;
  EXPECT_LT(r.stats.seconds, 1.0) << "rejected on the body alone, it costs a skinning and a count";
}

TEST(GroundTruth, SameBytesForAnyThreadCount) {
  const sim::GroundTruthRig& rig = *coarse_rig().rig;
  const std::vector<body::Pose> poses = {arm_pose(-40, 30), arm_pose(20, -50)};
  std::vector<std::vector<float>> result[2];
  for (int threads : {1, 2}) {
    result[threads - 1].resize(poses.size());
    sim::run_ground_truth(rig, poses, threads, [&](size_t i, sim::GroundTruthResult&& r) {
      ASSERT_EQ(r.error, "");
      result[threads - 1][i] = std::move(r.positions);
    });
  }
  // Fewer poses than threads: one pose at a time, the team inside it.
  std::vector<float> inner;
  sim::run_ground_truth(rig, std::span(poses).first(1), 2,
                        [&](size_t, sim::GroundTruthResult&& r) { inner = std::move(r.positions); });
  for (size_t i = 0; i < poses.size(); ++i) {
    ASSERT_EQ(result[0][i].size(), rig.rest_cloth().size());
    ASSERT_EQ(result[1][i].size(), result[0][i].size());
    EXPECT_EQ(std::memcmp(result[0][i].data(), result[1][i].data(), result[0][i].size() * sizeof(float)), 0) << i;
  }
  ASSERT_EQ(inner.size(), result[0][0].size());
  EXPECT_EQ(std::memcmp(inner.data(), result[0][0].data(), inner.size() * sizeof(float)), 0);
}

// The bar on the sample: the first 20 poses `kdsm generate` samples (seed 1) on the
// mannequin in the default eased shirt, every ground-truth setting at its default. In at
// least 19, no cloth edge pierces the cloth and at most 5 pierce the body; in every one the
// triangles' |strain| p99 is within the fabric's strain limit (10 %) and the cloth settles.
// Label slow (~3 min on two cores): the coarse rig's tests above take the same code under
// the sanitizers.
TEST(SampleGroundTruth, TwentySampledPosesHangCleanly) {
  const body::Body& body = mannequin();
  const sample::Tshirt shirt = sample::make_tshirt_cached({}, body, sample::shirt_cache_dir());
  const sim::GroundTruthConfig config;
  const sim::GroundTruthRig rig(body, shirt.vertices, shirt.triangles, config);
  dataset::PoseSampler sampler(body.skeleton, 1);
  std::vector<body::Pose> poses;
  for (int i = 0; i < 20; ++i) poses.push_back(sampler.next().pose);
  std::vector<sim::GroundTruthResult> results(poses.size());
  sim::run_ground_truth(rig, poses, 2, [&](size_t i, sim::GroundTruthResult&& r) { results[i] = std::move(r); });
  int clean = 0, over_limit = 0;
  const double limit = config.sim.fabric.strain_limit;
  for (size_t i = 0; i < results.size(); ++i) {
    const sim::GroundTruthResult& r = results[i];
    ASSERT_EQ(r.error, "") << "pose " << i;
    const sim::GroundTruthStats& s = r.stats;
    std::printf("pose %2zu: self-piercing %u, body-piercing %u, %s after %d frames, strain p99 %.3f (max %.3f, min %.3f)%s%s\n", i,
                s.self_piercing, s.body_piercing, s.settled ? "settled" : "NOT settled", s.frames, s.strain.p99_abs, s.strain.max,
                s.strain.min, r.rejected.empty() ? "" : ", rejected: ", r.rejected.c_str());
    clean += s.self_piercing == 0 && s.body_piercing <= 5;
    EXPECT_TRUE(s.settled) << "pose " << i;
    EXPECT_LE(s.strain.p99_abs, limit) << "pose " << i;
    over_limit += s.strain.p99_abs > limit;
  }
  std::printf("strain p99 over the fabric's limit (%.2f) in %d of %zu poses\n", limit, over_limit, results.size());
  EXPECT_GE(clean, 19) << "poses with no self-piercing edge and at most 5 body-piercing edges";
  // Issue 20, item 2, on this simulated ground truth: the hybrid's worst vertex is no worse
  // than Method 2's (Hybrid.TheWorstVertexIsNoWorseThanMethod2s shows the defect unguarded).
  const build::Kdsm& k = test::mannequin_kdsm_model();
  kernels::Kernels cpu = kernels::make_kernels({kernels::Backend::kCpu});
  embed::MethodsRunner runner(k, shirt.vertices, shirt.triangles, cpu, 1);
  for (size_t i = 0; i < results.size(); ++i) runner.run(poses[i], results[i].positions, i);
  const embed::Table1& t = runner.table();
  std::printf("Table 1 on these poses: worst vertex Method 2 %.3g cm, Hybrid %.3g cm (%s); %zu vertex·poses guarded\n",
              1e2 * t.method2.max_error, 1e2 * t.hybrid.max_error, embed::state_name(t.worst_error_state), t.guarded);
  EXPECT_LE(t.hybrid.max_error, t.method2.max_error);
}

// A clip played continuously (kdsm simulate): its first frame is the pose simulate() gives
// (the same lead-in, bit for bit), a still frame takes the clip's time in substeps, and a
// frame in which the arms swing 70° is slowed until the body keeps the substep bound, with
// no vertex left inside the body.
TEST(GroundTruth, AMotionStartsAsThePoseDoesAndIsSlowedWhereTheBodyIsFast) {
  const Coarse& c = coarse_rig();
  const sim::GroundTruthRig& rig = *c.rig;
  const body::Pose p = arm_pose(-40, 30), q = arm_pose(30, -40);
  body::Animation clip;
  clip.frames = {p, p, q};
  clip.times = {0, 1.0 / 120, 2.0 / 120};
  std::vector<sim::MotionFrame> frames;
  std::vector<std::vector<double>> cloth;
  rig.simulate_motion(clip, [&](const sim::MotionFrame& f) {
    frames.push_back(f);
    cloth.emplace_back(f.cloth.begin(), f.cloth.end());
  });
  ASSERT_EQ(frames.size(), 3u);
  const sim::GroundTruthResult alone = rig.simulate(p);
  ASSERT_EQ(cloth[0].size(), alone.positions.size());
  size_t differ = 0;
  for (size_t i = 0; i < cloth[0].size(); ++i) differ += float(cloth[0][i]) != alone.positions[i];
  EXPECT_EQ(differ, 0u) << "the lead-in is simulate()'s";
  EXPECT_EQ(frames[0].substeps, 0);
  EXPECT_EQ(frames[0].stats.body_piercing, alone.stats.body_piercing);
  const double h = c.config.sim.substep();
  EXPECT_EQ(frames[1].substeps, int(std::lround(1.0 / 120 / h)));
  EXPECT_FALSE(frames[1].slowed);
  // The swing: at least its largest chord over the bound in substeps.
  const std::vector<float> a = rig.skin_body(p), b = rig.skin_body(q);
  double chord = 0;
  for (size_t v = 0; v < a.size(); v += 3) chord = std::max(chord, double(std::hypot(b[v] - a[v], b[v + 1] - a[v + 1], b[v + 2] - a[v + 2])));
  EXPECT_GT(chord, 0.3);
  EXPECT_TRUE(frames[2].slowed);
  EXPECT_GE(frames[2].substeps * c.config.max_body_step, chord);
  // No vertex is carried deeper into the body than where the pose alone leaves the cloth
  // (the sleeve's underside pinched at the armpit), by more than a millimetre: an arm that
  // overtook its sleeve would leave it centimetres inside.
  for (const sim::MotionFrame& f : frames) {
    EXPECT_TRUE(f.judged);
    std::printf("motion frame %zu: %d substeps%s, %u edges through the body, %.2f mm deep\n", f.index, f.substeps,
                f.slowed ? " (slowed)" : "", f.stats.body_piercing, 1e3 * f.stats.max_penetration);
    EXPECT_LT(f.stats.max_penetration, alone.stats.max_penetration + 1e-3) << "frame " << f.index;
  }
  // The body handed out is the body in the frame's pose.
  ASSERT_EQ(frames[2].body.size(), b.size());
  // Bad clips.
  EXPECT_THROW(rig.simulate_motion({}, {}), Error);
  body::Animation backwards = clip;
  backwards.times = {0, 0.1, 0.05};
  EXPECT_THROW(rig.simulate_motion(backwards, {}), Error);
  body::Animation mismatched = clip;
  mismatched.times.pop_back();
  EXPECT_THROW(rig.simulate_motion(mismatched, {}), Error);
}

TEST(GroundTruth, TheLimitsRejectWhatTheyName) {
  sim::GroundTruthStats s;
  s.settled = true;
  s.frames = 40;
  s.strain.max = 0.2;
  const sim::PlausibilityLimits l;
  EXPECT_EQ(sim::implausible(s, l), "");
  s.body_piercing = 35;
  s.self_piercing = 300;
  EXPECT_EQ(sim::implausible(s, l), "") << "the limits are inclusive";
  s.body_self_piercing = 1000;
  EXPECT_EQ(sim::implausible(s, l), "") << "no limit on the body's own crossings by default";
  sim::PlausibilityLimits body_limit = l;
  body_limit.max_body_self_piercing = 20;
  s.body_self_piercing = 20;
  EXPECT_EQ(sim::implausible(s, body_limit), "") << "the limits are inclusive";
  s.body_self_piercing = 21;
  EXPECT_NE(sim::implausible(s, body_limit).find("the body intersects itself under the cloth: 21 body edges (limit 20)"), std::string::npos);
  EXPECT_EQ(sim::implausible(s, body_limit).find("not simulated"), std::string::npos) << "it was simulated";
  s.simulated = false;
  s.settled = false;
  sim::PlausibilityLimits settled_only = body_limit;
  settled_only.require_settled = true;
  EXPECT_NE(sim::implausible(s, settled_only).find("; not simulated"), std::string::npos);
  EXPECT_EQ(sim::implausible(s, settled_only).find("not settled"), std::string::npos) << "not simulated, not unsettled";
  s.simulated = true;
  s.settled = true;
  s.body_self_piercing = 0;
  s.body_piercing = 36;
  EXPECT_NE(sim::implausible(s, l).find("36 cloth edges pierce the body (limit 35)"), std::string::npos);
  s.self_piercing = 301;
  s.strain.max = 1.5;
  const std::string why = sim::implausible(s, l);
  EXPECT_NE(why.find("301 cloth edges pierce the cloth (limit 300)"), std::string::npos) << why;
  EXPECT_NE(why.find("stretched by 1.5"), std::string::npos) << why;
  s = {};
  s.strain.max = NAN;
  EXPECT_NE(sim::implausible(s, l), "") << "a NaN strain is not plausible";
  s.strain.max = 0;
  EXPECT_EQ(sim::implausible(s, l), "");
  sim::PlausibilityLimits settle = l;
  settle.require_settled = true;
  EXPECT_NE(sim::implausible(s, settle).find("not settled"), std::string::npos);
}

TEST(GroundTruth, RejectsBadPosesAndSettings) {
  const sim::GroundTruthRig& rig = *coarse_rig().rig;
  body::Pose short_pose = body::Pose::rest(mannequin().skeleton);
  short_pose.local_rotations.pop_back();
  EXPECT_THROW(rig.simulate(short_pose), Error);
  body::Pose nan_pose = body::Pose::rest(mannequin().skeleton);
  nan_pose.root_translation.x() = NAN;
  EXPECT_THROW(rig.simulate(nan_pose), Error);
  // In a batch, the bad pose is reported and the others go on.
  std::vector<std::string> errors(2);
  const std::vector<body::Pose> poses = {nan_pose, body::Pose::rest(mannequin().skeleton)};
  sim::run_ground_truth(rig, poses, 2, [&](size_t i, sim::GroundTruthResult&& r) { errors[i] = r.error; });
  EXPECT_NE(errors[0].find("non-finite root translation"), std::string::npos) << errors[0];
  EXPECT_EQ(errors[1], "");
  sim::GroundTruthConfig bad;
  bad.max_body_step = 0;
  const Coarse& c = coarse_rig();
  EXPECT_THROW(sim::GroundTruthRig(mannequin(), c.shirt.vertices, c.shirt.triangles, bad, &c.proxy), Error);
  sim::CollisionBody wrong = c.proxy;
  wrong.vertices[0] = uint32_t(mannequin().mesh.vertices.size() / 3);
  EXPECT_THROW(sim::GroundTruthRig(mannequin(), c.shirt.vertices, c.shirt.triangles, c.config, &wrong), Error);
}

}  // namespace
}  // namespace kdsm
