#pragma once
// glTF 2.0 export of a skinned character as one binary .glb (via tinygltf's writer), the
// inverse of gltf_import.h: load_gltf(write_glb(body)) gives the body back.
//
// - Nodes: one per joint, named as in the skeleton, children as in `parents`, node j =
//   joint j; each node's rest_local as translation/rotation/scale (a matrix only where
//   rest_local has shear, which glTF TRS cannot hold). Roots and the mesh node sit at the
//   scene root, so the glTF world frame is the model frame: metres, Y up, facing +Z.
// - One skin over all joints, inverse bind matrices G_j(rest)⁻¹ (float MAT4).
// - One mesh, one triangle primitive: POSITION (float, with min/max), NORMAL (area-weighted
//   vertex normals, unit), JOINTS_0/1 (unsigned short) and WEIGHTS_0/1 (float) carrying
//   all kBodyInfluences slots, uint32 indices; its node (after the joints) uses the skin.
// - Animations: one glTF animation per Animation, LINEAR samplers at the frame times: a
//   rotation channel per joint (rest rotation · pose rotation) and a translation channel
//   per root (rest translation + root translation).
//
// The load_gltf round trip keeps names, parents, rest transforms (doubles in the JSON),
// positions and weights up to float rounding; it may reorder joints (the importer sorts
// them by depth), so match them by name.
//
// Errors (kdsm::Error, stage "gltf"): kIo naming the file when it cannot be written (the
// write is atomic: "<path>.part", then rename; nothing is left on failure); kInput when the
// body's arrays disagree (shapes, indices, frame counts, times not increasing); kUnsupported
// for more than 65536 joints, or an animated body whose rest transforms are not all
// translation · rotation · uniform scale to 1e-6 (glTF animates TRS nodes only). A bad
// skeleton throws validate_skeleton's error (stage "body", kInput).
#include <filesystem>

#include "body/body.h"

namespace kdsm::body {

// path: the .glb to write (its folder must exist). body: skeleton, rest mesh with
// #V×kBodyInfluences joints/weights, animations.
void write_glb(const std::filesystem::path& path, const Body& body);

}  // namespace kdsm::body
