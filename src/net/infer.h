#pragma once
// Inference back to world space (paper §7 "Network Inference"; DESIGN.md §9). From one
// pose's predicted images:
//   KDSM targets (hybrid, method1, method2): d̂ read at each cloth vertex's pixel
//     (cloth/pixel_image.h), û^m = u^{m_o} + d̂, embedded in the rest KDSM (the deepest
//     candidate; outside every tet, the nearest tet with clamped barycentrics — counted),
//     then only the parent tets' vertices are skinned to the pose and û(θ) = Σ λ v(θ).
//   the body-surface baseline (uvn, Jin et al.): the offsets read at the vertices, applied
//     at each vertex's anchor on the body skinned to the pose (embed/method2.h).
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "body/skeleton.h"
#include "cloth/pixel_map.h"
#include "embed/method2.h"
#include "kernels/kernels.h"
#include "net/network.h"
#include "net/training_data.h"

namespace kdsm::net {

struct InferStats {
  size_t clamped = 0;         // vertices of û^m outside every rest tet (KDSM targets)
  size_t skinned_vertices = 0;  // KDSM vertices skinned for the pose
};

class ClothDecoder {
 public:
  // world must outlive the decoder. target: hybrid, method1, method2 (KDSM) or uvn.
  // kernels: one backend's; for KDSM targets its point-in-tet kernel takes the rest KDSM
  // and its LBS kernel the KDSM's rig (both set here, once), for uvn a kernel of
  // kernels.make_lbs the body's. kernels must outlive the decoder and serve no other.
  ClothDecoder(const DatasetWorld& world, uint32_t resolution, const std::string& target,
               kernels::Kernels& kernels);

  bool body_surface() const { return body_surface_; }
  const cloth::PixelMap& pixel_map() const { return map_; }
  // The coverage it decodes with: the world's mask.npy, or where the world has none the
  // same rule computed from the rest cloth (cloth::coverage_mask). Training's loss reads
  // only these pixels, so a vertex at the silhouette reads only its covered neighbours.
  // Throws kInput when mask.npy's resolution is not the model's.
  const std::vector<uint8_t>& mask() const { return mask_; }
  // image: 6×R×R channel-major → the values at the cloth vertices, #V×3, read over the
  // covered pixels only.
  std::vector<float> decode(std::span<const float> image) const;
  // The cloth in `pose`, #V×3 metres, from the values at the vertices (d̂ or offsets).
  std::vector<float> cloth(std::span<const float> values, const body::Pose& pose, InferStats* stats = nullptr);
  // The same for B frames at once (values[b] for poses[b]; stats: B entries or null): one
  // batched rest embedding and one LBS run of the union of the frames' parent-tet vertices,
  // so a Vulkan backend submits per batch, not per frame. Each frame's cloth is cloth()'s.
  std::vector<std::vector<float>> cloth_batch(std::span<const std::vector<float>> values,
                                              std::span<const body::Pose> poses, InferStats* stats = nullptr);
  // Where its stages ran, over its calls so far (kernel_tally.h): the pixel read (CPU), the
  // rest embedding (point-in-tet) and parent-tet skinning (LBS) or, for uvn, the body's
  // skinning (LBS) on the kernels' backend, and the host work that puts û(θ) together.
  std::vector<kernels::StageTally> stages() const;

 private:
  const DatasetWorld& world_;
  bool body_surface_ = false;
  cloth::PixelMap map_;
  std::vector<uint8_t> mask_;  // the pixels the network was trained on (2×R×R)
  kernels::PointInTetKernel& kernel_;
  kernels::LbsKernel& lbs_;
  std::optional<embed::BodyPoser> body_;  // uvn targets: skins region_'s vertices
  embed::AnchorRegion region_;
  std::string backend_;  // "vulkan" or "cpu"
  mutable kernels::KernelTally decode_;
  kernels::KernelTally assemble_;
  // The shared kernels' tallies when this decoder set them up: stages() counts from here.
  kernels::KernelTally query0_, lbs0_;
};

// The whole path from poses: the network inputs (dataset::network_input), the forward pass
// on the kernels' backend (batches of up to 64), decoding, and the cloth in each pose.
class ClothPredictor {
 public:
  // network: a trained model; its info "target" picks the decoding. world and kernels
  // must outlive the predictor.
  ClothPredictor(const Network& network, const DatasetWorld& world, kernels::Kernels& kernels);
  const std::string& target() const { return target_; }
  // Images of the poses: poses.size() × 6×R×R.
  std::vector<float> images(std::span<const body::Pose> poses);
  // The cloth (#V×3 each) in every pose; stats (optional) one per pose.
  std::vector<std::vector<float>> predict(std::span<const body::Pose> poses, std::vector<InferStats>* stats = nullptr);
  ClothDecoder& decoder() { return decoder_; }
  // The body mesh in `pose` (#B×3), skinned on the predictor's backend.
  std::vector<float> body(const body::Pose& pose) { return body_(pose); }
  double forward_ms() const { return forward_ms_; }  // summed over the calls so far
  // The forward pass (transpose convolutions) on the kernels' backend, the decoder's stages
  // and the body's skinning for body(): over the calls so far (kernel_tally.h).
  std::vector<kernels::StageTally> stages() const;

 private:
  const DatasetWorld& world_;
  kernels::Kernels& kernels_;
  std::string target_;
  uint32_t resolution_;
  ClothDecoder decoder_;
  embed::BodyPoser body_;
  double forward_ms_ = 0;
  kernels::KernelTally conv0_;  // the conv kernel's tally when this predictor set it up
};

}  // namespace kdsm::net
