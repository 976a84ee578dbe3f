// Batched LBS (kernels/lbs.h): the CPU oracle on analytic cases (LbsCpu.*), input checks
// (LbsInput.*), and CPU vs Vulkan on fresh seeded random inputs (LbsConformance.*).
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <random>

#include "base/error.h"
#include "kernels/kernels.h"
#include "kernels/lbs.h"
#include "kernels/lbs_vk.h"
#include "tests/lbs_random.h"
#include "tests/vk_test_env.h"

namespace kdsm {
namespace {

using kernels::LbsRig;
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// Base seed of the random cases; KDSM_TEST_SEED draws other inputs for a rerun.
uint64_t base_seed() {
  const char* s = std::getenv("KDSM_TEST_SEED");
  return s ? std::strtoull(s, nullptr, 10) : 20261213;
}

std::vector<float> identity_transforms(uint32_t poses, uint32_t joints) {
  std::vector<float> t;
  for (uint32_t i = 0; i < poses * joints; ++i) {
    t.insert(t.end(), {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0});
  }
  return t;
}

std::vector<float> run_cpu(const LbsRig& rig, std::span<const float> t,
                           std::span<const uint32_t> indices = {}) {
  auto kernel = kernels::make_lbs_cpu();
  kernel->set_rig(rig);
  const size_t i_count = indices.empty() ? rig.rest.size() / 3 : indices.size();
  std::vector<float> out(t.size() / (rig.num_joints * 12) * i_count * 3, kNaN);
  kernel->run(t, indices, out);
  return out;
}

// ---- CPU oracle, analytic cases ------------------------------------------------------

TEST(LbsCpu, IdentityTransformsReturnTheRestPositions) {
  const test::RandomRig r = test::random_rig(1000, 4, 10, base_seed());
  const std::vector<float> out = run_cpu(r.rig(), identity_transforms(3, 10));
  for (size_t b = 0; b < 3; ++b) {
    for (size_t i = 0; i < r.rest.size(); ++i) {
      // Σw = 1 only to float round-off (a few ulps), so positions agree to ~1e-7 m.
      ASSERT_NEAR(out[b * r.rest.size() + i], r.rest[i], 1e-6f) << "pose " << b << " i " << i;
    }
  }
}

TEST(LbsCpu, OneRigidTransformMovesEveryVertexRigidly) {
  const test::RandomRig r = test::random_rig(500, 4, 6, base_seed() + 1);
  const Eigen::Matrix3d rot =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Eigen::Vector3d shift(0.3, -0.2, 0.5);
  std::vector<float> t;
  for (int j = 0; j < 6; ++j) {
    for (int row = 0; row < 3; ++row) {
      for (int c = 0; c < 3; ++c) t.push_back(float(rot(row, c)));
      t.push_back(float(shift[row]));
    }
  }
  const std::vector<float> out = run_cpu(r.rig(), t);
  for (size_t v = 0; v < 500; ++v) {
    const Eigen::Vector3d x(r.rest[3 * v], r.rest[3 * v + 1], r.rest[3 * v + 2]);
    const Eigen::Vector3d expected = rot * x + shift;
    for (int c = 0; c < 3; ++c) ASSERT_NEAR(out[3 * v + c], expected[c], 2e-6) << v;
  }
  // Rigid: pairwise distances are kept.
  for (size_t v = 1; v < 500; ++v) {
    const Eigen::Vector3f a(&r.rest[3 * (v - 1)]), b(&r.rest[3 * v]);
    const Eigen::Vector3f pa(&out[3 * (v - 1)]), pb(&out[3 * v]);
    ASSERT_NEAR((a - b).norm(), (pa - pb).norm(), 4e-6f);
  }
}

TEST(LbsCpu, TwoJointBlendIsTheWeightedSumOfTheTransformedPoints) {
  const std::vector<float> rest = {0.1f, 0.2f, 0.3f};
  const std::vector<uint32_t> joints = {0, 1};
  const std::vector<float> weights = {0.25f, 0.75f};
  // Joint 0 translates by +x, joint 1 rotates 90° about z.
  const std::vector<float> t = {1, 0, 0, 1, 0, 1, 0, 0, 0, 0, 1, 0,
                                0, -1, 0, 0, 1, 0, 0, 0, 0, 0, 1, 0};
  const std::vector<float> out = run_cpu(LbsRig{rest, joints, weights, 2, 2}, t);
  const float expected[3] = {0.25f * (0.1f + 1) + 0.75f * -0.2f, 0.25f * 0.2f + 0.75f * 0.1f,
                             0.3f};
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(out[c], expected[c], 1e-7f);
}

TEST(LbsCpu, IndexListSkinsOnlyThoseVerticesInOrder) {
  const test::RandomRig r = test::random_rig(2000, 4, 12, base_seed() + 2);
  const std::vector<float> t = test::random_transforms(5, 12, base_seed() + 3);
  const std::vector<uint32_t> indices = {1999, 0, 7, 7, 1234, 64, 65};
  const std::vector<float> full = run_cpu(r.rig(), t);
  const std::vector<float> some = run_cpu(r.rig(), t, indices);
  for (size_t b = 0; b < 5; ++b) {
    for (size_t i = 0; i < indices.size(); ++i) {
      for (int c = 0; c < 3; ++c) {
        ASSERT_EQ(some[(b * indices.size() + i) * 3 + c], full[(b * 2000 + indices[i]) * 3 + c]);
      }
    }
  }
}

// The CPU kernel skins one pose, a few, and lane groups of 4 and 16 poses by different
// code (lbs_cpu.cpp); each pose's bits must not depend on which, nor on its batch.
TEST(LbsCpu, EveryBatchSizeGivesEachPoseTheBitsItGetsAlone) {
  const uint32_t joints = 21, nv = 1537;
  const test::RandomRig r = test::random_rig(nv, 8, joints, base_seed() + 11);
  const std::vector<uint32_t> indices = {1536, 0, 700, 700, 3, 1200};
  for (uint32_t poses : {1u, 2u, 3u, 4u, 5u, 15u, 16u, 17u, 35u}) {
    const std::vector<float> t = test::random_transforms(poses, joints, base_seed() + 100 + poses);
    const std::vector<float> batch = run_cpu(r.rig(), t);
    const std::vector<float> some = run_cpu(r.rig(), t, indices);
    for (uint32_t b = 0; b < poses; ++b) {
      const std::span<const float> one(t.data() + size_t(b) * joints * 12, size_t(joints) * 12);
      const std::vector<float> alone = run_cpu(r.rig(), one);
      for (size_t i = 0; i < alone.size(); ++i) {
        ASSERT_EQ(std::bit_cast<uint32_t>(batch[size_t(b) * 3 * nv + i]), std::bit_cast<uint32_t>(alone[i]))
            << "pose " << b << " of " << poses << ", coordinate " << i;
      }
      for (size_t i = 0; i < indices.size(); ++i) {
        for (int c = 0; c < 3; ++c) {
          ASSERT_EQ(std::bit_cast<uint32_t>(some[(b * indices.size() + i) * 3 + size_t(c)]),
                    std::bit_cast<uint32_t>(alone[3 * size_t(indices[i]) + size_t(c)]))
              << "pose " << b << " of " << poses << ", listed vertex " << i;
        }
      }
    }
  }
}

TEST(LbsCpu, NormalizeWeightsMakesRowsSumToOne) {
  std::vector<float> w = {2, 2, 0, 0, 0, 0, -1, kNaN, 1};
  kernels::normalize_lbs_weights(w, 3);
  EXPECT_FLOAT_EQ(w[0], 0.5f);
  EXPECT_FLOAT_EQ(w[1], 0.5f);
  EXPECT_FLOAT_EQ(w[3], 1.0f);  // an all-zero row goes to its first influence
  EXPECT_FLOAT_EQ(w[6], 0.0f);  // negative and NaN clamp to 0
  EXPECT_FLOAT_EQ(w[7], 0.0f);
  EXPECT_FLOAT_EQ(w[8], 1.0f);
}

// ---- Input checks: weights that do not sum to 1 are rejected, not renormalised -------

void expect_input_error(const LbsRig& rig, const std::string& needle) {
  auto kernel = kernels::make_lbs_cpu();
  try {
    kernel->set_rig(rig);
    FAIL() << "accepted a bad rig; expected an error mentioning '" << needle << "'";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInput);
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(LbsInput, RejectsWeightsNotSummingToOneNamingTheVertex) {
  test::RandomRig r = test::random_rig(10, 2, 4, base_seed());
  r.weights[2 * 7] *= 0.9f;
  expect_input_error(r.rig(), "vertex 7");
}

TEST(LbsInput, RejectsBadJointsWeightsAndShapes) {
  test::RandomRig r = test::random_rig(10, 2, 4, base_seed());
  test::RandomRig bad = r;
  bad.joints[5] = 4;
  expect_input_error(bad.rig(), "joint 4");
  bad = r;
  bad.weights[3] = kNaN;
  expect_input_error(bad.rig(), "finite");
  bad = r;
  bad.rest[4] = INFINITY;
  expect_input_error(bad.rig(), "not finite");
  bad = r;
  bad.weights.pop_back();
  expect_input_error(bad.rig(), "#V×K");
  bad = r;
  bad.influences = 9;
  expect_input_error(bad.rig(), "K = 9");
}

TEST(LbsInput, RejectsBadBatches) {
  const test::RandomRig r = test::random_rig(10, 2, 4, base_seed());
  auto kernel = kernels::make_lbs_cpu();
  kernel->set_rig(r.rig());
  std::vector<float> t = test::random_transforms(2, 4, 1);
  std::vector<float> out(2 * 10 * 3);
  EXPECT_NO_THROW(kernel->run(t, {}, out));
  std::vector<float> short_out(out.size() - 1);
  EXPECT_THROW(kernel->run(t, {}, short_out), Error);
  std::vector<float> ragged(t.begin(), t.end() - 1);
  EXPECT_THROW(kernel->run(ragged, {}, out), Error);
  const std::vector<uint32_t> far = {10};
  std::vector<float> one(2 * 3);
  EXPECT_THROW(kernel->run(t, far, one), Error);
  t[13] = kNaN;
  EXPECT_THROW(kernel->run(t, {}, out), Error);
}

// ---- CPU vs Vulkan ---------------------------------------------------------------------

struct Case {
  uint32_t vertices, poses, influences;
};

class LbsConformance : public ::testing::TestWithParam<Case> {
 protected:
  void SetUp() override { KDSM_REQUIRE_VULKAN(); }
  void TearDown() override { test::expect_no_validation_messages(); }
};

// Runs both backends on the same batch with poisoned outputs; returns the comparison.
kernels::LbsComparison compare_backends(const test::RandomRig& r, std::span<const float> t,
                                        std::span<const uint32_t> indices,
                                        kernels::LbsKernel& vk_kernel) {
  const size_t i_count = indices.empty() ? r.rest.size() / 3 : indices.size();
  const size_t n = t.size() / (r.num_joints * 12) * i_count * 3;
  std::vector<float> cpu(n, kNaN), gpu(n, kNaN);
  auto cpu_kernel = kernels::make_lbs_cpu();
  cpu_kernel->set_rig(r.rig());
  cpu_kernel->run(t, indices, cpu);
  vk_kernel.set_rig(r.rig());
  vk_kernel.run(t, indices, gpu);
  return kernels::compare_lbs(r.rig(), t, indices, gpu, cpu);
}

TEST_P(LbsConformance, MatchesTheCpuOracle) {
  const Case c = GetParam();
  const uint64_t seed = base_seed() ^ (uint64_t(c.vertices) << 20) ^ (c.poses << 8) ^ c.influences;
  const uint32_t joints = 33;
  const test::RandomRig r = test::random_rig(c.vertices, c.influences, joints, seed);
  const std::vector<float> t = test::random_transforms(c.poses, joints, seed + 1);
  auto vk_kernel = kernels::make_lbs_vk();
  const kernels::LbsComparison cmp = compare_backends(r, t, {}, *vk_kernel);
  // Every coordinate written (the NaN poison is gone) and the oracle's bits: both backends
  // round every operation alike (lbs.comp's `precise` fused multiply-adds, lbs_cpu.cpp's
  // written-out ones), so a dataset does not depend on which skinned the KDSM.
  EXPECT_EQ(cmp.non_finite, 0u) << "first unwritten or non-finite coordinate " << cmp.worst;
  EXPECT_EQ(cmp.differing, 0u) << "worst coordinate " << cmp.worst << ", relative error " << cmp.max_rel_error;
  RecordProperty("max_rel_error", std::to_string(cmp.max_rel_error));
  std::printf("V=%u B=%u K=%u seed=%llu: max relative error %.3g\n", c.vertices, c.poses,
              c.influences, (unsigned long long)seed, cmp.max_rel_error);
}

std::vector<Case> grid() {
  std::vector<Case> cases;
  for (uint32_t v : {1u, 63u, 64u, 65u, 10007u, 100000u}) {
    for (uint32_t b : {1u, 7u, 64u}) {
      for (uint32_t k : {1u, 4u, 8u}) cases.push_back({v, b, k});
    }
  }
  return cases;
}

INSTANTIATE_TEST_SUITE_P(Grid, LbsConformance, ::testing::ValuesIn(grid()),
                         [](const ::testing::TestParamInfo<Case>& info) {
                           return "V" + std::to_string(info.param.vertices) + "_B" +
                                  std::to_string(info.param.poses) + "_K" +
                                  std::to_string(info.param.influences);
                         });

class LbsChunking : public ::testing::Test {
 protected:
  void SetUp() override { KDSM_REQUIRE_VULKAN(); }
  void TearDown() override { test::expect_no_validation_messages(); }
};

TEST_F(LbsChunking, BatchLargerThanOneBindingIsSplitTransparently) {
  // 100000 vertices × 120 poses × 12 bytes = 144 MB of output: over lavapipe's 128 MiB.
  const test::RandomRig r = test::random_rig(100000, 4, 20, base_seed() + 10);
  const std::vector<float> t = test::random_transforms(120, 20, base_seed() + 11);
  auto vk_kernel = kernels::make_lbs_vk();
  const kernels::LbsComparison cmp = compare_backends(r, t, {}, *vk_kernel);
  EXPECT_EQ(cmp.non_finite, 0u);
  EXPECT_EQ(cmp.differing, 0u);
  const auto range = vk::Context::shared().properties().max_storage_buffer_range;
  if (100000ull * 120 * 12 > range) {
    EXPECT_GT(kernels::lbs_vk_stats(*vk_kernel).dispatches, 1u);
  }
}

TEST_F(LbsChunking, SmallBindingLimitsSplitPosesVerticesAndSubmits) {
  const test::RandomRig r = test::random_rig(1000, 4, 9, base_seed() + 12);
  const std::vector<float> t = test::random_transforms(10, 9, base_seed() + 13);
  struct Limits {
    uint64_t binding, slab;
  };
  // One pose is 12000 bytes: a 4 KiB binding splits vertices, 64 KiB splits poses,
  // a 30000-byte slab splits the batch over several submits.
  for (const Limits limits : {Limits{4096, 0}, Limits{65536, 0}, Limits{65536, 30000}}) {
    kernels::LbsVkOptions options;
    options.max_binding_bytes = limits.binding;
    options.max_slab_bytes = limits.slab;
    auto vk_kernel = kernels::make_lbs_vk(options);
    const kernels::LbsComparison cmp = compare_backends(r, t, {}, *vk_kernel);
    EXPECT_EQ(cmp.non_finite, 0u) << limits.binding;
    EXPECT_EQ(cmp.differing, 0u) << limits.binding;
    const kernels::LbsVkStats stats = kernels::lbs_vk_stats(*vk_kernel);
    EXPECT_GT(stats.dispatches, 1u) << limits.binding;
    if (limits.slab) {
      EXPECT_GE(stats.submits, 4u);
    }
  }
}

TEST_F(LbsChunking, IndexListMatchesTheCpuOracle) {
  const test::RandomRig r = test::random_rig(5000, 8, 40, base_seed() + 14);
  const std::vector<float> t = test::random_transforms(9, 40, base_seed() + 15);
  std::mt19937 rng{uint32_t(base_seed())};
  std::vector<uint32_t> indices(777);
  for (uint32_t& i : indices) i = rng() % 5000;
  auto vk_kernel = kernels::make_lbs_vk();
  const kernels::LbsComparison cmp = compare_backends(r, t, indices, *vk_kernel);
  EXPECT_EQ(cmp.non_finite, 0u);
  EXPECT_EQ(cmp.differing, 0u);
}

TEST_F(LbsChunking, KernelIsReusedAcrossRigsAndBatches) {
  auto vk_kernel = kernels::make_lbs_vk();
  for (uint32_t round = 0; round < 3; ++round) {
    const uint32_t k = 1 + round * 3;
    const test::RandomRig r = test::random_rig(3000 + round * 500, k, 15, base_seed() + 20 + round);
    const std::vector<float> t = test::random_transforms(5 + round, 15, base_seed() + 30 + round);
    const kernels::LbsComparison cmp = compare_backends(r, t, {}, *vk_kernel);
    EXPECT_EQ(cmp.non_finite, 0u);
    EXPECT_EQ(cmp.differing, 0u);
  }
}

// The tally (kernel_tally.h) counts each run and, on Vulkan, exactly what the runs moved:
// the transforms up and the outputs down. The rig's upload is set-up and not counted.
TEST_F(LbsChunking, TallyCountsRunsAndTheBytesTheyMove) {
  const test::RandomRig r = test::random_rig(2000, 4, 10, base_seed() + 40);
  const std::vector<float> t = test::random_transforms(3, 10, base_seed() + 41);
  auto vk_kernel = kernels::make_lbs_vk();
  vk_kernel->set_rig(r.rig());
  EXPECT_EQ(vk_kernel->tally().runs, 0u);
  EXPECT_EQ(vk_kernel->tally().bytes_up, 0u);
  std::vector<float> out(3 * 2000 * 3, kNaN);
  uint64_t submits = 0;
  for (int i = 0; i < 2; ++i) {
    vk_kernel->run(t, {}, out);
    submits += kernels::lbs_vk_stats(*vk_kernel).submits;
  }
  const kernels::KernelTally& k = vk_kernel->tally();
  EXPECT_EQ(k.runs, 2u);
  EXPECT_EQ(k.bytes_up, 2 * t.size() * sizeof(float));
  EXPECT_EQ(k.bytes_down, 2 * out.size() * sizeof(float));
  EXPECT_EQ(k.submits, submits);
  EXPECT_GT(k.host_ms, 0.0);
  auto cpu_kernel = kernels::make_lbs_cpu();
  cpu_kernel->set_rig(r.rig());
  cpu_kernel->run(t, {}, out);
  EXPECT_EQ(cpu_kernel->tally().runs, 1u);
  EXPECT_EQ(cpu_kernel->tally().bytes_up + cpu_kernel->tally().bytes_down + cpu_kernel->tally().submits, 0u);
}

// run_kept leaves the batch on the device and read_rows fetches rows of it: the CPU oracle's
// bits at random rows of random poses (the output poisoned), only those rows' bytes moved,
// and the rows of the last run, not an earlier one's.
TEST_F(LbsChunking, KeptOutputReadsBackTheRowsAskedForAndNothingElse) {
  const uint32_t nv = 6000, nj = 12, poses = 5;
  const test::RandomRig r = test::random_rig(nv, 4, nj, base_seed() + 50);
  auto vk_kernel = kernels::make_lbs_vk();
  vk_kernel->set_rig(r.rig());
  EXPECT_TRUE(vk_kernel->keeps(poses));
  EXPECT_FALSE(vk_kernel->keeps(0));
  std::mt19937 rng{uint32_t(base_seed() + 51)};
  for (int round = 0; round < 2; ++round) {
    const std::vector<float> t = test::random_transforms(poses, nj, base_seed() + 52 + uint64_t(round));
    const std::vector<float> cpu = run_cpu(r.rig(), t);
    const kernels::KernelTally before = vk_kernel->tally(), read_before = vk_kernel->read_tally();
    vk_kernel->run_kept(t);
    ASSERT_NE(vk_kernel->device_output(), nullptr);
    EXPECT_EQ(vk_kernel->tally().bytes_down, before.bytes_down) << "run_kept read something back";
    std::vector<uint32_t> rows(997);
    for (uint32_t& row : rows) row = uint32_t(rng() % (poses * nv));
    std::vector<float> got(3 * rows.size(), kNaN);
    vk_kernel->read_rows(rows, got);
    for (size_t k = 0; k < rows.size(); ++k) {
      for (size_t a = 0; a < 3; ++a) {
        ASSERT_EQ(std::bit_cast<uint32_t>(got[3 * k + a]), std::bit_cast<uint32_t>(cpu[3 * size_t(rows[k]) + a]))
            << "round " << round << ", row " << rows[k];
      }
    }
    const kernels::KernelTally moved = vk_kernel->tally() - before, read = vk_kernel->read_tally() - read_before;
    EXPECT_EQ(moved.runs, 1u);
    EXPECT_EQ(moved.bytes_up, t.size() * 4);
    EXPECT_EQ(moved.bytes_down, 0u);
    EXPECT_EQ(read.runs, 1u);
    EXPECT_EQ(read.submits, 1u);
    EXPECT_EQ(read.bytes_up, rows.size() * 4);
    EXPECT_EQ(read.bytes_down, got.size() * 4);
  }
  const std::vector<uint32_t> past = {poses * nv};
  std::vector<float> one(3);
  EXPECT_THROW(vk_kernel->read_rows(past, one), Error);
  auto cpu_kernel = kernels::make_lbs_cpu();
  cpu_kernel->set_rig(r.rig());
  EXPECT_FALSE(cpu_kernel->keeps(poses));
  EXPECT_THROW(cpu_kernel->run_kept(test::random_transforms(poses, nj, base_seed() + 60)), Error);
  // A batch too large for one binding is not kept (the caller reads it back whole).
  kernels::LbsVkOptions small;
  small.max_binding_bytes = 65536;
  auto limited = kernels::make_lbs_vk(small);
  limited->set_rig(r.rig());
  EXPECT_FALSE(limited->keeps(poses));
}

// ---- Backend choice ----------------------------------------------------------------

TEST(LbsBackend, CpuAndAutoAlwaysGiveAWorkingKernel) {
  for (auto backend : {kernels::Backend::kCpu, kernels::Backend::kAuto}) {
    kernels::KernelOptions options;
    options.backend = backend;
    kernels::Kernels k = kernels::make_kernels(options);
    ASSERT_TRUE(k.lbs);
    const test::RandomRig r = test::random_rig(100, 4, 5, base_seed());
    const std::vector<float> t = test::random_transforms(2, 5, base_seed());
    std::vector<float> out(2 * 100 * 3, kNaN), ref(out.size());
    k.lbs->set_rig(r.rig());
    k.lbs->run(t, {}, out);
    kernels::lbs_cpu(r.rig(), t, {}, ref);
    const kernels::LbsComparison cmp = kernels::compare_lbs(r.rig(), t, {}, out, ref);
    EXPECT_EQ(cmp.non_finite, 0u);
    EXPECT_EQ(cmp.differing, 0u);
  }
}

TEST(LbsBackend, AutoUsesTheCpuPathWhenTheOnlyDeviceIsACpu) {
  KDSM_REQUIRE_VULKAN();
  vk::Context* context = vk::Context::try_shared(nullptr);
  if (!context->is_cpu()) GTEST_SKIP() << "needs a CPU Vulkan device (lavapipe), not " << context->properties().name;
  kernels::Kernels k = kernels::make_kernels({});
  EXPECT_EQ(k.backend, kernels::Backend::kCpu);
  EXPECT_EQ(k.lbs->backend_name(), "cpu");
}

TEST(LbsBackend, ParseBackendRejectsUnknownNames) {
  EXPECT_EQ(kernels::parse_backend("vulkan"), kernels::Backend::kVulkan);
  EXPECT_THROW(kernels::parse_backend("cuda"), Error);
}

}  // namespace
}  // namespace kdsm
