#pragma once
// The inputs of `kdsm generate` put together (issue 19, item 5: out of cli/): the KDSM (a
// .kdsm file, a glTF body built at default settings, or the built-in sample, cached in the
// output folder), the rest cloth (an OBJ/PLY, or the sample T-shirt), the poses (a
// rotations .npy, a BVH clip retargeted, or N sampled), the ground truth (a folder of
// OBJ/PLY frames, an N×V×3 .npy, or the simulator / the old drape), the shard's range, and
// the digest that --resume and `kdsm merge` check. Everything the command line can get
// wrong is a kdsm::Error naming the file and what is wrong.
#include <cstddef>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "dataset/generate.h"
#include "dataset/ground_truth_source.h"
#include "io/npy.h"
#include "kdsm/kdsm.h"
#include "sample/pose_limits.h"

namespace kdsm::dataset {

// What the command line named; an empty path: the built-in sample's part.
struct GenerateSources {
  std::string kdsm, body;  // at most one
  std::string cloth;
  std::string poses;       // a rotations .npy, or a pose count ("" : 10 000 sampled)
  std::string motion;      // a BVH clip (not with poses)
  std::string name_map;    // the clip's joint names onto the body's (body::load_name_map)
  std::string gt;          // a folder of frames or an .npy; "": generated (gt_options)
  GroundTruthOptions gt_options;
  std::optional<std::pair<size_t, size_t>> shard;  // I of N
  uint64_t seed = sample::kPoseSeed;  // the pose sampler's
  int threads = 0;         // the simulator's
  kernels::Backend backend = kernels::Backend::kAuto;  // for the simulator's CPU notice
};

// Owns the KDSM and the job that points at it. Not movable (the job holds pointers).
class GenerateInputs {
 public:
  // out: the output folder (the sample KDSM's cache: out/model.kdsm). say: progress lines.
  // pose_simulated: called as the simulator finishes each pose (from its threads).
  GenerateInputs(const GenerateSources& sources, const std::filesystem::path& out,
                 const std::function<void(const std::string&)>& say,
                 std::function<void()> pose_simulated = {});
  GenerateInputs(const GenerateInputs&) = delete;
  GenerateInputs& operator=(const GenerateInputs&) = delete;

  const GenerateJob& job() const { return job_; }
  const build::Kdsm& kdsm() const { return kdsm_; }
  // The world that travels with the data (inference and evaluation read them):
  // out/cloth.ply and, unless it is the sample's cache or the --kdsm file itself,
  // out/model.kdsm. Not over a finished dataset.
  void write_world(const std::filesystem::path& out) const;

 private:
  GenerateSources sources_;
  build::Kdsm kdsm_;
  GenerateJob job_;
  std::vector<std::string> pose_error_;
  std::unique_ptr<GroundTruthSource> simulator_;
  std::shared_ptr<io::NpyRowReader> gt_npy_;
};

}  // namespace kdsm::dataset
