// CPU backend of the batched LBS (lbs.h): the oracle the Vulkan kernel is checked against.
//
// Per (pose, vertex) the blended matrix M = Σ_i w_i T_{j_i} (3×4) is formed and applied to
// the rest position, exactly as lbs.comp does, in float. Vertices are split into blocks
// across OpenMP threads; inside a block the loop runs pose by pose so one pose's
// transforms (J×48 bytes) and the block's influences stay in L1 while the block's output
// rows for that pose are written contiguously.
#include <omp.h>

#include <chrono>
#include <vector>

#include "lbs.h"

namespace kdsm::kernels {

void lbs_cpu(const LbsRig& rig, std::span<const float> transforms,
             std::span<const uint32_t> indices, std::span<float> out) {
  const size_t k_count = rig.influences;
  const size_t per_pose = size_t(rig.num_joints) * 12;
  const size_t b_count = transforms.size() / per_pose;
  const size_t i_count = indices.empty() ? rig.rest.size() / 3 : indices.size();
  constexpr size_t kBlock = 512;
  const auto n_blocks = int64_t((i_count + kBlock - 1) / kBlock);

  const float* rest = rig.rest.data();
  const uint32_t* joints = rig.joints.data();
  const float* weights = rig.weights.data();
  const float* all_t = transforms.data();
  const uint32_t* idx = indices.empty() ? nullptr : indices.data();
  float* dst = out.data();

#pragma omp parallel for schedule(static)
  for (int64_t blk = 0; blk < n_blocks; ++blk) {
    const size_t i0 = size_t(blk) * kBlock;
    const size_t i1 = std::min(i_count, i0 + kBlock);
    for (size_t b = 0; b < b_count; ++b) {
      const float* t = all_t + b * per_pose;
      float* row = dst + b * i_count * 3;
      for (size_t i = i0; i < i1; ++i) {
        const size_t v = idx ? idx[i] : i;
        float m[12] = {};
        for (size_t k = 0; k < k_count; ++k) {
          const float w = weights[v * k_count + k];
          const float* tj = t + size_t(joints[v * k_count + k]) * 12;
          for (int c = 0; c < 12; ++c) m[c] += w * tj[c];
        }
        const float x = rest[3 * v], y = rest[3 * v + 1], z = rest[3 * v + 2];
        row[3 * i + 0] = m[0] * x + m[1] * y + m[2] * z + m[3];
        row[3 * i + 1] = m[4] * x + m[5] * y + m[6] * z + m[7];
        row[3 * i + 2] = m[8] * x + m[9] * y + m[10] * z + m[11];
      }
    }
  }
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
