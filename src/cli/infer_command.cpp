// `kdsm infer`: a trained model's cloth for new poses (net/infer.h).
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <regex>
#include <sstream>

#include <nlohmann/json.hpp>

#include "base/error.h"
#include "body/bvh_import.h"
#include "cli/commands.h"
#include "cli/progress.h"
#include "dataset/pose_sampler.h"
#include "dataset/stage_table.h"
#include "embed/method2.h"
#include "io/atomic_file.h"
#include "io/json_write.h"
#include "io/npy.h"
#include "io/ply.h"
#include "net/infer.h"
#include "net/model_file.h"
#include "sample/pose_limits.h"

namespace kdsm::cli {

namespace fs = std::filesystem;

const char* const kInferHelp =
    "usage: kdsm infer --model MODEL (--poses FILE.npy | --motion FILE.bvh | --sample N) --out DIR\n"
    "                  [--data DIR] [--seed S] [--name-map FILE] [--no-frames]\n"
    "                  [--backend cpu|vulkan|auto] [--device N] [--quiet]\n"
    "\n"
    "The cloth a trained model (kdsm train) predicts for poses: N×J×4 rotations (--poses), a\n"
    "BVH clip retargeted to the skeleton (--motion), or N random poses (--sample, --seed).\n"
    "Per pose: the 90 inputs, the forward pass (--backend), d̂ read at the cloth vertices,\n"
    "û^m = u^{m_o} + d̂ embedded in the rest KDSM, only the parent tets' vertices skinned, and\n"
    "û(θ) read off; for a body-surface model (--target uvn) the offsets are applied to the\n"
    "skinned body. The KDSM and cloth come from the model's dataset (recorded in the model;\n"
    "--data overrides). Writes DIR/cloth.npy (N×V×3 float32, metres), DIR/frames/cloth_NNNN.ply\n"
    "and body_NNNN.ply (a series ParaView opens as one animated dataset; Blender imports PLY\n"
    "too), DIR/rotations.npy (the poses) and DIR/infer.json (timings, clamped vertices).\n";

int run_infer(Args& args) {
  const std::optional<std::string> model_arg = args.value("--model"), out_arg = args.value("--out"),
                                   data_arg = args.value("--data"), poses_arg = args.value("--poses"),
                                   motion_arg = args.value("--motion"), name_map = args.value("--name-map");
  const std::optional<uint64_t> sample = args.optional_integer("--sample", 1, 100000000);
  const uint64_t seed = args.integer("--seed", sample::kPoseSeed, 0, UINT64_MAX);
  const bool frames = !args.flag("--no-frames"), quiet = args.flag("--quiet");
  const kernels::KernelOptions backend = read_backend_options(args);
  args.finish();
  if (!model_arg || !out_arg) throw Error("cli", ErrorKind::kUsage, "kdsm infer needs --model MODEL and --out DIR");
  if (int(bool(poses_arg)) + int(bool(motion_arg)) + int(bool(sample)) != 1) {
    throw Error("cli", ErrorKind::kUsage, "kdsm infer needs one of --poses FILE.npy, --motion FILE.bvh, --sample N");
  }
  auto say = [&](const std::string& line) {
    if (!quiet) std::fprintf(stderr, "infer: %s\n", line.c_str());
  };
  const net::Network network = net::read_model(*model_arg);
  fs::path data;
  if (data_arg) {
    data = *data_arg;
  } else if (network.info.count("dataset")) {
    data = network.info.at("dataset");
  } else {
    throw Error("infer", ErrorKind::kUsage, *model_arg + " names no dataset: give --data DIR");
  }
  const net::DatasetWorld world = net::load_world(data);
  const body::Skeleton& skeleton = world.kdsm.body.skeleton;

  std::vector<body::Pose> poses;
  std::vector<std::string> errors;
  if (poses_arg) {
    poses = dataset::read_pose_rotations(*poses_arg, skeleton, errors);
    for (size_t i = 0; i < errors.size(); ++i) {
      if (!errors[i].empty()) throw Error("infer", ErrorKind::kInput, errors[i]);
    }
  } else if (motion_arg) {
    body::RetargetConfig rc;
    if (name_map) rc.name_map = body::load_name_map(*name_map);
    poses = body::retarget(body::load_bvh(*motion_arg), skeleton, rc).frames;
    if (poses.empty()) throw Error("infer", ErrorKind::kInput, *motion_arg + ": no frames");
  } else {
    dataset::PoseSampler sampler(skeleton, seed);
    for (uint64_t i = 0; i < *sample; ++i) poses.push_back(sampler.next().pose);
  }
  kernels::Kernels k = kernels::make_kernels(backend);
  if (!k.notice.empty()) say(k.notice);
  net::ClothPredictor predictor(network, world, k);
  say(std::to_string(poses.size()) + " poses, model " + *model_arg + " (target " + predictor.target() + ", " +
      std::to_string(network.spec.resolution) + "² images), dataset " + data.string() + ", " + k.device_name);

  const fs::path out = *out_arg;
  std::error_code ec;
  fs::create_directories(frames ? out / "frames" : out, ec);
  if (ec) throw Error("infer", ErrorKind::kIo, "cannot create " + out.string() + ": " + ec.message());
  const size_t nv = world.rest_cloth.size() / 3;
  io::NpyRowWriter cloth_npy(out / "cloth.npy", poses.size(), {nv, 3});
  Progress progress("infer", poses.size(), quiet);
  size_t clamped = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (size_t first = 0; first < poses.size(); first += 64) {
    const size_t m = std::min<size_t>(64, poses.size() - first);
    std::vector<net::InferStats> stats;
    const std::vector<std::vector<float>> cloth = predictor.predict(std::span(poses).subspan(first, m), &stats);
    for (size_t i = 0; i < m; ++i) {
      cloth_npy.write_row(first + i, cloth[i]);
      clamped += stats[i].clamped;
      if (frames) {
        char name[32];
        std::snprintf(name, sizeof name, "%04zu.ply", first + i);
        io::write_ply_mesh(out / "frames" / ("cloth_" + std::string(name)), cloth[i], world.triangles);
        io::write_ply_mesh(out / "frames" / ("body_" + std::string(name)),
                           predictor.body(poses[first + i]), world.kdsm.body.mesh.triangles);
      }
    }
    progress.update(first + m);
  }
  cloth_npy.finish();
  progress.finish();
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  {
    std::vector<float> rot;
    for (const body::Pose& p : poses) {
      for (const Eigen::Quaterniond& q : p.local_rotations) {
        rot.insert(rot.end(), {float(q.w()), float(q.x()), float(q.y()), float(q.z())});
      }
    }
    const size_t shape[] = {poses.size(), skeleton.size(), 4};
    io::write_npy(out / "rotations.npy", rot, shape);
  }
  const size_t batches = (poses.size() + 63) / 64;
  const std::vector<kernels::StageTally> stages = predictor.stages();
  nlohmann::json j = {{"model", *model_arg},
                      {"dataset", data.string()},
                      {"target", predictor.target()},
                      {"poses", poses.size()},
                      {"vertices", nv},
                      {"backend", k.device_name},
                      {"seconds", seconds},
                      {"forward_ms", predictor.forward_ms()},
                      {"clamped_vertices", clamped},
                      {"batch", 64},
                      {"stages", nlohmann::json::parse(dataset::stage_table_json(stages, poses.size(), batches))}};
  io::write_atomically(out / "infer.json", [&](std::ostream& o) { o << io::json_text(j, 2) << "\n"; });
  std::printf("kdsm infer: %zu poses → %s in %.1f s (forward pass %.1f ms on %s; %zu vertex·poses clamped)\n",
              poses.size(), (out / "cloth.npy").c_str(), seconds, predictor.forward_ms(), k.device_name.c_str(), clamped);
  std::printf("stages (%zu poses, %zu batches of up to 64; infer.json \"stages\"):\n%s%s", poses.size(), batches,
              dataset::stage_table_text(stages, poses.size(), batches).c_str(), dataset::cpu_stages_note(stages).c_str());
  return 0;
}

}  // namespace kdsm::cli
