#pragma once
// Method 2 (paper §6; Jin et al.'s body-surface offsets; DESIGN.md §6): UVN offsets of the
// cloth from the body surface, re-applied in the T-pose.
//
//   anchor   each rest cloth vertex is shrink-wrapped to its closest point on the T-pose
//            body (triangle + barycentrics).
//   frame    at an anchor on the body posed as B (any pose, the rest included): N the
//            area-weighted vertex normals interpolated at the anchor, normalised; U the
//            triangle's ∂x/∂u (the direction of increasing texture coordinate u) where the
//            body has texture coordinates (BodyMesh::texcoords, glTF TEXCOORD_0) that span
//            the triangle; else, where the mesh carries a tangent field
//            (BodyMesh::tangents, body_tangent_field), the fixed combination of the
//            triangle's edges that gives its corners' mean rest tangent in the rest pose;
//            else its first edge (v1 − v0). Made orthogonal to N and normalised; V = N × U.
//            (The mannequin has no texture coordinates: runner_setup gives it the field,
//            so the baseline's frames turn smoothly from triangle to triangle.)
//   offset   o = [U V N]ᵀ (x − a): the point x in the frame at its anchor a.
//   Method 2 per pose θ: o(θ) from the GT vertex and the skinned body, then
//            u^m(θ) = a^rest + [U V N]^rest o(θ), d = u^m − u^{m_o}.
// Self-test (tests/test_method2.cpp): a GT made by applying each vertex's rest offset in the
// skinned frame gives back d = 0 to round-off.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "body/body.h"
#include "kernels/kernels.h"

namespace kdsm::embed {

// A smooth unit tangent field over the body's rest surface (#V×3), for Method 2's U where
// the body has no texture coordinates: at each vertex the skin-weight blend of its joints'
// bone directions (joint → the mean of its children; a leaf joint takes its parent's; a
// joint whose children's mean lies on it, the root, the direction to its largest subtree;
// one that points down, a leg's, turned to point up, so the hips' blend does not cancel),
// made tangent to the area-weighted vertex normal, then `smoothing` rounds of averaging
// with the one-ring (re-projected and normalised) that fill the few vertices where the
// blend is normal to the surface (the top of the head, finger tips). Along a limb it is the
// limb's axis; on the torso, up.
std::vector<float> body_tangent_field(const body::Body& body, int smoothing = 8);
// The body's mesh with that field where it has no texture coordinates (a copy; textured
// meshes come back as they are).
body::BodyMesh framed_body_mesh(const body::Body& body);

struct SurfaceAnchors {
  std::vector<uint32_t> triangle;  // #P body triangle of each anchor
  std::vector<float> bary;         // #P×3 its barycentrics
};

// rest_cloth #P×3 against the body's T-pose mesh (metres).
SurfaceAnchors make_anchors(const body::BodyMesh& mesh, std::span<const float> rest_cloth);

// The part of the body that the anchors' frames read: every triangle with a corner on an
// anchor's triangle (so each such corner's normal sums all its triangles, in the body's
// order), the vertices of those triangles, and the anchors renumbered onto them. Frames,
// offsets and Method 2 on the region are bit for bit those on the whole body, and a pose
// skins only the region's vertices (on the sample, a fraction of the body's).
struct AnchorRegion {
  std::vector<uint32_t> vertices;  // the body's vertex of each region vertex, ascending
  body::BodyMesh mesh;             // their rest positions and texture coordinates; the triangles
  SurfaceAnchors anchors;          // triangle: an index into mesh's triangles
};
AnchorRegion anchor_region(const body::BodyMesh& body, const SurfaceAnchors& anchors);

// The body's vertices posed: #B×3, by LBS with the body's own weights on the kernels'
// backend (the rest pose gives the T-pose mesh back). The rig is set once, here.
class BodyPoser {
 public:
  // body must outlive the poser; the kernel is made by kernels.make_lbs. only: the body
  // vertices to skin (an AnchorRegion's), in the order the output lists them; empty: all.
  BodyPoser(const body::Body& body, const kernels::Kernels& kernels, std::vector<uint32_t> only = {});
  std::vector<float> operator()(const body::Pose& pose);
  // The body in each of `poses` (#B×3 each), skinned in one LBS run: one submit on Vulkan.
  std::vector<std::vector<float>> batch(std::span<const body::Pose* const> poses);
  const kernels::LbsKernel& kernel() const { return *lbs_; }

 private:
  size_t floats() const { return only_.empty() ? body_.mesh.vertices.size() : 3 * only_.size(); }
  const body::Body& body_;
  std::unique_ptr<kernels::LbsKernel> lbs_;
  std::vector<uint32_t> only_;
};

// How U is made on a triangle of the mesh posed as v, before it is made orthogonal to N:
// (α e1 + β e2) / det over the posed edges e1 = v1 − v0, e2 = v2 − v0, {α, β, det} (the
// texture-coordinate rule: α = dv2, β = −dv1; the tangent field's: the combination of the
// rest edges nearest the corners' mean rest tangent); det = 0: e1 itself. Constant per
// triangle, so a device computes frames from it (kernels/uvn.h).
std::array<double, 3> tangent_rule(const body::BodyMesh& mesh, uint32_t triangle);

// An anchor's point and frame (columns U, V, N) on the body in one pose.
struct AnchorFrame {
  Eigen::Vector3d point;
  Eigen::Matrix3d uvn;
};
// Every anchor's frame on the mesh posed as body_vertices: the rest frames of Method 2's
// u^m are the same for every pose, so a caller computes them once.
std::vector<AnchorFrame> anchor_frames(const body::BodyMesh& mesh, std::span<const float> body_vertices,
                                       const SurfaceAnchors& anchors);

// Offsets (#P×3: U, V, N components, metres) of points x (#P×3) from their anchors on the
// body posed as body_vertices (#B×3, over mesh.triangles).
std::vector<float> uvn_offsets(const body::BodyMesh& mesh, std::span<const float> body_vertices,
                               const SurfaceAnchors& anchors, std::span<const float> x);

// The points (#P×3) at offsets (#P×3) from their anchors on the body posed as body_vertices.
std::vector<float> apply_uvn(const body::BodyMesh& mesh, std::span<const float> body_vertices,
                             const SurfaceAnchors& anchors, std::span<const float> offsets);

// Sets the device kernel's rig (kernels/uvn.h) for anchors on mesh, posed later as the
// mesh's vertices are: its triangles, each anchor's tangent_rule and its rest frame (rest:
// anchor_frames(mesh, mesh.vertices, anchors)).
void set_uvn_rig(kernels::UvnKernel& kernel, const body::BodyMesh& mesh, const SurfaceAnchors& anchors,
                 const std::vector<AnchorFrame>& rest);

struct Method2Result {
  std::vector<float> offsets;  // #P×3 o(θ): what the body-surface baseline network learns
  std::vector<float> um;       // #P×3 u^m(θ)
  std::vector<float> d;        // #P×3 u^m(θ) − u^{m_o}
};

// posed_body: BodyPoser(body, …)(θ); gt: the GT cloth in θ; rest_cloth: u^{m_o}. rest:
// anchor_frames(mesh, mesh.vertices, anchors), or null to compute them here.
Method2Result run_method2(const body::BodyMesh& mesh, std::span<const float> posed_body,
                          const SurfaceAnchors& anchors, std::span<const float> gt,
                          std::span<const float> rest_cloth, const std::vector<AnchorFrame>* rest = nullptr);

}  // namespace kdsm::embed
