#pragma once
// Method 2's frames on a device (paper §6; embed/method2.h, the CPU oracle): for every
// anchor p of a batch of poses, on the body posed as B,
//
//   N   the area-weighted vertex normals of its triangle's corners, each normalised, blended
//       by its barycentrics and normalised (the triangle's own normal where they cancel);
//   U   the triangle's tangent rule (α e1 + β e2) / det over the posed edges (det = 0: e1),
//       made orthogonal to N and normalised; V = N × U;
//   a   its point Σ bₖ vₖ;
//   o   = [U V N]ᵀ (x − a): the offset of its ground-truth vertex x;
//   u^m = a⁰ + [U V N]⁰ o: the offset applied in the rest frames.
//
// In double, each operation in the CPU's order (embed/method2.cpp, Eigen's evaluation of the
// same expressions), so a device with doubles in shaders gives the CPU's offsets and u^m bit
// for bit (tests/test_uvn.cpp). There is no CPU backend: the host stage is Method 2 itself;
// Kernels::make_uvn is empty on the CPU and on a device without doubles.
#include <cstdint>
#include <memory>
#include <span>
#include <string_view>

#include "kernels/kernel_tally.h"
#include "kernels/point_in_tet.h"  // BatchVertices

namespace kdsm::kernels {

// The body part the anchors' frames read and the anchors on it: constant across poses.
struct UvnRig {
  std::span<const uint32_t> triangles;        // #F×3 over num_vertices body vertices
  uint32_t num_vertices = 0;
  std::span<const uint32_t> anchor_triangle;  // #P, < #F
  std::span<const float> anchor_bary;         // #P×3
  std::span<const double> tangent_rule;       // #P×3 {α, β, det} of the anchor's triangle
  std::span<const double> rest_frames;        // #P×12: a⁰, then U⁰, V⁰, N⁰
};

class UvnKernel {
 public:
  virtual ~UvnKernel() = default;
  // Checks shapes and indices (kdsm::Error, stage "embed", kInput) and keeps the rig.
  void set_rig(const UvnRig& rig);
  // body: the B poses' posed vertices (B×V×3), on this kernel's device (an LbsKernel's
  // run_kept output) or on the host; points: each pose's #P×3 ground truth, and
  // device_points (empty, or one per pose, null where none): the same points where another
  // kernel left them on the device (PointInTetKernel::device_points), copied there rather
  // than sent up again; offsets: B×P×3 or empty (not read back); um: B×P×3.
  void run(const BatchVertices& body, std::span<const std::span<const float>> points, std::span<float> offsets,
           std::span<float> um, std::span<const DeviceArray* const> device_points = {});
  virtual std::string_view backend_name() const = 0;
  const KernelTally& tally() const { return tally_; }
  uint32_t num_anchors() const { return num_anchors_; }
  uint32_t num_vertices() const { return num_vertices_; }

 protected:
  virtual void do_set_rig(const UvnRig& rig) = 0;
  virtual void do_run(const BatchVertices& body, std::span<const std::span<const float>> points,
                      std::span<float> offsets, std::span<float> um, std::span<const DeviceArray* const> device_points) = 0;
  KernelTally tally_;
  double last_device_ms_ = 0;

 private:
  uint32_t num_anchors_ = 0, num_vertices_ = 0;
};

// The Vulkan backend on the process's device (uvn_vk.cpp; builds with KDSM_VULKAN). Throws
// kdsm::Error (kUnsupported) on a device without doubles in shaders.
std::unique_ptr<UvnKernel> make_uvn_vk();

}  // namespace kdsm::kernels
