// The cloth's distance from the body (cloth_reach.h).
#include "kdsm/cloth_reach.h"

#include <algorithm>
#include <cmath>

#include "base/error.h"
#include "body/closest_point.h"
#include "embed/method2.h"

namespace kdsm::build {

ClothReach cloth_reach(const body::Body& body, std::span<const body::Pose> poses, size_t vertices,
                       const std::function<std::vector<float>(size_t)>& next_pose, const kernels::Kernels& kernels,
                       const std::function<void(size_t)>& progress) {
  ClothReach r;
  r.poses = poses.size();
  r.vertices = vertices;
  embed::BodyPoser poser(body, kernels);
  std::vector<float> all;  // every distance, for the quantiles
  all.reserve(poses.size() * vertices);
  for (size_t p = 0; p < poses.size(); ++p) {
    const std::vector<float> posed = poser(poses[p]);
    const std::vector<float> gt = next_pose(p);
    if (gt.size() != 3 * vertices) {
      throw Error("fit", ErrorKind::kInput, "pose " + std::to_string(p) + " has " + std::to_string(gt.size() / 3) +
                                                " cloth vertices, not " + std::to_string(vertices));
    }
    const body::ClosestPointQuery query(posed, body.mesh.triangles);
    for (size_t v = 0; v < vertices; ++v) {
      const Eigen::Vector3d x(gt[3 * v], gt[3 * v + 1], gt[3 * v + 2]);
      if (!x.allFinite()) {
        throw Error("fit", ErrorKind::kInput, "pose " + std::to_string(p) + " vertex " + std::to_string(v) + " is not finite");
      }
      const double d = (query.closest(x).point - x).norm();
      all.push_back(float(d));
      if (d > r.max) {
        r.max = d;
        r.pose = p;
        r.vertex = v;
      }
    }
    if (progress) progress(p);
  }
  if (all.empty()) return r;
  auto quantile = [&](double q) {
    const size_t k = std::min(all.size() - 1, size_t(std::floor(q * double(all.size() - 1))));
    std::nth_element(all.begin(), all.begin() + long(k), all.end());
    return double(all[k]);
  };
  r.p50 = quantile(0.5);
  r.p99 = quantile(0.99);
  return r;
}

}  // namespace kdsm::build
