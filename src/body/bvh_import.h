#pragma once
// BVH motion files (CMU/cgspeed and Mixamo hierarchies, any channel order) and their
// retargeting onto a body by joint name.
//
// A joint's channels apply in the order listed: "Zrotation Yrotation Xrotation" gives the
// local rotation Rz·Ry·Rx (degrees), after the joint's OFFSET translation.
//
// Retargeting assumes both rest poses are T-poses in the same model axes (Y up, facing +Z):
// each mapped body joint gets the world-space rotation change of its BVH joint (relative to
// the BVH rest pose), converted to the body's local frames; unmapped body joints follow
// their parent. Where the rest bones still point differently (CMU's thighs and shins splay
// ~20° outward where a body's hang straight), a joint whose one child is mapped first turns
// its rest bone onto the BVH's, so the body's bone points where the BVH's does in every
// frame (without it a CMU walk crosses the legs); a joint with no such bone keeps the turn
// of its parent's. The root's translation is its change from the first frame, in metres.
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "body/body.h"

namespace kdsm::body {

struct BvhJoint {
  std::string name;
  int parent = -1;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  std::vector<std::string> channels;  // e.g. Xposition … Zrotation, in file order
  int first_channel = 0;              // index of its first value in a frame
};

struct BvhMotion {
  std::string source;
  std::vector<BvhJoint> joints;
  double frame_time = 0;
  size_t channels = 0;
  std::vector<std::vector<double>> frames;  // frames × channels

  // Local rotation and translation of joint j in frame f (translation = OFFSET plus
  // position channels), in the file's units.
  Eigen::Affine3d local(size_t j, size_t f) const;
};

// Throws kdsm::Error (stage "bvh"): kIo when unreadable, kInput naming the file and line
// for a malformed file (unknown keyword or channel, missing braces, short frames, NaN).
BvhMotion load_bvh(const std::filesystem::path& path);

struct RetargetConfig {
  double units_to_metres = 0.01;  // BVH files here are in centimetres
  // BVH joint name → body joint name (bare names); empty: match bare names directly.
  std::map<std::string, std::string> name_map;
};

// Reads "bvh_name body_name" pairs, one per line ('#' comments). Throws kInput on bad lines.
std::map<std::string, std::string> load_name_map(const std::filesystem::path& path);

// One Pose per frame. Throws kInput when no joint maps.
Animation retarget(const BvhMotion& motion, const Skeleton& skeleton, const RetargetConfig& config = {});

}  // namespace kdsm::body
