// The three methods on the sample's ground truth (paper Table 1's shape): Method 1 exact
// but with jumps in d, Method 2 smooth but inexact, the Hybrid nearly exact and smooth.
// Vertex error: u^m embedded in the rest KDSM and skinned through it, against the GT.
// ‖Δd‖: over cloth edges.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <map>

#include "base/error.h"
#include "cloth/drape.h"
#include "dataset/pose_sampler.h"
#include "embed/embed.h"
#include "embed/hybrid.h"
#include "embed/method2.h"
#include "embed/methods.h"
#include "kernels/kernels.h"
#include "kernels/lbs.h"
#include "sample/tshirt.h"
#include "tests/kdsm_fixture.h"

namespace kdsm {
namespace {

// The sample KDSM and the plain offset shirt (no ease: the one the old drape was made for;
// tests/test_drape.cpp), `count` sampled poses and their drapes.
sample::TshirtConfig plain_shirt() {
  sample::TshirtConfig c;
  c.hem_ease = c.sleeve_ease = 0;
  return c;
}

kernels::Kernels cpu_kernels() { return kernels::make_kernels({kernels::Backend::kCpu}); }

// The KDSM's rig on the kernels' LBS and its rest mesh on their point-in-tet query.
kernels::LbsKernel& set_up(kernels::Kernels& cpu, const build::Kdsm& k) {
  cpu.lbs->set_rig({k.tets.vertices, k.joints, k.weights, k.influences, uint32_t(k.body.skeleton.size())});
  cpu.point_in_tet->set_mesh(k.tets.tets, uint32_t(k.tets.num_vertices()),
                             kernels::build_tet_bvh(k.tets.vertices, k.tets.tets));
  return *cpu.lbs;
}

struct SamplePoses {
  const build::Kdsm& k = test::mannequin_kdsm_model();
  const sample::Tshirt shirt;
  std::vector<body::Pose> poses;
  std::vector<std::vector<float>> gt;
  SamplePoses(uint64_t seed, size_t count, const sample::TshirtConfig& config = plain_shirt())
      : shirt(sample::make_tshirt(config, k.body)) {
    const cloth::DrapeRig drape(k, shirt.vertices, shirt.triangles);
    dataset::PoseSampler sampler(k.body.skeleton, seed);
    for (size_t i = 0; i < count; ++i) poses.push_back(sampler.next().pose);
    gt.resize(count);
    cloth::run_drape(drape, {}, poses, 0, [&](size_t i, cloth::DrapeResult&& r) { gt[i] = r.positions; });
  }
};

TEST(Hybrid, TableOneShapeOnFiftySamplePoses) {
  const SamplePoses sample(6, 50);
  const build::Kdsm& k = sample.k;
  const sample::Tshirt& shirt = sample.shirt;
  const std::vector<body::Pose>& poses = sample.poses;
  const std::vector<std::vector<float>>& gt = sample.gt;
  kernels::Kernels cpu = cpu_kernels(), cot_cpu = cpu_kernels();
  embed::MethodsRunner runner(k, shirt.vertices, shirt.triangles, cpu, 9);
  for (size_t i = 0; i < poses.size(); ++i) {
    const embed::PoseMethods m = runner.run(poses[i], gt[i], i);
    // Every hybrid vertex is in exactly one state, and defined ones carry a parent's value.
    EXPECT_EQ(m.hybrid.single + m.hybrid.chosen + m.hybrid.validated + m.hybrid.morphed,
              shirt.vertices.size() / 3);
    for (size_t p = 0; p < shirt.vertices.size() / 3; ++p) {
      if (m.hybrid.state[p] == embed::HybridState::kSingle) {
        for (int c = 0; c < 3; ++c) EXPECT_FLOAT_EQ(m.hybrid.um[3 * p + c], m.method1.um[3 * p + c]);
      }
    }
  }
  const embed::Table1& t = runner.table();
  std::printf("%s", t.markdown().c_str());
  // The shape of the paper's Table 1 (paper: Method 1 ~1e-6 cm error and 136.5 cm max Δd,
  // Method 2 0.549 cm mean, Hybrid 0.021 cm mean and 14.7 cm max Δd). Measured here:
  // Method 1 6.0e-6 cm / 93.6 cm, Method 2 0.546 cm, Hybrid 0.0089 cm / 21.9 cm. The hybrid's
  // largest ‖Δd‖ lies between two single-parent (exact) vertices embedded in different
  // body parts' tets: a seam of the KDSM parameterisation, not a morph artefact.
  EXPECT_LT(t.method1.mean_error(), 1e-7);                      // exact where defined
  EXPECT_LT(t.hybrid.mean_error(), 0.2 * t.method2.mean_error());  // far below Method 2
  EXPECT_LT(t.hybrid.max_dd, 0.5 * t.method1.max_dd);           // far below Method 1
  EXPECT_LT(t.most_rounds, embed::HybridConfig{}.max_rounds);   // ended by itself
  EXPECT_GT(t.validated, 0u);
  EXPECT_GE(t.morph_solves, poses.size());  // at least one morph a pose
  EXPECT_EQ(t.morph_unconverged, 0u) << "morphs stopped at the sweep cap";
  EXPECT_NE(t.markdown().find("all converged"), std::string::npos);
  EXPECT_NE(t.json().find("\"hybrid\""), std::string::npos);
  // Issue 20, item 2 (Hybrid.TheWorstVertexIsNoWorseThanMethod2s): the guard at work.
  EXPECT_LE(t.hybrid.max_error, t.method2.max_error);
  EXPECT_GT(t.guarded, 0u);
  EXPECT_LT(t.guarded, t.morphed);

  // The cotangent-weighted morph on the same data (first 10 poses): the same shape.
  embed::HybridConfig cot;
  cot.cotangent = true;
  embed::MethodsRunner cot_runner(k, shirt.vertices, shirt.triangles, cot_cpu, 9, cot);
  for (size_t i = 0; i < 10; ++i) cot_runner.run(poses[i], gt[i], i);
  const embed::Table1& c = cot_runner.table();
  std::printf("cotangent weights, 10 poses:\n%s", c.markdown().c_str());
  EXPECT_LT(c.hybrid.mean_error(), 0.2 * c.method2.mean_error());
  EXPECT_LT(c.hybrid.max_dd, 0.5 * c.method1.max_dd);
  EXPECT_LT(c.most_rounds, cot.max_rounds);
}

// A morph that stops at its sweep cap without converging is counted per pose, summed over
// poses, kept through the chunk record (serialize/parse) and reported in Table 1's text and
// JSON (the manifest's "table1"). A cap of one check (8 sweeps) cannot reach 1e-6 m.
TEST(Hybrid, MorphsStoppedAtTheSweepCapAreCountedAndReported) {
  const SamplePoses sample(6, 3);
  kernels::Kernels cpu = cpu_kernels(), uncapped_cpu = cpu_kernels();
  embed::HybridConfig capped;
  capped.jacobi.max_sweeps = capped.jacobi.check_every;
  embed::MethodsRunner runner(sample.k, sample.shirt.vertices, sample.shirt.triangles, cpu, 9, capped);
  size_t solves = 0, unconverged = 0;
  for (size_t i = 0; i < sample.poses.size(); ++i) {
    const embed::PoseMethods m = runner.run(sample.poses[i], sample.gt[i], i, false);
    EXPECT_GE(m.hybrid.morph_solves, 1u);
    EXPECT_EQ(m.hybrid.morph_most_sweeps, capped.jacobi.max_sweeps);
    EXPECT_EQ(m.table.morph_unconverged, m.hybrid.morph_unconverged);
    solves += m.hybrid.morph_solves;
    unconverged += m.hybrid.morph_unconverged;
  }
  const embed::Table1& t = runner.table();
  EXPECT_GT(unconverged, 0u);
  EXPECT_EQ(t.morph_solves, solves);
  EXPECT_EQ(t.morph_unconverged, unconverged);
  const embed::Table1 back = embed::Table1::parse(t.serialize());
  EXPECT_EQ(back.morph_solves, solves);
  EXPECT_EQ(back.morph_unconverged, unconverged);
  EXPECT_EQ(back.morph_most_sweeps, capped.jacobi.max_sweeps);
  EXPECT_NE(t.markdown().find(std::to_string(unconverged) + " stopped at the sweep cap"), std::string::npos)
      << t.markdown();
  EXPECT_EQ(nlohmann::json::parse(t.json()).at("hybrid_morph").at("unconverged"), unconverged) << t.json();
  // The same poses with the default cap: every morph converges.
  embed::MethodsRunner uncapped(sample.k, sample.shirt.vertices, sample.shirt.triangles, uncapped_cpu, 9);
  for (size_t i = 0; i < sample.poses.size(); ++i) uncapped.run(sample.poses[i], sample.gt[i], i, false);
  EXPECT_EQ(uncapped.table().morph_unconverged, 0u);
}

// Poses where many or all GT vertices lie outside the deformed KDSM (no candidate): the
// rounds still end by themselves, every vertex gets a finite value, and with no candidate
// at all the hybrid is Method 2's result.
TEST(Hybrid, TerminatesWhenManyVerticesHaveNoCandidate) {
  const SamplePoses sample(11, 1);
  kernels::Kernels cpu = cpu_kernels();
  embed::MethodsRunner runner(sample.k, sample.shirt.vertices, sample.shirt.triangles, cpu, 3);
  const body::Pose& pose = sample.poses[0];
  const std::vector<float>& gt = sample.gt[0];
  const size_t np = gt.size() / 3;
  for (const double share : {0.3, 1.0}) {
    std::vector<float> moved = gt;
    // Every vertex above a height (share 0.3: the top 30 %; 1.0: all) pushed 3 m away.
    std::vector<float> heights;
    for (size_t p = 0; p < np; ++p) heights.push_back(gt[3 * p + 1]);
    std::vector<float> sorted = heights;
    std::sort(sorted.begin(), sorted.end());
    const float cut = sorted[size_t(double(np - 1) * (1.0 - share))];
    size_t outside = 0;
    for (size_t p = 0; p < np; ++p) {
      if (heights[p] >= cut) {
        moved[3 * p] += 3.0f;
        ++outside;
      }
    }
    const embed::PoseMethods m = runner.run(pose, moved, 0);
    EXPECT_GE(m.method1.stats.parents[0], outside) << share;
    EXPECT_LT(m.hybrid.rounds, embed::HybridConfig{}.max_rounds) << share;
    EXPECT_EQ(m.hybrid.single + m.hybrid.chosen + m.hybrid.validated + m.hybrid.morphed, np);
    for (const float x : m.hybrid.um) ASSERT_TRUE(std::isfinite(x)) << share;
    if (share == 1.0) {
      EXPECT_EQ(m.hybrid.morphed, np);
      for (size_t i = 0; i < 3 * np; ++i) EXPECT_FLOAT_EQ(m.hybrid.um[i], m.method2.um[i]);
    }
  }
}

// A batch of poses (run_hybrid_batch, as generate's device path runs it) against
// run_hybrid pose by pose on the CPU: every pose's states, u^m and counters equal, though
// the poses take different numbers of rounds.
TEST(Hybrid, ABatchOfPosesGivesEachPoseItsOwnResult) {
  const SamplePoses sample(12, 4);
  kernels::Kernels cpu = cpu_kernels();
  const build::Kdsm& k = sample.k;
  const embed::HybridConfig config;
  const kernels::PoissonJacobiSystem laplacian = embed::morph_laplacian(config, sample.shirt.vertices, sample.shirt.triangles);
  embed::BodyPoser body(k.body, cpu);
  const embed::SurfaceAnchors anchors = embed::make_anchors(k.body.mesh, sample.shirt.vertices);
  kernels::LbsKernel& lbs = set_up(cpu, k);
  std::vector<std::vector<float>> deformed;
  std::vector<embed::Method1Result> m1;
  std::vector<embed::Method2Result> m2;
  for (size_t i = 0; i < sample.poses.size(); ++i) {
    std::vector<float> transforms;
    body::append_skinning_transforms(k.body.skeleton, sample.poses[i], transforms);
    deformed.emplace_back(k.tets.vertices.size());
    lbs.run(transforms, {}, deformed.back());
    m1.push_back(embed::run_method1(*cpu.point_in_tet, k.tets.tets, k.tets.vertices, deformed.back(), sample.gt[i],
                                    sample.shirt.vertices, 1, i));
    m2.push_back(embed::run_method2(k.body.mesh, body(sample.poses[i]), anchors, sample.gt[i], sample.shirt.vertices));
  }
  std::vector<embed::HybridInputs> inputs;
  for (size_t i = 0; i < sample.poses.size(); ++i) {
    inputs.push_back({&m1[i].parents, deformed[i], sample.gt[i], m2[i].um});
  }
  const std::vector<embed::HybridResult> batch =
      embed::run_hybrid_batch(config, inputs, k.tets.tets, k.tets.vertices, sample.shirt.vertices,
                              sample.shirt.triangles, *cpu.jacobi, &laplacian);
  ASSERT_EQ(batch.size(), sample.poses.size());
  std::map<int, int> rounds;
  for (size_t i = 0; i < sample.poses.size(); ++i) {
    const embed::HybridResult one =
        embed::run_hybrid(config, m1[i].parents, k.tets.tets, k.tets.vertices, deformed[i], sample.gt[i], m2[i].um,
                          sample.shirt.vertices, sample.shirt.triangles, *cpu.jacobi, &laplacian);
    EXPECT_EQ(batch[i].state, one.state) << "pose " << i;
    EXPECT_EQ(batch[i].um, one.um) << "pose " << i;
    EXPECT_EQ(batch[i].d, one.d) << "pose " << i;
    EXPECT_EQ(batch[i].rounds, one.rounds) << "pose " << i;
    EXPECT_EQ(batch[i].morph_solves, one.morph_solves) << "pose " << i;
    EXPECT_EQ(batch[i].morph_most_sweeps, one.morph_most_sweeps) << "pose " << i;
    ++rounds[one.rounds];
  }
  EXPECT_GE(rounds.size(), 2u);  // the poses stop after different rounds
}

// The default (eased) shirt in `kdsm generate`'s first 16 sampled poses (seed 1) and their
// drapes, shared by the tests below.
const SamplePoses& eased_sample() {
  static const SamplePoses s(1, 16, sample::TshirtConfig{});
  return s;
}

// Issue 20, item 2, where it showed: the default (eased) shirt in `kdsm generate`'s first 16
// sampled poses (seed 1), the drape's ground truth. Unguarded, pose 10's vertex 5262 is the
// hybrid's worst: left morphed (its parents are 4 cm from Method 2), the morph puts it 19 cm
// from Method 2's u^m, between the arm's and the torso's sheets, and it lands 18 cm off.
// With the guard the hybrid's worst vertex is no worse than Method 2's.
TEST(Hybrid, TheWorstVertexIsNoWorseThanMethod2s) {
  const SamplePoses& sample = eased_sample();
  kernels::Kernels a = cpu_kernels(), b = cpu_kernels();
  embed::HybridConfig unguarded;
  unguarded.guard = false;
  embed::MethodsRunner guarded_runner(sample.k, sample.shirt.vertices, sample.shirt.triangles, a, 1);
  embed::MethodsRunner plain_runner(sample.k, sample.shirt.vertices, sample.shirt.triangles, b, 1, unguarded);
  for (size_t i = 0; i < sample.poses.size(); ++i) {
    guarded_runner.run(sample.poses[i], sample.gt[i], i);
    plain_runner.run(sample.poses[i], sample.gt[i], i);
  }
  const embed::Table1 &g = guarded_runner.table(), &u = plain_runner.table();
  std::printf("worst vertex: Method 2 %.3g cm; hybrid %.3g cm (pose %zu vertex %u, %s), unguarded %.3g cm (pose %zu "
              "vertex %u, %s); %zu of %zu morphed vertex·poses guarded; max ‖Δd‖ %.3g cm (unguarded %.3g)\n",
              1e2 * g.method2.max_error, 1e2 * g.hybrid.max_error, g.hybrid.worst_error_pose,
              g.hybrid.worst_error_vertex, embed::state_name(g.worst_error_state), 1e2 * u.hybrid.max_error,
              u.hybrid.worst_error_pose, u.hybrid.worst_error_vertex, embed::state_name(u.worst_error_state), g.guarded,
              g.morphed, 1e2 * g.hybrid.max_dd, 1e2 * u.hybrid.max_dd);
  EXPECT_GT(u.hybrid.max_error, g.method2.max_error);  // the defect is in this data
  EXPECT_EQ(u.worst_error_state, embed::HybridState::kMorphed);
  EXPECT_LE(g.hybrid.max_error, g.method2.max_error);
  EXPECT_EQ(g.method2.max_error, u.method2.max_error);
}

// Table 1's per-pose terms by hand: pose A has vertex errors 1 and 3 cm, pose B one of
// 10 cm. Pooled: max 10, mean 14/3. Per pose: the maxima 3 and 10 (mean 6.5), the means 2
// and 10 (worst 10, mean 6). The record keeps them (serialize/parse), a record written
// before them still reads (with none), and a damaged one is refused.
TEST(TableOne, PerPoseTermsAreEachPosesThenOverThePoses) {
  auto pose = [](std::initializer_list<double> errors_cm, double dd_cm) {
    embed::Table1 t;
    t.poses = t.evaluated = 1;
    for (double e : errors_cm) {
      t.hybrid.max_error = std::max(t.hybrid.max_error, e / 100);
      t.hybrid.sum_error += e / 100;
      ++t.hybrid.vertices;
    }
    t.hybrid.max_dd = t.hybrid.sum_dd = dd_cm / 100;
    t.hybrid.edges = 1;
    t.hybrid.close_pose();
    return t;
  };
  embed::Table1 t = pose({1, 3}, 4);
  t.add(pose({10}, 2));
  EXPECT_DOUBLE_EQ(t.hybrid.max_error, 0.10);
  EXPECT_NEAR(t.hybrid.mean_error(), 0.14 / 3, 1e-15);
  EXPECT_EQ(t.hybrid.error_poses, 2u);
  EXPECT_NEAR(t.hybrid.sum_pose_max_error / 2, 0.065, 1e-15);
  EXPECT_NEAR(t.hybrid.max_pose_mean_error, 0.10, 1e-15);
  EXPECT_NEAR(t.hybrid.sum_pose_mean_error / 2, 0.06, 1e-15);
  EXPECT_NEAR(t.hybrid.sum_pose_max_dd / 2, 0.03, 1e-15);
  EXPECT_NEAR(t.hybrid.max_pose_mean_dd, 0.04, 1e-15);
  const std::string md = t.markdown(), json = t.json();
  std::printf("%s", md.c_str());
  EXPECT_NE(md.find("| Hybrid | 6.5 | 10 | 6 | 3 | 4 | 2 |"), std::string::npos) << md;
  const nlohmann::json per_pose = nlohmann::json::parse(json).at("per_pose").at("hybrid");
  EXPECT_EQ(per_pose.at("poses"), 2) << json;
  EXPECT_EQ(per_pose.at("mean_of_max_error_cm"), 6.5) << json;
  EXPECT_EQ(per_pose.at("max_of_mean_error_cm"), 10.0) << json;
  EXPECT_EQ(per_pose.at("mean_of_mean_error_cm"), 6.0) << json;
  const embed::Table1 back = embed::Table1::parse(t.serialize());
  EXPECT_EQ(back.serialize(), t.serialize());
  // The record before the per-pose terms: everything up to the tag.
  const std::string line = t.serialize();
  const std::string old = line.substr(0, line.find(" v2 "));
  const embed::Table1 before = embed::Table1::parse(old);
  EXPECT_EQ(before.hybrid.error_poses, 0u);
  EXPECT_DOUBLE_EQ(before.hybrid.max_error, 0.10);
  EXPECT_NE(before.markdown().find("Per-pose terms cover 0 of the 2 evaluated poses"), std::string::npos);
  EXPECT_THROW(embed::Table1::parse(old + " v3 1 2"), Error);
  EXPECT_THROW(embed::Table1::parse(line + " 7"), Error);
  EXPECT_THROW(embed::Table1::parse(line.substr(0, line.size() - 4)), Error);
}

// The trivial rows measure what they name: on ground truth that is the rest cloth skinned
// through the KDSM (its rest embedding, the inference path), the d = 0 row's error is
// round-off; on ground truth that is the rest cloth skinned with the body's weights
// (written here from the body's vertex weights: x skinned by each anchor corner's weights,
// blended by the anchor's barycentrics, which LBS's linearity makes the blended weights'
// skinning), the body row's is. Each row is far off on the other's ground truth.
TEST(Hybrid, TheTrivialRowsAreExactOnTheirOwnGroundTruth) {
  const SamplePoses& sample = eased_sample();
  const build::Kdsm& k = sample.k;
  const std::vector<float>& rest = sample.shirt.vertices;
  const size_t np = rest.size() / 3;
  kernels::Kernels cpu = cpu_kernels();
  const body::Pose& pose = sample.poses[0];
  std::vector<float> transforms, deformed(k.tets.vertices.size());
  body::append_skinning_transforms(k.body.skeleton, pose, transforms);
  kernels::LbsKernel& lbs = *cpu.lbs;
  lbs.set_rig({k.tets.vertices, k.joints, k.weights, k.influences, uint32_t(k.body.skeleton.size())});
  lbs.run(transforms, {}, deformed);
  cpu.point_in_tet->set_mesh(k.tets.tets, uint32_t(k.tets.num_vertices()),
                             kernels::build_tet_bvh(k.tets.vertices, k.tets.tets));
  const embed::Embedding e = embed::embed_points(*cpu.point_in_tet, k.tets.tets, k.tets.vertices, rest);
  const std::vector<float> through_kdsm = embed::apply_embedding(e, k.tets.tets, deformed);
  const embed::SurfaceAnchors anchors = embed::make_anchors(k.body.mesh, rest);
  const body::BodyMesh& bm = k.body.mesh;
  const size_t bk = bm.weights.size() / bm.num_vertices();
  std::vector<float> as_body(3 * np, 0.0f);
  for (size_t p = 0; p < np; ++p) {
    double x[3] = {0, 0, 0};
    for (int c = 0; c < 3; ++c) {
      const size_t v = bm.triangles[3 * size_t(anchors.triangle[p]) + size_t(c)];
      for (size_t i = 0; i < bk; ++i) {
        const double w = double(anchors.bary[3 * p + size_t(c)]) * double(bm.weights[bk * v + i]);
        const float* m = &transforms[12 * size_t(bm.joints[bk * v + i])];
        for (int r = 0; r < 3; ++r) {
          x[r] += w * (double(m[4 * r]) * rest[3 * p] + double(m[4 * r + 1]) * rest[3 * p + 1] +
                       double(m[4 * r + 2]) * rest[3 * p + 2] + double(m[4 * r + 3]));
        }
      }
    }
    for (int r = 0; r < 3; ++r) as_body[3 * p + size_t(r)] = float(x[r]);
  }
  kernels::Kernels cpu_a = cpu_kernels(), cpu_b = cpu_kernels();
  embed::MethodsRunner a(k, rest, sample.shirt.triangles, cpu_a, 3), b(k, rest, sample.shirt.triangles, cpu_b, 3);
  a.run(pose, through_kdsm, 0);
  b.run(pose, as_body, 0);
  const embed::Table1 &ta = a.table(), &tb = b.table();
  std::printf("d = 0 row: %.3g m on its own ground truth, %.3g on the body's; body row: %.3g m on its own, %.3g\n",
              ta.rest_cloth.max_error, tb.rest_cloth.max_error, tb.body_weights.max_error, ta.body_weights.max_error);
  EXPECT_EQ(ta.rest_cloth.vertices, np);
  EXPECT_LT(ta.rest_cloth.max_error, 1e-6);
  EXPECT_EQ(ta.rest_cloth.max_dd, 0.0);
  EXPECT_EQ(ta.rest_cloth.edges, tb.hybrid.edges);
  EXPECT_LT(tb.body_weights.max_error, 1e-5);
  EXPECT_EQ(tb.body_weights.edges, 0u);  // no d: no ‖Δd‖
  EXPECT_GT(ta.body_weights.max_error, 1e-3);
  EXPECT_GT(tb.rest_cloth.max_error, 1e-3);
  EXPECT_NE(ta.markdown().find("| d = 0 (the rest cloth through the KDSM) |"), std::string::npos);
  EXPECT_NE(ta.markdown().find("| the body's weights (the rest cloth skinned as the body) |"), std::string::npos);
}

// The two validation rules (hybrid.h) validate what they say, on the same sampled poses:
// - parent-near-morph: a validated vertex holds one of its parents' Method 1 value (to
//   float rounding), and a vertex left morphed has no parent within the threshold of where
//   the last morph put it;
// - morph-near-method2: a validated vertex lies within the threshold of Method 2's u^m and
//   one left morphed beyond it, whatever its parents;
// and both take the same single-parent and chosen vertices, step 1 being the same.
TEST(Hybrid, EachValidationRuleValidatesWhatItSays) {
  const SamplePoses& sample = eased_sample();
  kernels::Kernels cpu = cpu_kernels();
  const build::Kdsm& k = sample.k;
  embed::BodyPoser body(k.body, cpu);
  const embed::SurfaceAnchors anchors = embed::make_anchors(k.body.mesh, sample.shirt.vertices);
  kernels::LbsKernel& lbs = set_up(cpu, k);
  const size_t np = sample.shirt.vertices.size() / 3;
  size_t validated[2] = {0, 0}, kept_morphed = 0;
  for (size_t i = 0; i < 3; ++i) {
    std::vector<float> transforms, deformed(k.tets.vertices.size());
    body::append_skinning_transforms(k.body.skeleton, sample.poses[i], transforms);
    lbs.run(transforms, {}, deformed);
    const embed::Method1Result m1 = embed::run_method1(*cpu.point_in_tet, k.tets.tets, k.tets.vertices, deformed,
                                                       sample.gt[i], sample.shirt.vertices, 1, i);
    const embed::Method2Result m2 =
        embed::run_method2(k.body.mesh, body(sample.poses[i]), anchors, sample.gt[i], sample.shirt.vertices);
    // The distance from x to vertex p's nearest parent's Method 1 value.
    auto nearest_parent = [&](size_t p, const float* x) {
      double best = INFINITY;
      for (uint32_t e = m1.parents.offsets[p]; e < m1.parents.offsets[p + 1]; ++e) {
        const uint32_t* t = &k.tets.tets[4 * size_t(m1.parents.tets[e])];
        double l[4];
        embed::barycentric_double(t, deformed, &sample.gt[i][3 * p], l);
        double u[3] = {0, 0, 0};
        for (int c = 0; c < 4; ++c) {
          for (int a = 0; a < 3; ++a) u[a] += l[c] * double(k.tets.vertices[3 * size_t(t[c]) + size_t(a)]);
        }
        best = std::min(best, std::hypot(u[0] - x[0], u[1] - x[1], u[2] - x[2]));
      }
      return best;
    };
    embed::HybridResult r[2];
    for (int rule = 0; rule < 2; ++rule) {
      embed::HybridConfig config;
      config.validation = rule == 0 ? embed::HybridValidation::kParentNearMorph : embed::HybridValidation::kMorphNearMethod2;
      r[rule] = embed::run_hybrid(config, m1.parents, k.tets.tets, k.tets.vertices, deformed, sample.gt[i], m2.um,
                                  sample.shirt.vertices, sample.shirt.triangles, *cpu.jacobi);
      for (size_t p = 0; p < np; ++p) {
        const float* u = &r[rule].um[3 * p];
        const double from_m2 = std::hypot(u[0] - m2.um[3 * p], u[1] - m2.um[3 * p + 1], u[2] - m2.um[3 * p + 2]);
        switch (r[rule].state[p]) {
          case embed::HybridState::kValidated:
            ++validated[rule];
            if (rule == 0) {
              EXPECT_LT(nearest_parent(p, u), 1e-6) << "pose " << i << " vertex " << p;
            } else {
              EXPECT_LE(from_m2, config.threshold + 1e-6) << "pose " << i << " vertex " << p;
              kept_morphed += nearest_parent(p, u) > 1e-4;  // a morphed value, no parent's
            }
            break;
          case embed::HybridState::kMorphed:
            if (rule == 0) {
              EXPECT_GT(nearest_parent(p, u), config.threshold - 1e-6) << "pose " << i << " vertex " << p;
            } else {
              EXPECT_GT(from_m2, config.threshold - 1e-6) << "pose " << i << " vertex " << p;
            }
            break;
          default:
            break;
        }
      }
    }
    for (size_t p = 0; p < np; ++p) {
      const bool step1 = r[0].state[p] == embed::HybridState::kSingle || r[0].state[p] == embed::HybridState::kChosen;
      if (step1 || r[1].state[p] == embed::HybridState::kSingle || r[1].state[p] == embed::HybridState::kChosen) {
        ASSERT_EQ(r[0].state[p], r[1].state[p]) << "pose " << i << " vertex " << p;
        for (int a = 0; a < 3; ++a) EXPECT_EQ(r[0].um[3 * p + size_t(a)], r[1].um[3 * p + size_t(a)]);
      }
    }
  }
  std::printf("validated: %zu (parent near the morph), %zu (morph near Method 2; %zu holding no parent's value)\n",
              validated[0], validated[1], kept_morphed);
  EXPECT_GT(validated[0], 0u);
  EXPECT_GT(validated[1], 0u);
  EXPECT_GT(kept_morphed, 0u);  // the literal rule keeps morphed values, not Method 1's
}

}  // namespace
}  // namespace kdsm
