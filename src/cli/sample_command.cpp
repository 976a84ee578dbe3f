// `kdsm sample`: the built-in sample world on disk (DESIGN.md §7) — the mannequin body, its
// KDSM, the T-shirt, random poses and, with --gt, the simulated ground truth of every pose.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "base/error.h"
#include "body/gltf_export.h"
#include "cli/commands.h"
#include "cli/ground_truth_source.h"
#include "cli/progress.h"
#include "cli/sim_pictures.h"
#include "cloth/pixel_image.h"
#include "cloth/pixel_map.h"
#include "dataset/manifest.h"
#include "dataset/pose_sampler.h"
#include "io/atomic_file.h"
#include "io/json_write.h"
#include "io/mesh_io.h"
#include "io/mesh_render.h"
#include "io/npy.h"
#include "kdsm/build.h"
#include "sample/mannequin.h"
#include "sample/tshirt.h"
#include "sim/ground_truth.h"
#include "sample/pose_limits.h"

namespace kdsm::cli {

const char* const kSampleHelp =
    "usage: kdsm sample --out DIR [--poses N] [--seed S] [--gt] [--threads T] [--previews K]\n"
    "                   [--wrists] [--shirt-spacing CM] [simulation options] [--quiet]\n"
    "\n"
    "Writes the built-in sample world to DIR:\n"
    "  body.glb           the mannequin: skeleton, skinned T-pose mesh (glTF 2.0, metres, Y up)\n"
    "  model.kdsm         its KDSM at default build settings (and build.json)\n"
    "  tshirt.obj         the T-shirt rest mesh, texture coordinates = front|back pixel atlas\n"
    "                     (its vertices --shirt-spacing apart, default 2 cm: ~7.7k vertices;\n"
    "                     3.5 cm, ~2.7k, simulates a pose ~2× faster)\n"
    "  tshirt_pixels.png  the rest positions as front|back pixel images\n"
    "  joints.txt         the skeleton's joint names, one per line, in index order\n"
    "  rotations.npy      N×J×4 float32: each pose's local joint rotations, quaternions w,x,y,z\n"
    "  inputs.npy         N×90 float32: the network input (3×3 rotations of T_j for Spine,\n"
    "                     Spine1, Spine2, Neck, LeftShoulder, LeftArm, LeftForeArm,\n"
    "                     RightShoulder, RightArm, RightForeArm; row-major)\n"
    "With --gt, the ground truth of every pose, simulated: the shirt at rest on the body in\n"
    "its rest pose, carried to the pose by the body's motion and left to settle (no part of\n"
    "the KDSM in it; src/sim/ground_truth.h):\n"
    "  gt.npy             N×V×3 float32, metres, model frame\n"
    "  gt_NNNN.obj/.png   the first K poses (--previews, default 4) as OBJ and as a PNG, on\n"
    "                     the body (its decimated collision mesh), front | from the left\n"
    "  gt_0000_settle.png pose 0's simulation, frames 0, 6, 12, …: the drive, then the hold\n"
    "  drape.csv          per pose: frames, settled, cloth edges piercing the body and the\n"
    "                     cloth, depth inside the body, principal strains, seconds, and why\n"
    "                     it is implausible (the pose is kept in gt.npy; generate rejects it)\n"
    "and sample.json, the settings and counts. Poses: random upper-body poses within joint\n"
    "limits (src/dataset/pose_sampler.h), seeded (--seed, default 1; --wrists adds wrist\n"
    "bends); default 200. Threads: every core (--threads). Every file is written atomically.\n"
    "\n"
    "The simulation's options (with --gt):\n"
    KDSM_SIMULATION_OPTIONS_HELP;

namespace {

std::filesystem::path make_dir(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw Error("io", ErrorKind::kIo, "cannot create " + dir + ": " + ec.message());
  return dir;
}

void write_text(const std::filesystem::path& path, const std::string& text) {
  io::write_atomically(path, [&](std::ostream& out) { out << text; });
}

// gt_NNNN.obj, gt_NNNN.png (the simulated shirt on the body, front and from the left).
void write_preview(const std::filesystem::path& out, size_t i, const sim::GroundTruthRig& rig,
                   const body::Pose& pose, std::span<const float> cloth, const cloth::PixelMap& map) {
  if (cloth.empty() || !std::isfinite(cloth[0])) return;
  char stem[32];
  std::snprintf(stem, sizeof(stem), "gt_%04zu", i);
  const auto triangles = rig.cloth_triangles();
  io::write_obj((out / (std::string(stem) + ".obj")).string(), cloth, triangles, cloth::atlas_uv(map));
  const std::vector<float> body = rig.skin_body(pose);
  const io::RenderMesh meshes[] = {{body, rig.body_triangles(), {205, 205, 205}}, {cloth, triangles, {80, 135, 220}}};
  const io::View views[] = {io::View::kFront, io::View::kLeft};
  io::write_render_png(out / (std::string(stem) + ".png"), meshes, views, {});
}

// Ground-truth files of an earlier run in `out`: removed first, so that a run without
// --gt (or one that fails) never leaves them beside poses they do not belong to.
void remove_old_gt(const std::filesystem::path& out) {
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(out, ec)) {
    const std::string name = entry.path().filename().string();
    if (name == "gt.npy" || name == "drape.csv" || name.rfind("gt_", 0) == 0) {
      std::filesystem::remove(entry.path(), ec);
    }
  }
}

}  // namespace

int run_sample(Args& args) {
  const std::optional<std::string> out_arg = args.value("--out");
  const size_t num_poses = size_t(args.integer("--poses", 200, 1, 10'000'000));
  const uint64_t seed = args.integer("--seed", sample::kPoseSeed, 0, UINT64_MAX);
  const bool gt = args.flag("--gt");
  const int threads = int(args.integer("--threads", 0, 0, 1024));
  const size_t previews = size_t(args.integer("--previews", 4, 0, 1000));
  const bool wrists = args.flag("--wrists");
  sample::TshirtConfig shirt_config;
  shirt_config.spacing = args.real("--shirt-spacing", 100 * shirt_config.spacing, 0.5, 10) / 100;
  const bool quiet = args.flag("--quiet");
  const sim::GroundTruthConfig gt_config = read_simulation_options(args);
  args.finish();
  if (!out_arg) throw Error("cli", ErrorKind::kUsage, "kdsm sample needs --out DIR");
  const std::filesystem::path out = make_dir(*out_arg);
  remove_old_gt(out);
  auto say = [&](const std::string& line) {
    if (!quiet) std::fprintf(stderr, "%s\n", line.c_str());
  };

  // Body and KDSM.
  const body::Body body = sample::make_mannequin();
  body::write_glb(out / "body.glb", body);
  const build::BuildConfig build_config = build::BuildConfig::defaults();
  build::BuildReport build_report;
  const build::Kdsm kdsm = build::run_build(build_config, body, &build_report,
                                            [&](const std::string& line) { say("build: " + line); });
  build::write_kdsm((out / "model.kdsm").string(), kdsm);
  write_text(out / "build.json", build::report_json(kdsm, build_report));

  // T-shirt and its pixel map.
  const sample::Tshirt shirt = sample::make_tshirt_cached(shirt_config, body, sample::shirt_cache_dir());
  const cloth::PixelMap map = cloth::make_pixel_map(shirt.vertices, shirt.triangles, 128);
  io::write_obj((out / "tshirt.obj").string(), shirt.vertices, shirt.triangles, cloth::atlas_uv(map));
  {
    std::vector<float> centred = shirt.vertices;
    Eigen::Vector3f centre = Eigen::Vector3f::Zero();
    for (size_t v = 0; v < centred.size() / 3; ++v) centre += Eigen::Map<const Eigen::Vector3f>(&centred[3 * v]);
    centre /= float(centred.size() / 3);
    for (size_t v = 0; v < centred.size() / 3; ++v) Eigen::Map<Eigen::Vector3f>(&centred[3 * v]) -= centre;
    cloth::write_pixel_preview(out / "tshirt_pixels.png",
                               cloth::encode_pixels(map, shirt.vertices, shirt.triangles, centred));
  }
  const size_t nv = shirt.vertices.size() / 3;
  say("shirt: " + std::to_string(nv) + " vertices, " + std::to_string(shirt.triangles.size() / 3) +
      " triangles");

  // Poses.
  const body::Skeleton& skeleton = body.skeleton;
  const size_t nj = skeleton.size();
  dataset::PoseSampler sampler(skeleton, seed, wrists);
  std::vector<body::Pose> poses;
  poses.reserve(num_poses);
  std::vector<float> rotations, inputs;
  rotations.reserve(num_poses * nj * 4);
  inputs.reserve(num_poses * 90);
  for (size_t i = 0; i < num_poses; ++i) {
    poses.push_back(sampler.next().pose);
    for (const Eigen::Quaterniond& q : poses.back().local_rotations) {
      for (double c : {q.w(), q.x(), q.y(), q.z()}) rotations.push_back(float(c));
    }
    const std::array<float, 90> in = dataset::network_input(skeleton, poses.back());
    inputs.insert(inputs.end(), in.begin(), in.end());
  }
  std::string names;
  for (const std::string& n : skeleton.names) names += n + "\n";
  write_text(out / "joints.txt", names);
  const size_t rot_shape[] = {num_poses, nj, 4}, in_shape[] = {num_poses, 90};
  io::write_npy(out / "rotations.npy", rotations, rot_shape);
  io::write_npy(out / "inputs.npy", inputs, in_shape);
  say("poses: " + std::to_string(num_poses) + " (seed " + std::to_string(seed) + ")");

  // Ground truth: the simulator (src/sim/ground_truth.h), from the rest pose.
  std::vector<std::string> failures, rejected;
  double gt_seconds = 0, sim_seconds = 0;
  size_t settled = 0;
  sim::GroundTruthStats worst;
  if (gt) {
    const sim::GroundTruthRig rig(body, shirt.vertices, shirt.triangles, gt_config);
    io::NpyRowWriter gt_npy(out / "gt.npy", num_poses, {nv, 3});
    std::vector<sim::GroundTruthStats> stats(num_poses);
    std::vector<std::string> why(num_poses);
    Progress progress("gt", num_poses, quiet);
    size_t done = 0;
    std::vector<std::vector<float>> preview(std::min(previews, num_poses));
    // Pose 0's frames for the settling strip: 8 spread over the drive and the hold.
    std::vector<std::pair<std::vector<float>, std::vector<float>>> strip;
    auto observe = [&](size_t i) -> sim::FrameObserver {
      if (i != 0 || previews == 0) return {};
      return [&](const sim::SimFrame& f) {
        if (f.frame % 6 != 0 || strip.size() >= 10) return;
        strip.emplace_back(std::vector<float>(f.body.begin(), f.body.end()), std::vector<float>(f.cloth.begin(), f.cloth.end()));
      };
    };
    sim::run_ground_truth(rig, poses, threads, [&](size_t i, sim::GroundTruthResult&& r) {
      if (!r.error.empty()) {  // recorded, and its row is NaN: the batch goes on
        failures.push_back("pose " + std::to_string(i) + ": " + r.error);
        r.positions.assign(3 * nv, NAN);
      } else if (!r.rejected.empty()) {  // kept in gt.npy, named here: the user decides
        rejected.push_back("pose " + std::to_string(i) + ": " + r.rejected);
        why[i] = r.rejected;
        if (r.positions.empty()) r.positions.assign(3 * nv, NAN);  // not simulated (its body alone)
      }
      gt_npy.write_row(i, r.positions);
      stats[i] = r.stats;
      if (i < preview.size()) preview[i] = std::move(r.positions);
      progress.update(++done);
    }, observe);
    gt_npy.finish();
    progress.finish();
    gt_seconds = progress.elapsed_s();
    for (size_t i = 0; i < preview.size(); ++i) write_preview(out, i, rig, poses[i], preview[i], map);
    // gt_0000_settle.png: pose 0's frames side by side — the drive, then the hold.
    if (!strip.empty()) write_frame_strip(out / "gt_0000_settle.png", rig.body_triangles(), rig.cloth_triangles(), strip);
    std::ostringstream csv;
    csv << "pose," << sim::kGroundTruthCsvColumns << ",rejected\n";
    for (size_t i = 0; i < num_poses; ++i) {
      const sim::GroundTruthStats& s = stats[i];
      csv << i << ',' << sim::ground_truth_csv(s) << ',' << dataset::one_line(why[i]) << '\n';
      settled += s.settled ? 1 : 0;
      worst.body_piercing = std::max(worst.body_piercing, s.body_piercing);
      worst.self_piercing = std::max(worst.self_piercing, s.self_piercing);
      worst.max_penetration = std::max(worst.max_penetration, s.max_penetration);
      worst.strain.p99_abs = std::max(worst.strain.p99_abs, s.strain.p99_abs);
      worst.frames = std::max(worst.frames, s.frames);
      sim_seconds += s.seconds;
    }
    write_text(out / "drape.csv", csv.str());
  }

  using io::json_round;
  io::Json json = {{"body", "mannequin"},
                   {"seed", seed},
                   {"poses", num_poses},
                   {"wrists", wrists},
                   {"joints", nj},
                   {"shirt_vertices", nv},
                   {"shirt_triangles", shirt.triangles.size() / 3},
                   {"kdsm_tets", kdsm.tets.num_tets()},
                   {"gt", gt}};
  if (gt) {
    const sim::PlausibilityLimits& l = gt_config.limits;
    json["gt_revision"] = sim::kSimulatorRevision;
    json["gt_self_collision"] = gt_config.sim.self_collision;
    json["gt_body_smoothing"] = gt_config.body_smoothing;
    json["gt_max_body_piercing"] = l.max_body_piercing;
    json["gt_max_self_piercing"] = l.max_self_piercing;
    json["gt_require_settled"] = l.require_settled;
    if (l.max_body_self_piercing != UINT32_MAX) json["gt_max_body_self_piercing"] = l.max_body_self_piercing;
    json["gt_seconds"] = json_round(gt_seconds);
    json["gt_settled"] = settled;
    json["gt_most_frames"] = worst.frames;
    json["gt_most_body_piercing"] = worst.body_piercing;
    json["gt_most_self_piercing"] = worst.self_piercing;
    json["gt_deepest_mm"] = json_round(1e3 * worst.max_penetration);
    json["gt_worst_strain_p99"] = json_round(worst.strain.p99_abs);
    json["gt_failures"] = failures;
    json["gt_rejected"] = rejected;
  }
  write_text(out / "sample.json", io::json_text(json, 2) + "\n");

  std::printf("kdsm sample: %zu poses, shirt %zu vertices, KDSM %zu tets → %s\n", num_poses, nv,
              kdsm.tets.num_tets(), out.string().c_str());
  if (gt) {
    std::printf("  ground truth: %.1f s, %.2f poses/s (%.1f s of simulation per pose and thread); %zu of %zu "
                "settled, at most %u body-piercing and %u self-piercing edges, deepest %.2f mm, worst |strain| "
                "p99 %.3f; %zu rejected, %zu failed; previews gt_0000.png …\n",
                gt_seconds, double(num_poses) / gt_seconds, sim_seconds / double(num_poses), settled, num_poses,
                worst.body_piercing, worst.self_piercing, 1e3 * worst.max_penetration, worst.strain.p99_abs,
                rejected.size(), failures.size());
  }
  return 0;
}

}  // namespace kdsm::cli
