// `kdsm simulate`: the cloth simulated continuously through a motion clip (issue 18; the
// paper's CMU sequences), with no part of the KDSM in it — PLY frames of cloth and body,
// cloth.npy and per-frame plausibility figures.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "base/error.h"
#include "body/bvh_import.h"
#include "body/gltf_import.h"
#include "cli/commands.h"
#include "cli/progress.h"
#include "cli/sim_pictures.h"
#include "cloth/cloth_import.h"
#include "dataset/manifest.h"
#include "dataset/pose_sampler.h"
#include "io/atomic_file.h"
#include "io/json_write.h"
#include "io/mesh_io.h"
#include "io/npy.h"
#include "io/ply.h"
#include "kdsm/build.h"
#include "sample/mannequin.h"
#include "sample/tshirt.h"
#include "sim/ground_truth.h"

namespace kdsm::cli {
namespace fs = std::filesystem;

const char* const kSimulateHelp =
    "usage: kdsm simulate (--motion FILE.bvh [--name-map FILE] | --poses FILE.npy [--fps F])\n"
    "                     --out DIR [--body FILE.glb | --kdsm FILE] [--cloth REST.obj|.ply]\n"
    "                     [--start F] [--frames N] [--every K] [--judge-every K]\n"
    "                     [--no-self-collision] [--body-smoothing N] [--quiet]\n"
    "\n"
    "Simulates the cloth through a motion, continuously (src/sim/ground_truth.h): the cloth\n"
    "starts at rest on the body in its rest pose, the body is driven to the clip's first\n"
    "frame and held until the cloth settles (the lead-in, as for a pose of `generate`), then\n"
    "the clip plays frame after frame, the body's pose slerped between frames over substeps\n"
    "of 1/960 s. Where the body moves faster than 1 cm a substep the clip is slowed there\n"
    "(more substeps; the frame is flagged), so the cloth is never passed through.\n"
    "\n"
    "  --motion FILE.bvh   a BVH clip, retargeted by joint name (--name-map: 'bvh_name\n"
    "                      body_name' lines); its frame time is the clip's\n"
    "  --poses FILE.npy    N×J×4 float32 local joint rotations (w, x, y, z), played at --fps\n"
    "                      frames per second (default 30)\n"
    "  --body / --kdsm     the body (a glTF, or the body inside a KDSM); default the mannequin\n"
    "  --cloth             the rest cloth on that body; default the sample T-shirt\n"
    "  --start F, --frames N   simulate clip frames F … F+N−1 (default all)\n"
    "  --every K           write every K-th frame's PLYs (default 1; 0: none)\n"
    "  --judge-every K     the plausibility figures of every K-th frame (default 1)\n"
    "  --no-self-collision  no cloth–cloth contact (on by default; src/sim/self_collision.h)\n"
    "  --body-smoothing N  delta-mush passes over the skinned collision body (default 8;\n"
    "                      0: skinning as it is; src/sim/delta_mush.h)\n"
    "\n"
    "Writes to DIR, as the frames come (an interrupted run keeps what it wrote):\n"
    "  frames/cloth_NNNN.ply, frames/body_NNNN.ply   the cloth and the collision body\n"
    "                      (the body decimated as the cloth saw it), model frame, metres\n"
    "  frames.csv          per frame: time, substeps, slowed, cloth edges piercing the body\n"
    "                      and the cloth, depth inside the body (mm), strain p99 and max\n"
    "and at the end cloth.npy (N×V×3 float32), preview.png (six frames, front) and\n"
    "simulate.json (inputs, settings, the lead-in, totals).\n";

namespace {

void make_dir(const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw Error("simulate", ErrorKind::kIo, "cannot create " + dir.string() + ": " + ec.message());
}

}  // namespace

int run_simulate(Args& args) {
  const std::optional<std::string> out_arg = args.value("--out"), motion_arg = args.value("--motion"),
                                   poses_arg = args.value("--poses"), name_map = args.value("--name-map"),
                                   body_arg = args.value("--body"), kdsm_arg = args.value("--kdsm"),
                                   cloth_arg = args.value("--cloth");
  const double fps = args.real("--fps", 30, 0, 10000);
  const size_t start = size_t(args.integer("--start", 0, 0, 100'000'000));
  const std::optional<uint64_t> count = args.optional_integer("--frames", 1, 100'000'000);
  const size_t every = size_t(args.integer("--every", 1, 0, 100'000'000));
  const int judge_every = int(args.integer("--judge-every", 1, 0, 100'000'000));
  const bool self_collision = !args.flag("--no-self-collision"), quiet = args.flag("--quiet");
  (void)args.flag("--self-collision");  // the default now; still accepted
  const int body_smoothing = int(args.integer("--body-smoothing", uint64_t(sim::GroundTruthConfig{}.body_smoothing), 0, 1000));
  args.finish();
  if (!out_arg) throw Error("cli", ErrorKind::kUsage, "kdsm simulate needs --out DIR");
  if (bool(motion_arg) == bool(poses_arg)) throw Error("cli", ErrorKind::kUsage, "kdsm simulate needs one of --motion FILE.bvh, --poses FILE.npy");
  if (body_arg && kdsm_arg) throw Error("cli", ErrorKind::kUsage, "--body and --kdsm: give one");
  if (name_map && !motion_arg) throw Error("cli", ErrorKind::kUsage, "--name-map goes with --motion");
  auto say = [&](const std::string& line) {
    if (!quiet) std::fprintf(stderr, "simulate: %s\n", line.c_str());
  };

  // The body and the cloth.
  const body::Body body = kdsm_arg ? build::read_kdsm(*kdsm_arg).body : body_arg ? body::load_gltf(*body_arg) : sample::make_mannequin();
  std::vector<float> rest;
  std::vector<uint32_t> triangles;
  if (cloth_arg) {
    const io::TriMesh mesh = io::read_mesh(*cloth_arg);
    cloth::check_rest_mesh(mesh, *cloth_arg);
    rest = mesh.vertices;
    triangles = mesh.triangles;
  } else {
    const sample::Tshirt shirt = sample::make_tshirt_cached({}, body, sample::shirt_cache_dir());
    rest = shirt.vertices;
    triangles = shirt.triangles;
  }
  const std::string body_name = kdsm_arg ? *kdsm_arg : body_arg ? *body_arg : "mannequin";
  const std::string cloth_name = cloth_arg ? *cloth_arg : "sample T-shirt";

  // The motion.
  body::Animation clip;
  std::string motion_name;
  if (motion_arg) {
    body::RetargetConfig rc;
    if (name_map) rc.name_map = body::load_name_map(*name_map);
    clip = body::retarget(body::load_bvh(*motion_arg), body.skeleton, rc);
    motion_name = *motion_arg;
  } else {
    std::vector<std::string> errors;
    clip.frames = dataset::read_pose_rotations(*poses_arg, body.skeleton, errors);
    for (size_t i = 0; i < errors.size(); ++i) {
      if (!errors[i].empty()) throw Error("simulate", ErrorKind::kInput, errors[i]);  // it names the file
    }
    for (size_t i = 0; i < clip.frames.size(); ++i) clip.times.push_back(double(i) / fps);
    motion_name = *poses_arg;
  }
  if (clip.frames.empty()) throw Error("simulate", ErrorKind::kInput, motion_name + ": no frames");
  if (start >= clip.frames.size()) {
    throw Error("cli", ErrorKind::kUsage, "--start " + std::to_string(start) + ": " + motion_name + " has " +
                                              std::to_string(clip.frames.size()) + " frames");
  }
  const size_t n = std::min<size_t>(count ? size_t(*count) : SIZE_MAX, clip.frames.size() - start);
  clip.frames.erase(clip.frames.begin(), clip.frames.begin() + ptrdiff_t(start));
  clip.frames.resize(n);
  clip.times.erase(clip.times.begin(), clip.times.begin() + ptrdiff_t(start));
  clip.times.resize(n);

  const fs::path out = *out_arg;
  make_dir(every > 0 ? out / "frames" : out);
  sim::GroundTruthConfig config;
  config.sim.self_collision = self_collision;
  config.body_smoothing = body_smoothing;
  say("building the simulation: " + body_name + ", " + cloth_name + " (" + std::to_string(rest.size() / 3) + " vertices)");
  const sim::GroundTruthRig rig(body, rest, triangles, config);
  say(motion_name + ": " + std::to_string(n) + " frames from " + std::to_string(start) + ", " +
      std::to_string(n > 1 ? clip.times.back() - clip.times.front() : 0.0) + " s");

  const size_t nv = rig.num_vertices();
  io::NpyRowWriter cloth_npy(out / "cloth.npy", n, {nv, 3});
  std::ofstream csv(out / "frames.csv");
  if (!csv) throw Error("simulate", ErrorKind::kIo, "cannot write " + (out / "frames.csv").string());
  csv << "frame,clip_frame,time_s,substeps,slowed,judged,body_piercing,self_piercing,depth_mm,strain_p99,strain_max,body_self_piercing\n";
  std::vector<std::pair<std::vector<float>, std::vector<float>>> strip;
  std::vector<float> row(3 * nv);
  size_t slowed = 0, judged = 0;
  sim::GroundTruthStats worst;
  Progress progress("simulate", n, quiet);
  say("lead-in: from the rest pose to frame " + std::to_string(start) + ", then the hold");
  const sim::GroundTruthStats lead = rig.simulate_motion(clip, [&](const sim::MotionFrame& f) {
    for (size_t i = 0; i < row.size(); ++i) row[i] = float(f.cloth[i]);
    cloth_npy.write_row(f.index, row);
    char name[32];
    std::snprintf(name, sizeof name, "%04zu.ply", start + f.index);
    if (every > 0 && f.index % every == 0) {
      io::write_ply_mesh(out / "frames" / ("cloth_" + std::string(name)), row, rig.cloth_triangles());
      io::write_ply_mesh(out / "frames" / ("body_" + std::string(name)), f.body, rig.body_triangles());
    }
    const sim::GroundTruthStats& s = f.stats;
    char line[256];
    std::snprintf(line, sizeof line, "%zu,%zu,%.5f,%d,%d,%d,%u,%u,%.3f,%.4f,%.4f,%u\n", f.index, start + f.index,
                  clip.times[f.index], f.substeps, f.slowed ? 1 : 0, f.judged ? 1 : 0, s.body_piercing, s.self_piercing,
                  1e3 * s.max_penetration, s.strain.p99_abs, s.strain.max, s.body_self_piercing);
    csv << line << std::flush;
    slowed += f.slowed ? 1 : 0;
    if (f.judged) {
      ++judged;
      worst.body_piercing = std::max(worst.body_piercing, s.body_piercing);
      worst.self_piercing = std::max(worst.self_piercing, s.self_piercing);
      worst.max_penetration = std::max(worst.max_penetration, s.max_penetration);
      worst.strain.p99_abs = std::max(worst.strain.p99_abs, s.strain.p99_abs);
      worst.strain.max = std::max(worst.strain.max, s.strain.max);
    }
    // Six frames spread over the clip for the preview.
    const size_t slots = std::min<size_t>(6, n);
    for (size_t k = strip.size(); k < slots && f.index == k * (n - 1) / std::max<size_t>(slots - 1, 1); ++k) {
      strip.emplace_back(std::vector<float>(f.body.begin(), f.body.end()), row);
    }
    progress.update(f.index + 1);
  }, judge_every);
  progress.finish();
  cloth_npy.finish();
  if (!csv.good()) throw Error("simulate", ErrorKind::kIo, "writing " + (out / "frames.csv").string() + " failed");
  if (!strip.empty()) write_frame_strip(out / "preview.png", rig.body_triangles(), rig.cloth_triangles(), strip);

  using io::json_round;
  const io::Json json = {
      {"body", body_name},
      {"cloth", cloth_name},
      {"motion", motion_name},
      {"start", start},
      {"frames", n},
      {"cloth_vertices", nv},
      {"substep_s", json_round(config.sim.substep())},
      {"self_collision", self_collision},
      {"lead_in", {{"frames", lead.frames}, {"drive_frames", lead.drive_frames}, {"settled", lead.settled}}},
      {"slowed_frames", slowed},
      {"judged_frames", judged},
      {"most_body_piercing", worst.body_piercing},
      {"most_self_piercing", worst.self_piercing},
      {"deepest_mm", json_round(1e3 * worst.max_penetration)},
      {"worst_strain_p99", json_round(worst.strain.p99_abs)},
      {"worst_strain_max", json_round(worst.strain.max)},
      {"seconds", json_round(lead.seconds)}};
  io::write_atomically(out / "simulate.json", [&](std::ostream& o) { o << io::json_text(json, 2) << "\n"; });
  std::printf("kdsm simulate: %zu frames of %s in %.1f s (%.2f frames/s); lead-in %d frames, %s; %zu slowed; "
              "at most %u body-piercing and %u self-piercing edges, deepest %.2f mm, worst |strain| p99 %.3f → %s\n",
              n, motion_name.c_str(), lead.seconds, double(n) / lead.seconds, lead.frames,
              lead.settled ? "settled" : "not settled", slowed, worst.body_piercing, worst.self_piercing,
              1e3 * worst.max_penetration, worst.strain.p99_abs, out.string().c_str());
  return 0;
}

}  // namespace kdsm::cli
