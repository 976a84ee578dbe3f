// UvnKernel's checks (uvn.h); the arithmetic is the backends'.
#include "kernels/uvn.h"

#include <chrono>
#include <string>

#include "base/error.h"

namespace kdsm::kernels {
namespace {

[[noreturn]] void bad(const std::string& what) { throw Error("embed", ErrorKind::kInput, "Method 2's frames: " + what); }

}  // namespace

void UvnKernel::set_rig(const UvnRig& rig) {
  const size_t np = rig.anchor_triangle.size(), nf = rig.triangles.size() / 3;
  if (rig.triangles.size() % 3 != 0) bad("the triangle list is not a multiple of 3");
  for (uint32_t v : rig.triangles) {
    if (v >= rig.num_vertices) bad("a triangle names vertex " + std::to_string(v) + " of " + std::to_string(rig.num_vertices));
  }
  if (rig.anchor_bary.size() != 3 * np || rig.tangent_rule.size() != 3 * np || rig.rest_frames.size() != 12 * np) {
    bad("the anchors' barycentrics, tangent rules and rest frames are not #P×3, #P×3, #P×12");
  }
  for (uint32_t t : rig.anchor_triangle) {
    if (t >= nf) bad("an anchor names triangle " + std::to_string(t) + " of " + std::to_string(nf));
  }
  num_anchors_ = 0;
  num_vertices_ = 0;
  do_set_rig(rig);
  num_anchors_ = uint32_t(np);
  num_vertices_ = rig.num_vertices;
}

void UvnKernel::run(const BatchVertices& body, std::span<const std::span<const float>> points,
                    std::span<float> offsets, std::span<float> um, std::span<const DeviceArray* const> device_points) {
  const size_t b = points.size(), np = num_anchors_;
  if (body.floats() != b * size_t(num_vertices_) * 3) bad("the posed body is not B×V×3");
  for (const std::span<const float>& p : points) {
    if (p.size() != 3 * np) bad("a pose's points are not #P×3");
  }
  if (um.size() != 3 * np * b || (!offsets.empty() && offsets.size() != um.size())) bad("the outputs are not B×P×3");
  if (!device_points.empty() && device_points.size() != b) bad("the points on the device are not one per pose");
  for (const DeviceArray* d : device_points) {
    if (d && d->bytes() != 12 * np) bad("a pose's points on the device are not #P×3");
  }
  const auto start = std::chrono::steady_clock::now();
  last_device_ms_ = 0;
  if (b > 0 && np > 0) do_run(body, points, offsets, um, device_points);
  tally_.add_run(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count(),
                 last_device_ms_);
}

}  // namespace kdsm::kernels
