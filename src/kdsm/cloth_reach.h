#pragma once
// How far from the body the cloth reaches (issue 20, item 1): the KDSM holds the cloth only
// where its thickness δ reaches, so a user with ground truth in hand chooses δ from it.
// `kdsm build --fit-gt DIR` takes δ = the largest distance below + a margin.
#include <cstddef>
#include <functional>
#include <span>
#include <vector>

#include "body/body.h"
#include "kernels/kernels.h"

namespace kdsm::build {

struct ClothReach {
  double max = 0, p99 = 0, p50 = 0;  // metres, over every vertex·pose
  size_t pose = 0, vertex = 0;       // where the max is
  size_t poses = 0, vertices = 0;    // what was measured
};

// Each ground-truth cloth vertex's distance to the body's surface in its own pose (the body
// skinned with its own weights on the kernels' backend). gt: poses.size() × vertices × 3,
// metres, pose by pose through next_pose(p) (so a large gt.npy is read a row at a time).
// progress(p) after each pose.
ClothReach cloth_reach(const body::Body& body, std::span<const body::Pose> poses, size_t vertices,
                       const std::function<std::vector<float>(size_t)>& next_pose, const kernels::Kernels& kernels,
                       const std::function<void(size_t)>& progress = {});

}  // namespace kdsm::build
