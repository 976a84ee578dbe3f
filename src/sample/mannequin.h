#pragma once
// The built-in sample's body (DESIGN.md §7; sample/ holds the built-in sample, the mannequin
// and the T-shirt, above the stages they use): a smooth implicit body on a named skeleton,
// meshed watertight, with smooth skin weights, in the T-pose, about 1.75 m tall. Metres, Y up,
// facing +Z, the character's left at +X.
//
// The implicit is a smooth union (polynomial smooth-min, radius kMannequinBlend) of round
// cones along the bones. Outside the body its value is the exact distance to the union of
// the cones, and within kMannequinBlend / 4 of it in the blends (armpits, crotch, neck):
// the reference the level-set tests compare against. Inside, where cones overlap, a
// union's min() underestimates the depth (the true φ is at most this value).
#include <Eigen/Core>

#include "body/body.h"

namespace kdsm::sample {

inline constexpr double kMannequinBlend = 0.02;  // metres

struct MannequinConfig {
  double mesh_spacing = 0.01;  // grid step of the surface mesher, metres
  uint32_t influences = 8;     // skin weights kept per vertex (≤ kBodyInfluences)
};

// The skeleton alone: Hips, Spine, Spine1, Spine2, Neck, Head, Left/Right Shoulder, Arm,
// ForeArm, Hand, UpLeg, Leg, Foot (20 joints, parents first).
body::Skeleton mannequin_skeleton();

// Signed distance of the implicit body at p (metres; negative inside).
double mannequin_distance(const Eigen::Vector3d& p);

// Skin weights at p over the skeleton's joints: exp(−(d_j − d_min) / 3 cm) of the
// distance d_j to each bone segment, the `influences` largest kept and renormalised. joints/weights get
// `influences` entries each.
void mannequin_weights(const Eigen::Vector3d& p, uint32_t influences, uint32_t* joints,
                       float* weights);

// The mannequin body: skeleton, watertight T-pose mesh (marching tetrahedra of the
// implicit, vertices projected onto it), skin weights padded to kBodyInfluences. No
// animations. Deterministic.
body::Body make_mannequin(const MannequinConfig& config = {});

}  // namespace kdsm::sample
