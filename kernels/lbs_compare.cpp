// compare_lbs (lbs.h): the error measure the LBS conformance tests and `kdsm lbs --check`
// report.
#include <cmath>
#include <cstring>

#include "kernels/lbs.h"

namespace kdsm::kernels {

LbsComparison compare_lbs(const LbsRig& rig, std::span<const float> transforms,
                          std::span<const uint32_t> indices, std::span<const float> a,
                          std::span<const float> b) {
  const size_t k_count = rig.influences;
  const size_t per_pose = size_t(rig.num_joints) * 12;
  const size_t b_count = transforms.size() / per_pose;
  const size_t i_count = indices.empty() ? rig.rest.size() / 3 : indices.size();
  LbsComparison result;
  for (size_t pose = 0; pose < b_count; ++pose) {
    const float* t = transforms.data() + pose * per_pose;
    for (size_t i = 0; i < i_count; ++i) {
      const size_t v = indices.empty() ? i : indices[i];
      const double x[4] = {rig.rest[3 * v], rig.rest[3 * v + 1], rig.rest[3 * v + 2], 1.0};
      for (int c = 0; c < 3; ++c) {
        double scale = 0.0;
        for (size_t k = 0; k < k_count; ++k) {
          if (rig.joints[v * k_count + k] >= rig.num_joints) continue;  // a zero-weight slot
          const float* tj = t + size_t(rig.joints[v * k_count + k]) * 12 + 4 * c;
          double terms = 0.0;
          for (int d = 0; d < 4; ++d) terms += std::abs(double(tj[d]) * x[d]);
          scale += rig.weights[v * k_count + k] * terms;
        }
        const size_t flat = (pose * i_count + i) * 3 + size_t(c);
        if (!std::isfinite(a[flat]) || !std::isfinite(b[flat])) {
          if (result.non_finite++ == 0) result.worst = flat;
          result.max_rel_error = INFINITY;
          continue;
        }
        result.differing += std::memcmp(&a[flat], &b[flat], sizeof(float)) != 0;
        const double err = std::abs(double(a[flat]) - double(b[flat])) /
                           std::max(scale, 1e-30);
        if (err > result.max_rel_error) {
          result.max_rel_error = err;
          result.worst = flat;
        }
      }
    }
  }
  return result;
}

}  // namespace kdsm::kernels
