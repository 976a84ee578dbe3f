// The ground-truth drape (src/cloth/drape.h) on the sample: the mannequin's KDSM and shirt
// in 20 sampled poses. It must collide (no vertex deeper below the skinned body than the
// contact thickness), move away from the KDSM-skinned start by more than 0.5 cm on average
// (it is not skinning) and hang lower than it, and give the same bytes every time.
// Edge strain bounds (measured 2.4–4.8 % mean |strain| and under 1.5 % of edges beyond
// ±25 %, against 6–14 % mean for the KDSM-skinned start): mean |strain| under 6 % and under
// half the start's, fewer than 3 % of edges beyond ±25 %. The local extremes sit where
// sticky contacts hold cloth that skinning compressed.
#include <gtest/gtest.h>

#include <cstring>
#include <map>
#include <random>

#include "base/error.h"
#include "body/closest_point.h"
#include "cloth/drape.h"
#include "dataset/pose_sampler.h"
#include "sample/tshirt.h"
#include "tests/kdsm_fixture.h"

namespace kdsm {
namespace {

struct Sample {
  sample::Tshirt shirt;
  std::unique_ptr<cloth::DrapeRig> rig;
  std::vector<body::Pose> poses;
};

const Sample& sample() {
  static const Sample s = [] {
    Sample x;
    const build::Kdsm& k = test::mannequin_kdsm_model();
    // The plain offset shirt the old drape was made for: on the eased sample shirt its 12
    // quasi-static steps from the KDSM-skinned cloth leave the loose hem up to 2 cm inside
    // the body in some poses — one more reason it is no longer the ground truth.
    sample::TshirtConfig plain;
    plain.hem_ease = plain.sleeve_ease = 0;
    x.shirt = sample::make_tshirt(plain, k.body);
    x.rig = std::make_unique<cloth::DrapeRig>(k, x.shirt.vertices, x.shirt.triangles);
    dataset::PoseSampler sampler(k.body.skeleton, 2026);
    for (int i = 0; i < 20; ++i) x.poses.push_back(sampler.next().pose);
    return x;
  }();
  return s;
}

// Signed distance of p to a closed triangle mesh, negative inside: the exact closest point
// (a grid query), signed by the angle-weighted pseudo-normal of the face, edge or vertex it
// lies on (Bærentzen & Aanæs 2005) — independent of the solver's interpolated normals.
class SignedDistance {
 public:
  SignedDistance(std::span<const float> v, std::span<const uint32_t> f)
      : v_(v), f_(f), query_(v, f), vertex_n_(v.size() / 3, Eigen::Vector3d::Zero()) {
    for (size_t t = 0; t < f.size() / 3; ++t) {
      const Eigen::Vector3d n = face_normal(t);
      face_n_.push_back(n);
      if (!n.allFinite()) {  // a zero-area triangle: no direction, no weight
        face_n_.back().setZero();
        continue;
      }
      for (int c = 0; c < 3; ++c) {
        const uint32_t a = f[3 * t + size_t(c)];
        const Eigen::Vector3d e1 = (p(f[3 * t + size_t((c + 1) % 3)]) - p(a)).normalized();
        const Eigen::Vector3d e2 = (p(f[3 * t + size_t((c + 2) % 3)]) - p(a)).normalized();
        vertex_n_[a] += std::acos(std::clamp(e1.dot(e2), -1.0, 1.0)) * n;
        // (Eigen vectors are not zeroed on construction: insert zero explicitly.)
        edge_n_.try_emplace(key(a, f[3 * t + size_t((c + 1) % 3)]), Eigen::Vector3d::Zero())
            .first->second += n;
      }
    }
  }
  double operator()(const Eigen::Vector3d& q) const {
    const body::ClosestPoint cp = query_.closest(q);
    const uint32_t* t = &f_[3 * cp.triangle];
    const Eigen::Vector3d& b = cp.barycentric;
    const double tiny = 1e-7;
    Eigen::Vector3d n = face_n_[cp.triangle];
    int zeros = 0;
    for (int c = 0; c < 3; ++c) zeros += b[c] < tiny;
    if (zeros == 2) {
      for (int c = 0; c < 3; ++c) {
        if (b[c] >= tiny) n = vertex_n_[t[c]];
      }
    } else if (zeros == 1) {
      for (int c = 0; c < 3; ++c) {
        if (b[c] < tiny) n = edge_n_.at(key(t[(c + 1) % 3], t[(c + 2) % 3]));
      }
    }
    return (q - cp.point).dot(n) >= 0 ? cp.distance : -cp.distance;
  }

 private:
  Eigen::Vector3d p(uint32_t i) const { return Eigen::Map<const Eigen::Vector3f>(&v_[3 * i]).cast<double>(); }
  Eigen::Vector3d face_normal(size_t t) const {
    const uint32_t* x = &f_[3 * t];
    const Eigen::Vector3d n = (p(x[1]) - p(x[0])).cross(p(x[2]) - p(x[0]));
    return n.norm() > 0 ? Eigen::Vector3d(n / n.norm()) : Eigen::Vector3d::Constant(NAN);
  }
  static std::pair<uint32_t, uint32_t> key(uint32_t a, uint32_t b) { return std::minmax(a, b); }
  std::span<const float> v_;
  std::span<const uint32_t> f_;
  body::ClosestPointQuery query_;
  std::vector<Eigen::Vector3d> face_n_, vertex_n_;
  std::map<std::pair<uint32_t, uint32_t>, Eigen::Vector3d> edge_n_;
};

TEST(Drape, CollidesSagsAndKeepsItsLengthsIn20Poses) {
  const Sample& s = sample();
  const cloth::DrapeConfig config;
  std::map<std::pair<uint32_t, uint32_t>, double> edges;  // rest lengths
  auto pos = [](const std::vector<float>& a, uint32_t i) {
    return Eigen::Vector3d(a[3 * i], a[3 * i + 1], a[3 * i + 2]);
  };
  for (size_t f = 0; f < s.shirt.triangles.size(); f += 3) {
    for (int c = 0; c < 3; ++c) {
      const auto e = std::minmax(s.shirt.triangles[f + size_t(c)], s.shirt.triangles[f + size_t((c + 1) % 3)]);
      edges[{e.first, e.second}] = (pos(s.shirt.vertices, e.first) - pos(s.shirt.vertices, e.second)).norm();
    }
  }
  std::vector<cloth::DrapeResult> results(s.poses.size());
  cloth::run_drape(*s.rig, config, s.poses, 0,
                   [&](size_t i, cloth::DrapeResult&& r) { results[i] = std::move(r); });
  double worst_depth = 0, worst_strain = 0, least_moved = INFINITY, total_s = 0, mean_drop = 0;
  for (size_t i = 0; i < s.poses.size(); ++i) {
    const cloth::DrapeResult& r = results[i];
    ASSERT_EQ(r.positions.size(), s.shirt.vertices.size());
    const std::vector<float> body = s.rig->skin_body(s.poses[i]);
    const SignedDistance sd(body, s.rig->body_triangles());
    const std::vector<float> skinned = s.rig->skin_through_kdsm(s.poses[i]);
    double depth = 0, moved = 0, inside_start = 0;
    for (size_t v = 0; v < r.positions.size() / 3; ++v) {
      const Eigen::Vector3d x = Eigen::Map<const Eigen::Vector3f>(&r.positions[3 * v]).cast<double>();
      const Eigen::Vector3d x0 = Eigen::Map<const Eigen::Vector3f>(&skinned[3 * v]).cast<double>();
      depth = std::max(depth, -sd(x));
      inside_start += sd(x0) < 0;
      moved += (x - x0).norm();
    }
    moved /= double(r.positions.size() / 3);
    double start_strain = 0, strain = 0, over25 = 0, drop = 0;
    for (const auto& [e, rest] : edges) {
      const double now = (pos(r.positions, e.first) - pos(r.positions, e.second)).norm() / rest - 1;
      strain += std::abs(now);
      over25 += std::abs(now) > 0.25;
      start_strain += std::abs((pos(skinned, e.first) - pos(skinned, e.second)).norm() / rest - 1);
    }
    strain /= double(edges.size());
    start_strain /= double(edges.size());
    over25 /= double(edges.size());
    for (size_t v = 0; v < r.positions.size() / 3; ++v) drop += skinned[3 * v + 1] - r.positions[3 * v + 1];
    drop /= double(r.positions.size() / 3);
    std::printf("pose %2zu: depth %.2f mm, moved %.2f cm, dropped %.2f cm, mean |strain| %.3f "
                "(start %.3f), %.2f%% of edges beyond ±25%%, %u contacts, %zu start vertices "
                "inside, %.0f ms\n",
                i, 1e3 * depth, 1e2 * moved, 1e2 * drop, strain, start_strain, 1e2 * over25,
                r.stats.contacts, size_t(inside_start), 1e3 * r.stats.seconds);
    EXPECT_LT(depth, config.thickness) << "pose " << i;
    EXPECT_TRUE(r.error.empty()) << r.error;
    // The solver's own depth statistic agrees with this independent measure (its normal's
    // sign comes from interpolated vertex normals, not pseudo-normals).
    EXPECT_NEAR(r.stats.max_penetration, depth, 5e-4) << "pose " << i;
    EXPECT_GT(moved, 0.005) << "pose " << i;  // not skinning in disguise
    EXPECT_LT(strain, 0.06) << "pose " << i;
    EXPECT_LT(strain, 0.5 * start_strain) << "pose " << i;
    EXPECT_LT(over25, 0.03) << "pose " << i;
    worst_depth = std::max(worst_depth, depth);
    worst_strain = std::max(worst_strain, strain);
    least_moved = std::min(least_moved, moved);
    mean_drop += drop / double(s.poses.size());
    total_s += r.stats.seconds;
  }
  std::printf("worst depth %.2f mm, worst mean |strain| %.3f, least mean move %.2f cm, mean drop "
              "%.2f cm, %.0f ms/pose\n", 1e3 * worst_depth, worst_strain, 1e2 * least_moved,
              1e2 * mean_drop, 1e3 * total_s / 20);
  // It sags: on average the cloth hangs lower than the skinned start (one pose can rise
  // where contacts push a cloth that skinning pressed into the body back out).
  EXPECT_GT(mean_drop, 0.005);
}

TEST(Drape, SameBytesTwiceAndForAnyThreadCount) {
  const Sample& s = sample();
  const cloth::DrapeConfig config;
  const std::span<const body::Pose> poses(s.poses.data(), 4);
  std::vector<std::vector<float>> one(4), two(4);
  cloth::run_drape(*s.rig, config, poses, 1, [&](size_t i, cloth::DrapeResult&& r) { one[i] = r.positions; });
  cloth::run_drape(*s.rig, config, poses, 2, [&](size_t i, cloth::DrapeResult&& r) { two[i] = r.positions; });
  for (size_t i = 0; i < 4; ++i) {
    ASSERT_EQ(one[i].size(), s.shirt.vertices.size());
    EXPECT_EQ(0, std::memcmp(one[i].data(), two[i].data(), one[i].size() * sizeof(float))) << "pose " << i;
  }
  const cloth::DrapeResult again = cloth::drape_pose(*s.rig, config, s.poses[0]);
  EXPECT_EQ(0, std::memcmp(again.positions.data(), one[0].data(), one[0].size() * sizeof(float)));
}

TEST(Drape, ClothOutsideTheKdsmIsRejectedWithItsCount) {
  const Sample& s = sample();
  std::vector<float> moved = s.shirt.vertices;
  for (size_t v = 0; v < 10; ++v) moved[3 * v + 2] += 1.0f;  // ten vertices a metre forward
  try {
    cloth::DrapeRig rig(test::mannequin_kdsm_model(), moved, s.shirt.triangles);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInput);
    EXPECT_NE(std::string(e.what()).find("10 of " + std::to_string(moved.size() / 3)), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("outside the KDSM"), std::string::npos) << e.what();
  }
}

TEST(Drape, ExactClosestPointAgreesWithBruteForce) {
  // The bounded grid query the drape's last pass uses, against every triangle.
  const Sample& s = sample();
  const std::vector<float> body = s.rig->skin_body(s.poses[3]);
  const auto tris = s.rig->body_triangles();
  const body::ClosestPointQuery query(body, tris, 0.01);
  std::mt19937 rng(7);
  std::uniform_int_distribution<size_t> pick(0, s.shirt.vertices.size() / 3 - 1);
  std::normal_distribution<double> jitter(0.0, 0.02);
  for (int n = 0; n < 40; ++n) {
    const size_t v = pick(rng);
    const Eigen::Vector3d p = Eigen::Vector3d(s.shirt.vertices[3 * v], s.shirt.vertices[3 * v + 1],
                                              s.shirt.vertices[3 * v + 2]) +
                              Eigen::Vector3d(jitter(rng), jitter(rng), jitter(rng));
    double brute = INFINITY;
    for (size_t t = 0; t < tris.size(); t += 3) {
      auto c = [&](size_t k) { return Eigen::Map<const Eigen::Vector3f>(&body[3 * tris[t + k]]).cast<double>(); };
      brute = std::min(brute, body::closest_on_triangle(p, c(0), c(1), c(2)).distance);
    }
    EXPECT_DOUBLE_EQ(query.closest(p).distance, brute);
    const body::ClosestPoint bounded = query.closest(p, brute * 0.999);
    EXPECT_EQ(bounded.triangle, body::ClosestPointQuery::kNoTriangle);  // none nearer
    EXPECT_DOUBLE_EQ(query.closest(p, brute * 1.01).distance, brute);
  }
}

}  // namespace
}  // namespace kdsm
