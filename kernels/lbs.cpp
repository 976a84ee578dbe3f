// Checks shared by both LBS backends (lbs.h).
#include "kernels/lbs.h"

#include <chrono>
#include <cmath>
#include <string>
#include <vector>

#include "base/error.h"

namespace kdsm::kernels {
namespace {

[[noreturn]] void bad(const std::string& message) {
  throw Error("lbs", ErrorKind::kInput, message);
}

}  // namespace

void normalize_lbs_weights(std::span<float> weights, uint32_t influences) {
  if (influences == 0 || weights.size() % influences != 0) {
    bad("weights size " + std::to_string(weights.size()) + " is not a multiple of K = " +
        std::to_string(influences));
  }
  for (size_t row = 0; row < weights.size(); row += influences) {
    double sum = 0.0;
    for (uint32_t k = 0; k < influences; ++k) {
      float& w = weights[row + k];
      if (!(w > 0.0f)) w = 0.0f;  // also maps NaN to 0
      sum += w;
    }
    if (sum <= 0.0) {
      weights[row] = 1.0f;
      continue;
    }
    for (uint32_t k = 0; k < influences; ++k) weights[row + k] = float(weights[row + k] / sum);
  }
}

void validate_lbs_rig(const LbsRig& rig) {
  const uint32_t k_count = rig.influences;
  if (k_count < 1 || k_count > kLbsMaxInfluences) {
    bad("K = " + std::to_string(k_count) + " influences per vertex; must be 1.." +
        std::to_string(kLbsMaxInfluences));
  }
  if (rig.num_joints == 0) bad("the rig has no joints");
  if (rig.rest.size() % 3 != 0) {
    bad("rest positions have " + std::to_string(rig.rest.size()) +
        " floats, not a multiple of 3");
  }
  const size_t v_count = rig.rest.size() / 3;
  if (v_count > UINT32_MAX / kLbsMaxInfluences) bad("too many vertices");
  if (rig.joints.size() != v_count * k_count || rig.weights.size() != v_count * k_count) {
    bad("influence arrays have " + std::to_string(rig.joints.size()) + " joints and " +
        std::to_string(rig.weights.size()) + " weights; expected #V×K = " +
        std::to_string(v_count) + "×" + std::to_string(k_count));
  }
  for (size_t v = 0; v < v_count; ++v) {
    for (int c = 0; c < 3; ++c) {
      if (!std::isfinite(rig.rest[3 * v + c])) {
        bad("rest position of vertex " + std::to_string(v) + " is not finite");
      }
    }
    double sum = 0.0;
    for (uint32_t k = 0; k < k_count; ++k) {
      const float w = rig.weights[v * k_count + k];
      const uint32_t j = rig.joints[v * k_count + k];
      if (!std::isfinite(w) || w < 0.0f) {
        bad("weight " + std::to_string(k) + " of vertex " + std::to_string(v) + " is " +
            std::to_string(w) + "; weights must be finite and >= 0");
      }
      if (j >= rig.num_joints && w != 0.0f) {
        bad("vertex " + std::to_string(v) + " names joint " + std::to_string(j) +
            " but the rig has " + std::to_string(rig.num_joints) + " joints");
      }
      sum += w;
    }
    if (std::abs(sum - 1.0) > kLbsWeightSumTolerance) {
      bad("weights of vertex " + std::to_string(v) + " sum to " + std::to_string(sum) +
          ", not 1 (tolerance " + std::to_string(kLbsWeightSumTolerance) +
          "); renormalise with normalize_lbs_weights");
    }
  }
}

void LbsKernel::set_rig(const LbsRig& rig) {
  validate_lbs_rig(rig);
  // Joints of zero-weight slots may be anything; both backends read them, so clamp a copy
  // to a valid index rather than trust them.
  std::vector<uint32_t> joints(rig.joints.begin(), rig.joints.end());
  for (uint32_t& j : joints) {
    if (j >= rig.num_joints) j = 0;
  }
  LbsRig checked = rig;
  checked.joints = joints;
  num_vertices_ = uint32_t(rig.rest.size() / 3);
  num_joints_ = rig.num_joints;
  influences_ = rig.influences;
  do_set_rig(checked);
}

size_t LbsKernel::check_transforms(std::span<const float> transforms) const {
  if (num_vertices_ == 0) bad("run() before set_rig()");
  const size_t per_pose = size_t(num_joints_) * 12;
  if (transforms.empty() || transforms.size() % per_pose != 0) {
    bad("transforms have " + std::to_string(transforms.size()) +
        " floats; expected B×J×12 with J = " + std::to_string(num_joints_));
  }
  for (size_t i = 0; i < transforms.size(); ++i) {
    if (!std::isfinite(transforms[i])) {
      bad("transform of pose " + std::to_string(i / per_pose) + ", joint " +
          std::to_string(i % per_pose / 12) + " is not finite");
    }
  }
  const size_t b_count = transforms.size() / per_pose;
  if (b_count > UINT32_MAX) bad("too many poses in one batch");
  return b_count;
}

void LbsKernel::run(std::span<const float> transforms, std::span<const uint32_t> indices,
                    std::span<float> out) {
  const size_t b_count = check_transforms(transforms);
  for (size_t i = 0; i < indices.size(); ++i) {
    if (indices[i] >= num_vertices_) {
      bad("index " + std::to_string(i) + " names vertex " + std::to_string(indices[i]) +
          " but the rig has " + std::to_string(num_vertices_));
    }
  }
  const size_t i_count = indices.empty() ? num_vertices_ : indices.size();
  if (out.size() != b_count * i_count * 3) {
    bad("output has " + std::to_string(out.size()) + " floats; expected B×I×3 = " +
        std::to_string(b_count) + "×" + std::to_string(i_count) + "×3");
  }
  const auto start = std::chrono::steady_clock::now();
  last_rows_ = 0;
  do_run(transforms, indices, uint32_t(b_count), out);
  last_rows_ = b_count * i_count;
  tally_.add_run(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count(),
                 last_device_ms_);
}

void LbsKernel::run_kept(std::span<const float> transforms) {
  const size_t b_count = check_transforms(transforms);
  if (!keeps(b_count)) {
    throw Error("lbs", ErrorKind::kInternal,
                "run_kept(): the " + std::string(backend_name()) + " backend cannot keep " +
                    std::to_string(b_count) + " poses on the device");
  }
  const auto start = std::chrono::steady_clock::now();
  last_rows_ = 0;
  do_run(transforms, {}, uint32_t(b_count), {});
  last_rows_ = b_count * num_vertices_;
  tally_.add_run(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count(),
                 last_device_ms_);
}

void LbsKernel::read_rows(std::span<const uint32_t> rows, std::span<float> out) {
  if (out.size() != 3 * rows.size()) {
    bad("read_rows: " + std::to_string(out.size()) + " output floats for " + std::to_string(rows.size()) + " rows");
  }
  for (size_t k = 0; k < rows.size(); ++k) {
    if (rows[k] >= last_rows_) {
      bad("read_rows: row " + std::to_string(rows[k]) + " of a last run of " + std::to_string(last_rows_) + " rows");
    }
  }
  if (rows.empty()) return;
  const auto start = std::chrono::steady_clock::now();
  last_device_ms_ = 0.0;
  do_read_rows(rows, out);
  read_tally_.add_run(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count(),
                 last_device_ms_);
}

void LbsKernel::do_read_rows(std::span<const uint32_t>, std::span<float>) {
  throw Error("lbs", ErrorKind::kInternal, "read_rows(): the " + std::string(backend_name()) +
                                               " backend keeps no output");
}

}  // namespace kdsm::kernels
