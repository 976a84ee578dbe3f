#pragma once
// The sample world the embedding and morph benchmarks share: the mannequin's KDSM, its
// rest BVH, the sample shirt, 8 sampled poses with their ground-truth drapes and the
// KDSM deformed to each. Built once per KDSM variant and kept for the process.
//   "sample"  the default KDSM (δ = 6 cm, ~222k tets)
//   "300k"    δ = 8 cm, ~290k tets
#include <chrono>
#include <map>
#include <string>
#include <thread>

#include "cloth/drape.h"
#include "dataset/pose_sampler.h"
#include "kdsm/build.h"
#include "kernels/lbs.h"
#include "kernels/point_in_tet.h"
#include "sample/mannequin.h"
#include "sample/tshirt.h"

namespace kdsm::bench {

struct SampleWorld {
  build::Kdsm kdsm;
  kernels::TetBvh bvh;
  sample::Tshirt shirt;
  std::vector<body::Pose> poses;
  std::vector<std::vector<float>> deformed, gt;  // per pose
};

inline const SampleWorld& sample_world(const std::string& which) {
  static std::map<std::string, SampleWorld> worlds;
  auto found = worlds.find(which);
  if (found != worlds.end()) return found->second;
  SampleWorld w;
  build::BuildConfig config = build::BuildConfig::defaults();
  if (which == "300k") config.level_set.thickness = 0.08;
  w.kdsm = build::run_build(config, sample::make_mannequin(), nullptr);
  w.bvh = kernels::build_tet_bvh(w.kdsm.tets.vertices, w.kdsm.tets.tets);
  w.shirt = sample::make_tshirt({}, w.kdsm.body);
  const cloth::DrapeRig rig(w.kdsm, w.shirt.vertices, w.shirt.triangles);
  dataset::PoseSampler sampler(w.kdsm.body.skeleton, 4);
  for (int i = 0; i < 8; ++i) w.poses.push_back(sampler.next().pose);
  w.gt.resize(w.poses.size());
  cloth::run_drape(rig, {}, w.poses, 0, [&](size_t i, cloth::DrapeResult&& r) { w.gt[i] = r.positions; });
  const kernels::LbsRig lbs{w.kdsm.tets.vertices, w.kdsm.joints, w.kdsm.weights, w.kdsm.influences,
                            uint32_t(w.kdsm.body.skeleton.size())};
  for (const body::Pose& pose : w.poses) {
    std::vector<float> transforms;
    body::append_skinning_transforms(w.kdsm.body.skeleton, pose, transforms);
    w.deformed.emplace_back(w.kdsm.tets.vertices.size());
    kernels::lbs_cpu(lbs, transforms, {}, w.deformed.back());
  }
  // OpenVDB's TBB workers spin for ~2 s after the level set and starve OpenMP teams on a
  // 2-core machine (measured: a refit 136 ms instead of 1.5 ms): let them go to sleep.
  std::this_thread::sleep_for(std::chrono::seconds(3));
  return worlds.emplace(which, std::move(w)).first->second;
}

}  // namespace kdsm::bench
