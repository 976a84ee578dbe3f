// CPU backend of the batched LBS (lbs.h): the oracle the Vulkan kernel is checked against.
//
// Per (pose, vertex) the blended matrix M = Σ_i w_i T_{j_i} (3×4) is formed and applied to
// the rest position, as lbs.comp does, in float, with the same roundings: each term of M
// added as M ← M + w_i·T (a product, then a sum), each coordinate
// ((M_c0·x + M_c1·y) + M_c2·z) + M_c3. This file is compiled with -ffp-contract=off, so the
// compiler fuses no multiply-add, and the shader's expressions are `precise`: both backends
// give the same bits, and a dataset does not depend on which backend skinned the KDSM.
// (Fused multiply-adds on both sides do not: lavapipe did not round a `precise` fma() as one
// operation, and half the coordinates of a test batch differed in their last bits.) To let the compiler use full SIMD
// registers without gathers, the pose loop is innermost: the transforms are copied once
// per call into [J][12][B'] order (B' = B rounded up to the lane width: 16 poses, or 4 for
// smaller batches; zero padded; one pose has its own loop, below), so M's 12 entries for a
// lane group of poses are 12 unit-stride vector accumulations per influence.
// Vertices are split into blocks across OpenMP threads; inside a block the loop runs
// pose group by pose group, so one group's transforms (J×12×width floats) stay in L1
// while the block's output rows of those poses are filled.
#include <immintrin.h>
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <vector>

#include "kernels/lbs.h"

namespace kdsm::kernels {

namespace {

// The skinning of `b_count` poses with the pose loop `Lanes` wide: one instantiation per
// width, so a call with a single pose does not compute fifteen zero-padded ones.
template <size_t Lanes>
void lbs_lanes(const LbsRig& rig, std::span<const float> transforms, std::span<const uint32_t> indices,
               std::span<float> out) {
  constexpr size_t kBlock = 256;
  const size_t k_count = rig.influences;
  const size_t j_count = rig.num_joints;
  const size_t per_pose = j_count * 12;
  const size_t b_count = transforms.size() / per_pose;
  const size_t b_padded = (b_count + Lanes - 1) / Lanes * Lanes;
  const size_t i_count = indices.empty() ? rig.rest.size() / 3 : indices.size();

  // [J][12][B'] copy of the transforms.
  std::vector<float> by_pose(j_count * 12 * b_padded, 0.0f);
  for (size_t b = 0; b < b_count; ++b) {
    for (size_t e = 0; e < per_pose; ++e) by_pose[e * b_padded + b] = transforms[b * per_pose + e];
  }

  const float* rest = rig.rest.data();
  const uint32_t* joints = rig.joints.data();
  const float* weights = rig.weights.data();
  const float* t_all = by_pose.data();
  const uint32_t* idx = indices.empty() ? nullptr : indices.data();
  float* dst = out.data();
  const size_t row = i_count * 3;  // floats per pose in the output
  const auto n_blocks = int64_t((i_count + kBlock - 1) / kBlock);

#pragma omp parallel for schedule(static)
  for (int64_t blk = 0; blk < n_blocks; ++blk) {
    const size_t i0 = size_t(blk) * kBlock;
    const size_t i1 = std::min(i_count, i0 + kBlock);
    for (size_t b0 = 0; b0 < b_count; b0 += Lanes) {
      const size_t lanes = std::min(Lanes, b_count - b0);
      for (size_t i = i0; i < i1; ++i) {
        const size_t v = idx ? idx[i] : i;
        float m[12][Lanes] = {};
        for (size_t k = 0; k < k_count; ++k) {
          const float w = weights[v * k_count + k];
          const float* t = t_all + size_t(joints[v * k_count + k]) * 12 * b_padded + b0;
          for (size_t c = 0; c < 12; ++c) {
#pragma omp simd
            for (size_t l = 0; l < Lanes; ++l) m[c][l] += w * t[c * b_padded + l];
          }
        }
        const float x = rest[3 * v], y = rest[3 * v + 1], z = rest[3 * v + 2];
        float p[3][Lanes];
        for (size_t c = 0; c < 3; ++c) {
#pragma omp simd
          for (size_t l = 0; l < Lanes; ++l) {
            p[c][l] = m[4 * c][l] * x + m[4 * c + 1][l] * y + m[4 * c + 2][l] * z +
                      m[4 * c + 3][l];
          }
        }
        float* o = dst + b0 * row + 3 * i;
        for (size_t l = 0; l < lanes; ++l) {
          o[l * row] = p[0][l];
          o[l * row + 1] = p[1][l];
          o[l * row + 2] = p[2][l];
        }
      }
    }
  }
}

// One pose: the 3×4 blend as three SSE rows [M_c0 M_c1 M_c2 M_c3], each term added as
// row ← row + w·T_row (a product, then a sum, as the lanes above), then a transpose to
// columns so that the coordinates are ((M_c0·x + M_c1·y) + M_c2·z) + M_c3 three at a time.
void lbs_one(const LbsRig& rig, std::span<const float> transforms, std::span<const uint32_t> indices,
             std::span<float> out) {
  const size_t k_count = rig.influences;
  const size_t i_count = indices.empty() ? rig.rest.size() / 3 : indices.size();
  const float* rest = rig.rest.data();
  const uint32_t* joints = rig.joints.data();
  const float* weights = rig.weights.data();
  const float* t_all = transforms.data();
  const uint32_t* idx = indices.empty() ? nullptr : indices.data();
  float* dst = out.data();
#pragma omp parallel for schedule(static, 1024)
  for (int64_t ii = 0; ii < int64_t(i_count); ++ii) {
    const auto i = size_t(ii);
    const size_t v = idx ? idx[i] : i;
    __m128 r0 = _mm_setzero_ps(), r1 = _mm_setzero_ps(), r2 = _mm_setzero_ps();
    for (size_t k = 0; k < k_count; ++k) {
      const __m128 w = _mm_set1_ps(weights[v * k_count + k]);
      const float* t = t_all + size_t(joints[v * k_count + k]) * 12;
      r0 = _mm_add_ps(r0, _mm_mul_ps(w, _mm_loadu_ps(t)));
      r1 = _mm_add_ps(r1, _mm_mul_ps(w, _mm_loadu_ps(t + 4)));
      r2 = _mm_add_ps(r2, _mm_mul_ps(w, _mm_loadu_ps(t + 8)));
    }
    __m128 r3 = _mm_setzero_ps();
    _MM_TRANSPOSE4_PS(r0, r1, r2, r3);  // r0: the rows' first entries, … r3: their last
    const __m128 x = _mm_set1_ps(rest[3 * v]), y = _mm_set1_ps(rest[3 * v + 1]), z = _mm_set1_ps(rest[3 * v + 2]);
    const __m128 p = _mm_add_ps(_mm_add_ps(_mm_add_ps(_mm_mul_ps(r0, x), _mm_mul_ps(r1, y)), _mm_mul_ps(r2, z)), r3);
    alignas(16) float q[4];
    _mm_store_ps(q, p);
    dst[3 * i] = q[0];
    dst[3 * i + 1] = q[1];
    dst[3 * i + 2] = q[2];
  }
}

}  // namespace

void lbs_cpu(const LbsRig& rig, std::span<const float> transforms,
             std::span<const uint32_t> indices, std::span<float> out) {
  // Every width rounds each lane alike (the same products and sums in the same order), so
  // the width changes only how many padded lanes are computed, never a bit of the output.
  const size_t b_count = transforms.size() / (rig.num_joints * 12);
  if (b_count >= 16) lbs_lanes<16>(rig, transforms, indices, out);
  else if (b_count >= 2) lbs_lanes<4>(rig, transforms, indices, out);
  else if (b_count == 1) lbs_one(rig, transforms, indices, out);
}

namespace {

class CpuLbsKernel final : public LbsKernel {
 public:
  std::string_view backend_name() const override { return "cpu"; }

 protected:
  void do_set_rig(const LbsRig& rig) override {
    rest_.assign(rig.rest.begin(), rig.rest.end());
    joints_.assign(rig.joints.begin(), rig.joints.end());
    weights_.assign(rig.weights.begin(), rig.weights.end());
    rig_ = LbsRig{rest_, joints_, weights_, rig.influences, rig.num_joints};
  }

  void do_run(std::span<const float> transforms, std::span<const uint32_t> indices,
              uint32_t /*num_poses*/, std::span<float> out) override {
    const auto start = std::chrono::steady_clock::now();
    lbs_cpu(rig_, transforms, indices, out);
    last_device_ms_ =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
            .count();
  }

 private:
  std::vector<float> rest_;
  std::vector<uint32_t> joints_;
  std::vector<float> weights_;
  LbsRig rig_;
};

}  // namespace

std::unique_ptr<LbsKernel> make_lbs_cpu() { return std::make_unique<CpuLbsKernel>(); }

}  // namespace kdsm::kernels
