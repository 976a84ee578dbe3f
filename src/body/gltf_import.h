#pragma once
// glTF 2.0 import of a skinned character (.glb or .gltf, via tinygltf).
//
// - Skeleton: the joints of every skin in the default scene, in an order where parents
//   precede children, with the glTF node names. A joint's rest transform relative to its
//   parent joint includes every non-joint node in between, and the root joint's includes
//   the whole chain above it (armature scale, axis-fixing rotation), so the model frame is
//   the glTF world frame: metres, Y up.
// - Rest mesh: every skinned triangle primitive, each vertex skinned at the bind pose
//   (Σ w G_j(rest) IBM_j v), merged into one mesh; JOINTS_0/1 and WEIGHTS_0/1 give up to 8
//   influences, renormalised.
// - Animations: sampled at the union of their keyframe times; each frame becomes a Pose
//   (local rotation relative to the rest rotation for every joint; the root joints'
//   translation change as the root translation). Animated translation of non-root joints
//   and animated scale are not part of a Pose and are dropped.
//
// Errors (kdsm::Error, stage "gltf"): kIo when the file cannot be read, kInput naming the
// file and the problem for malformed data (truncated, out-of-range accessors, no skinned
// mesh, NaN positions, vertices without weights), kUnsupported for valid glTF features
// kdsm does not read (sparse accessors, non-triangle primitives, Draco).
#include <filesystem>

#include "body/body.h"

namespace kdsm::body {

Body load_gltf(const std::filesystem::path& path);

}  // namespace kdsm::body
