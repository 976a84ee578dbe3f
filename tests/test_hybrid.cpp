// The three methods on the sample's ground truth (paper Table 1's shape): Method 1 exact
// but with jumps in d, Method 2 smooth but inexact, the Hybrid nearly exact and smooth.
// Vertex error: u^m embedded in the rest KDSM and skinned through it, against the GT.
// ‖Δd‖: over cloth edges.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>

#include "cloth/drape.h"
#include "cloth/tshirt.h"
#include "dataset/pose_sampler.h"
#include "embed/embed.h"
#include "embed/hybrid.h"
#include "embed/method2.h"
#include "embed/methods.h"
#include "kdsm_fixture.h"
#include "kernels.h"
#include "lbs.h"

namespace kdsm {
namespace {

// The sample KDSM and the plain offset shirt (no ease: the one the old drape was made for;
// tests/test_drape.cpp), `count` sampled poses and their drapes.
cloth::TshirtConfig plain_shirt() {
  cloth::TshirtConfig c;
  c.hem_ease = c.sleeve_ease = 0;
  return c;
}

kernels::Kernels cpu_kernels() { return kernels::make_kernels({kernels::Backend::kCpu}); }

struct SamplePoses {
  const build::Kdsm& k = test::mannequin_kdsm_model();
  const cloth::Tshirt shirt = cloth::make_tshirt(plain_shirt(), k.body);
  std::vector<body::Pose> poses;
  std::vector<std::vector<float>> gt;
  SamplePoses(uint64_t seed, size_t count) {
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
  const cloth::Tshirt& shirt = sample.shirt;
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
  EXPECT_NE(t.json().find("\"unconverged\": " + std::to_string(unconverged)), std::string::npos) << t.json();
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
  const kernels::JacobiSystem laplacian = embed::morph_laplacian(config, sample.shirt.vertices, sample.shirt.triangles);
  embed::BodyPoser body(k.body, cpu);
  const embed::SurfaceAnchors anchors = embed::make_anchors(k.body.mesh, sample.shirt.vertices);
  kernels::LbsKernel& lbs = *cpu.lbs;
  lbs.set_rig({k.tets.vertices, k.joints, k.weights, k.influences, uint32_t(k.body.skeleton.size())});
  cpu.point_in_tet->set_mesh(k.tets.tets, uint32_t(k.tets.num_vertices()),
                             kernels::build_tet_bvh(k.tets.vertices, k.tets.tets));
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

}  // namespace
}  // namespace kdsm
