// The inputs of `kdsm generate` (generate_inputs.h).
#include "dataset/generate_inputs.h"


#include <cstdio>
#include <map>
#include <regex>

#include "base/checksum.h"
#include "base/error.h"
#include "body/bvh_import.h"
#include "body/gltf_import.h"
#include "cloth/cloth_import.h"
#include "dataset/manifest.h"
#include "dataset/pose_sampler.h"
#include "io/json_write.h"
#include "io/mesh_io.h"
#include "io/ply.h"
#include "kdsm/build.h"
#include "sample/mannequin.h"
#include "sample/tshirt.h"

namespace kdsm::dataset {
namespace fs = std::filesystem;
namespace {


// The sample KDSM, built at default settings or loaded from `cache` when it was built so.
build::Kdsm sample_kdsm(const fs::path& cache, const std::function<void(const std::string&)>& say) {
  const body::Body body = sample::make_mannequin();
  const build::BuildConfig config = build::BuildConfig::defaults();
  const std::string want = build::settings_json(config, body);
  if (fs::exists(cache)) {
    try {
      build::Kdsm k = build::read_kdsm(cache.string());
      if (k.settings_json == want) return k;
    } catch (const Error&) {
    }
    say(cache.string() + " was built otherwise; rebuilding");
  }
  build::Kdsm k = build::run_build(config, body, nullptr, [&](const std::string& line) { say("build: " + line); });
  build::write_kdsm(cache.string(), k);
  return k;
}


// Ground truth from a folder of OBJ/PLY frames: pose index → file, read per chunk.
dataset::GtLoader folder_gt(const fs::path& dir, size_t num_poses, size_t nv) {
  auto files = std::make_shared<std::map<size_t, std::vector<fs::path>>>();
  std::error_code ec;
  fs::directory_iterator it(dir, ec);
  if (ec) throw Error("generate", ErrorKind::kIo, "cannot list " + dir.string() + ": " + ec.message());
  const std::regex digits("([0-9]+)[^0-9]*$");
  for (const auto& e : it) {
    std::string ext = e.path().extension().string();
    for (char& c : ext) c = char(std::tolower(c));
    if (ext != ".obj" && ext != ".ply") continue;
    std::smatch m;
    const std::string stem = e.path().stem().string();
    if (!std::regex_search(stem, m, digits)) continue;
    (*files)[std::stoul(m[1])].push_back(e.path());
  }
  if (files->empty()) throw Error("generate", ErrorKind::kInput, dir.string() + ": no OBJ or PLY frame with a pose number");
  return [files, dir, nv, num_poses](size_t first, size_t count, std::vector<std::vector<float>>& gt,
                                     std::vector<std::string>& error, std::vector<std::string>&) {
    for (size_t k = 0; k < count; ++k) {
      const size_t p = first + k;
      auto f = files->find(p);
      if (f == files->end()) {
        error[k] = dir.string() + ": no frame for pose " + std::to_string(p);
        continue;
      }
      if (f->second.size() > 1) {
        error[k] = dir.string() + ": two frames for pose " + std::to_string(p) + " (" + f->second[0].filename().string() +
                   ", " + f->second[1].filename().string() + ")";
        continue;
      }
      try {
        io::TriMesh m = io::read_mesh(f->second[0]);
        if (m.vertices.size() != 3 * nv) {
          error[k] = f->second[0].string() + ": " + std::to_string(m.vertices.size() / 3) +
                     " vertices, the rest cloth has " + std::to_string(nv);
          continue;
        }
        gt[k] = std::move(m.vertices);
      } catch (const Error& e) {
        error[k] = e.what();
      }
    }
    (void)num_poses;
  };
}

}  // namespace

GenerateInputs::GenerateInputs(const GenerateSources& sources, const fs::path& out,
                               const std::function<void(const std::string&)>& say,
                               std::function<void()> pose_simulated)
    : sources_(sources) {
  const GenerateSources& s = sources;
  if (!s.kdsm.empty() && !s.body.empty()) throw Error("cli", ErrorKind::kUsage, "--kdsm and --body: give one");
  if (!s.motion.empty() && !s.poses.empty()) throw Error("cli", ErrorKind::kUsage, "--motion and --poses: give one");
  GenerateJob& job = job_;

  // The KDSM.
  io::Json inputs;
  if (!s.kdsm.empty()) {
    kdsm_ = build::read_kdsm(s.kdsm);
    inputs["kdsm"] = s.kdsm;
  } else if (!s.body.empty()) {
    kdsm_ = build::run_build(build::BuildConfig::defaults(), body::load_gltf(s.body), nullptr,
                             [&](const std::string& line) { say("build: " + line); });
    inputs["body"] = s.body;
  } else {
    kdsm_ = sample_kdsm(out / "model.kdsm", say);
    inputs["kdsm"] = "sample (mannequin, default build settings)";
  }
  if (kdsm_.tets.num_tets() == 0) throw Error("generate", ErrorKind::kInput, "the KDSM has no tets");
  job.kdsm = &kdsm_;
  const body::Skeleton& skeleton = kdsm_.body.skeleton;

  // The cloth.
  if (!s.cloth.empty()) {
    const io::TriMesh rest = io::read_mesh(s.cloth);
    cloth::check_rest_mesh(rest, s.cloth);
    job.rest_cloth = rest.vertices;
    job.triangles = rest.triangles;
    inputs["cloth"] = s.cloth;
  } else {
    const sample::Tshirt shirt = sample::make_tshirt_cached({}, kdsm_.body, sample::shirt_cache_dir());
    job.rest_cloth = shirt.vertices;
    job.triangles = shirt.triangles;
    inputs["cloth"] = "sample T-shirt";
  }
  const size_t nv = job.rest_cloth.size() / 3;

  // The poses.
  if (!s.poses.empty() && !std::regex_match(s.poses, std::regex("[0-9]{1,9}"))) {
    job.poses = read_pose_rotations(s.poses, skeleton, pose_error_);
    inputs["poses"] = s.poses;
  } else if (!s.motion.empty()) {
    body::RetargetConfig rc;
    if (!s.name_map.empty()) rc.name_map = body::load_name_map(s.name_map);
    job.poses = body::retarget(body::load_bvh(s.motion), skeleton, rc).frames;
    if (job.poses.empty()) throw Error("generate", ErrorKind::kInput, s.motion + ": no frames");
    inputs["motion"] = s.motion;
    if (!s.name_map.empty()) inputs["name_map"] = s.name_map;
  } else {
    const size_t n = s.poses.empty() ? 10000 : std::stoul(s.poses);
    if (n == 0) throw Error("cli", ErrorKind::kUsage, "--poses 0: at least one pose");
    PoseSampler sampler(skeleton, s.seed);
    for (size_t i = 0; i < n; ++i) job.poses.push_back(sampler.next().pose);
    inputs["poses"] = std::to_string(n) + " sampled (seed " + std::to_string(s.seed) + ")";
  }
  pose_error_.resize(job.poses.size());
  const size_t total = job.poses.size();

  // The ground truth.
  GtLoader loader;
  if (!s.gt.empty() && fs::is_directory(s.gt)) {
    loader = folder_gt(s.gt, total, nv);
    inputs["gt"] = s.gt;
  } else if (!s.gt.empty()) {
    gt_npy_ = std::make_shared<io::NpyRowReader>(s.gt);
    const std::vector<size_t>& shape = gt_npy_->shape();
    if (shape.size() != 3 || shape[1] != nv || shape[2] != 3) {
      std::string dims;
      for (size_t d : shape) dims += (dims.empty() ? "" : "×") + std::to_string(d);
      throw Error("generate", ErrorKind::kInput,
                  s.gt + ": ground truth of shape " + dims + "; the cloth has " + std::to_string(nv) +
                      " vertices (expected N×" + std::to_string(nv) + "×3)");
    }
    if (shape[0] != total) {
      throw Error("generate", ErrorKind::kInput, s.gt + ": " + std::to_string(shape[0]) + " poses of ground truth for " +
                                                     std::to_string(total) + " poses");
    }
    loader = [gt = gt_npy_, nv](size_t first, size_t count, std::vector<std::vector<float>>& out_gt,
                                std::vector<std::string>&, std::vector<std::string>&) {
      const std::vector<float> rows = gt->read_rows(first, count);
      for (size_t k = 0; k < count; ++k) {
        out_gt[k].assign(rows.begin() + std::ptrdiff_t(k * 3 * nv), rows.begin() + std::ptrdiff_t((k + 1) * 3 * nv));
      }
    };
    inputs["gt"] = s.gt;
    inputs["gt_bytes"] = fs::file_size(s.gt);
  } else {
    try {
      simulator_ = std::make_unique<GroundTruthSource>(s.gt_options, kdsm_, job.rest_cloth, job.triangles);
    } catch (const Error& e) {  // name the cloth (a user's file) and the KDSM or body it missed
      if (e.kind() != ErrorKind::kInput) throw;
      throw Error(e.stage(), e.kind(),
                  (!s.cloth.empty() ? s.cloth : std::string("the sample T-shirt")) +
                      (s.gt_options.drape ? " in " : " on the body of ") +
                      (!s.kdsm.empty() ? s.kdsm : !s.body.empty() ? s.body : std::string("the sample KDSM")) + ": " +
                      e.message());
    }
    job.gt_generated = true;
    simulator_->note_backend(s.backend);
    if (simulator_->simulated()) job.gt_columns = sim::kGroundTruthCsvColumns;
    loader = [this, threads = s.threads, pose_simulated = std::move(pose_simulated)](
                 size_t first, size_t count, std::vector<std::vector<float>>& gt, std::vector<std::string>& error,
                 std::vector<std::string>& csv) {
      simulator_->run(std::span(job_.poses).subspan(first, count), threads, [&](size_t i, sim::GroundTruthResult&& r) {
        if (pose_simulated) pose_simulated();
        if (!r.error.empty()) {
          error[i] = "simulation: " + r.error;
          return;
        }
        if (simulator_->simulated()) csv[i] = sim::ground_truth_csv(r.stats);
        // A rejected pose is out of the split, its cloth kept in gt.npy to look at.
        if (!r.rejected.empty()) error[i] = kRejectedPrefix + r.rejected;
        gt[i] = std::move(r.positions);
      });
    };
    inputs["gt"] = simulator_->describe();
  }
  // Poses that could not be read fail alone.
  job.gt = [this, loader](size_t first, size_t count, std::vector<std::vector<float>>& gt,
                          std::vector<std::string>& error, std::vector<std::string>& csv) {
    loader(first, count, gt, error, csv);
    for (size_t k = 0; k < count; ++k) {
      if (!pose_error_[first + k].empty()) error[k] = pose_error_[first + k];
    }
  };

  // The inputs' digest: what resume and merge check.
  uint32_t crc = crc32_of_values<float>(kdsm_.tets.vertices);
  crc = crc32_of_values<uint32_t>(kdsm_.tets.tets, crc);
  crc = crc32_of_values<float>(kdsm_.weights, crc);
  crc = crc32_of_values<float>(job.rest_cloth, crc);
  crc = crc32_of_values<uint32_t>(job.triangles, crc);
  for (const body::Pose& p : job.poses) {
    for (const Eigen::Quaterniond& q : p.local_rotations) {
      const float v[4] = {float(q.w()), float(q.x()), float(q.y()), float(q.z())};
      crc = crc32_of_values<float>(v, crc);
    }
  }
  job.inputs_key = hex(crc) + " poses=" + std::to_string(total) + " vertices=" + std::to_string(nv) +
                   " gt=" + (job.gt_generated ? simulator_->describe() : s.gt);
  inputs["digest"] = hex(crc);
  job.inputs_json = io::json_text(inputs);

  job.begin = 0;
  job.end = total;
  if (s.shard) {
    const auto [i, n] = *s.shard;
    job.shard_index = i;
    job.shard_count = n;
    job.begin = total * i / n;
    job.end = total * (i + 1) / n;
    if (job.begin == job.end) {
      throw Error("cli", ErrorKind::kUsage, "--shard " + std::to_string(i) + "/" + std::to_string(n) + ": no poses in it");
    }
  }
}

void GenerateInputs::write_world(const fs::path& out) const {
  if (fs::exists(out / "manifest.json")) return;
  io::write_ply_mesh(out / "cloth.ply", job_.rest_cloth, job_.triangles);
  const std::string& k = sources_.kdsm;
  if ((!k.empty() || !sources_.body.empty()) &&
      !(!k.empty() && fs::exists(out / "model.kdsm") && fs::equivalent(k, out / "model.kdsm"))) {
    build::write_kdsm((out / "model.kdsm").string(), kdsm_);
  }
}

}  // namespace kdsm::dataset
