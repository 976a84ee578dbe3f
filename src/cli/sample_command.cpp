// `kdsm sample`: the built-in sample world on disk (DESIGN.md §7) — the mannequin body, its
// KDSM, the T-shirt, random poses and, with --gt, the ground-truth drape of every pose.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "body/gltf_export.h"
#include "body/mannequin.h"
#include "cli/commands.h"
#include "cli/progress.h"
#include "cloth/drape.h"
#include "cloth/pixel_image.h"
#include "cloth/pixel_map.h"
#include "cloth/tshirt.h"
#include "dataset/pose_sampler.h"
#include "error.h"
#include "io/atomic_file.h"
#include "io/mesh_render.h"
#include "io/npy.h"
#include "kdsm/build.h"

namespace kdsm::cli {

const char* const kSampleHelp =
    "usage: kdsm sample --out DIR [--poses N] [--seed S] [--gt] [--threads T] [--previews K]\n"
    "                   [--wrists] [--quiet]\n"
    "\n"
    "Writes the built-in sample world to DIR:\n"
    "  body.glb           the mannequin: skeleton, skinned T-pose mesh (glTF 2.0, metres, Y up)\n"
    "  model.kdsm         its KDSM at default build settings (and build.json)\n"
    "  tshirt.obj         the T-shirt rest mesh, texture coordinates = front|back pixel atlas\n"
    "  tshirt_pixels.png  the rest positions as front|back pixel images\n"
    "  joints.txt         the skeleton's joint names, one per line, in index order\n"
    "  rotations.npy      N×J×4 float32: each pose's local joint rotations, quaternions w,x,y,z\n"
    "  inputs.npy         N×90 float32: the network input (3×3 rotations of T_j for Spine,\n"
    "                     Spine1, Spine2, Neck, LeftShoulder, LeftArm, LeftForeArm,\n"
    "                     RightShoulder, RightArm, RightForeArm; row-major)\n"
    "With --gt, the ground-truth drape of every pose (a quasi-static cloth solve started from\n"
    "the shirt skinned through the KDSM; src/cloth/drape.h):\n"
    "  gt.npy             N×V×3 float32, metres, model frame\n"
    "  gt_NNNN.obj/.png   the first K poses (--previews, default 4) as OBJ and as a PNG:\n"
    "                     skinned through the KDSM | draped, front, and draped from the left\n"
    "  drape.csv          per pose: depth below the body, mean move from the skinned start,\n"
    "                     mean |strain|, contacts, milliseconds\n"
    "and sample.json, the settings and counts. Poses: random upper-body poses within joint\n"
    "limits (src/dataset/pose_sampler.h), seeded (--seed, default 1; --wrists adds wrist\n"
    "bends); default 200. Threads: every core (--threads). Every file is written atomically.\n";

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

// gt_NNNN.obj, gt_NNNN.png (skinned through the KDSM, orange, beside the drape, blue,
// front view) and gt_NNNN_left.png (the drape from the character's left).
void write_preview(const std::filesystem::path& out, size_t i, const cloth::DrapeRig& rig,
                   const body::Pose& pose, std::span<const float> draped, const cloth::PixelMap& map) {
  if (draped.empty() || !std::isfinite(draped[0])) return;
  char stem[32];
  std::snprintf(stem, sizeof(stem), "gt_%04zu", i);
  const auto triangles = rig.cloth_triangles();
  cloth::write_obj((out / (std::string(stem) + ".obj")).string(), draped, triangles, cloth::atlas_uv(map));
  std::vector<float> skinned = rig.skin_through_kdsm(pose);
  const std::vector<float> body = rig.skin_body(pose);
  std::vector<float> body_left = body;
  for (size_t v = 0; v < skinned.size() / 3; ++v) skinned[3 * v] -= 0.9f;
  for (size_t v = 0; v < body_left.size() / 3; ++v) body_left[3 * v] -= 0.9f;
  const io::RenderMesh front[] = {{body_left, rig.body_triangles(), {205, 205, 205}},
                                  {skinned, triangles, {225, 140, 80}},
                                  {body, rig.body_triangles(), {205, 205, 205}},
                                  {draped, triangles, {80, 135, 220}}};
  const io::View front_view[] = {io::View::kFront};
  io::write_render_png(out / (std::string(stem) + ".png"), front, front_view, {});
  const io::RenderMesh side[] = {{body, rig.body_triangles(), {205, 205, 205}},
                                 {draped, triangles, {80, 135, 220}}};
  const io::View left_view[] = {io::View::kLeft};
  io::write_render_png(out / (std::string(stem) + "_left.png"), side, left_view, {});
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
  const uint64_t seed = args.integer("--seed", 1, 0, UINT64_MAX);
  const bool gt = args.flag("--gt");
  const int threads = int(args.integer("--threads", 0, 0, 1024));
  const size_t previews = size_t(args.integer("--previews", 4, 0, 1000));
  const bool wrists = args.flag("--wrists");
  const bool quiet = args.flag("--quiet");
  args.finish();
  if (!out_arg) throw Error("cli", ErrorKind::kUsage, "kdsm sample needs --out DIR");
  const std::filesystem::path out = make_dir(*out_arg);
  remove_old_gt(out);
  auto say = [&](const std::string& line) {
    if (!quiet) std::fprintf(stderr, "%s\n", line.c_str());
  };

  // Body and KDSM.
  const body::Body body = body::make_mannequin();
  body::write_glb(out / "body.glb", body);
  const build::BuildConfig build_config = build::BuildConfig::defaults();
  build::BuildReport build_report;
  const build::Kdsm kdsm = build::run_build(build_config, body, &build_report,
                                            [&](const std::string& line) { say("build: " + line); });
  build::write_kdsm((out / "model.kdsm").string(), kdsm);
  write_text(out / "build.json", build::report_json(build_config, kdsm, build_report));

  // T-shirt and its pixel map.
  const cloth::Tshirt shirt = cloth::make_tshirt_cached({}, body, cloth::shirt_cache_dir());
  const cloth::PixelMap map = cloth::make_pixel_map(shirt.vertices, shirt.triangles, 128);
  cloth::write_obj((out / "tshirt.obj").string(), shirt.vertices, shirt.triangles, cloth::atlas_uv(map));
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

  // Ground truth.
  std::vector<std::string> failures;
  double gt_seconds = 0, solve_seconds = 0, worst_depth = 0, mean_move = 0, mean_strain = 0;
  if (gt) {
    const cloth::DrapeConfig drape = cloth::DrapeConfig::defaults();
    const cloth::DrapeRig rig(kdsm, shirt.vertices, shirt.triangles, drape);
    io::NpyRowWriter gt_npy(out / "gt.npy", num_poses, {nv, 3});
    std::vector<cloth::DrapeStats> stats(num_poses);
    Progress progress("gt", num_poses, quiet);
    size_t done = 0;
    std::vector<std::vector<float>> preview(std::min(previews, num_poses));
    cloth::run_drape(rig, drape, poses, threads, [&](size_t i, cloth::DrapeResult&& r) {
      if (!r.error.empty()) {  // recorded, and its row is NaN: the batch goes on
        failures.push_back("pose " + std::to_string(i) + ": " + r.error);
        r.positions.assign(3 * nv, NAN);
      }
      gt_npy.write_row(i, r.positions);
      stats[i] = r.stats;
      if (i < preview.size()) preview[i] = std::move(r.positions);
      progress.update(++done);
    });
    gt_npy.finish();
    progress.finish();
    gt_seconds = progress.elapsed_s();
    for (size_t i = 0; i < preview.size(); ++i) write_preview(out, i, rig, poses[i], preview[i], map);
    std::ostringstream csv;
    csv << "pose,depth_mm,mean_move_cm,mean_abs_strain,contacts,ms\n";
    for (size_t i = 0; i < num_poses; ++i) {
      const cloth::DrapeStats& s = stats[i];
      csv << i << ',' << 1e3 * s.max_penetration << ',' << 1e2 * s.mean_from_start << ','
          << s.mean_abs_strain << ',' << s.contacts << ',' << 1e3 * s.seconds << '\n';
      worst_depth = std::max(worst_depth, s.max_penetration);
      mean_move += s.mean_from_start / double(num_poses);
      mean_strain += s.mean_abs_strain / double(num_poses);
      solve_seconds += s.seconds;
    }
    write_text(out / "drape.csv", csv.str());
  }

  std::ostringstream json;
  json << "{\n  \"body\": \"mannequin\", \"seed\": " << seed << ", \"poses\": " << num_poses
       << ", \"wrists\": " << (wrists ? "true" : "false") << ",\n  \"joints\": " << nj
       << ", \"shirt_vertices\": " << nv << ", \"shirt_triangles\": " << shirt.triangles.size() / 3
       << ", \"kdsm_tets\": " << kdsm.tets.num_tets() << ",\n  \"gt\": " << (gt ? "true" : "false");
  if (gt) {
    json << ", \"gt_seconds\": " << gt_seconds << ", \"gt_worst_depth_mm\": " << 1e3 * worst_depth
         << ", \"gt_mean_move_cm\": " << 1e2 * mean_move << ", \"gt_mean_abs_strain\": " << mean_strain
         << ",\n  \"gt_failures\": [";
    for (size_t i = 0; i < failures.size(); ++i) {
      std::string text;
      for (char c : failures[i]) {
        if (c == '"' || c == '\\') text += '\\';
        text += c;
      }
      json << (i ? ", " : "") << '"' << text << '"';
    }
    json << "]";
  }
  json << "\n}\n";
  write_text(out / "sample.json", json.str());

  std::printf("kdsm sample: %zu poses, shirt %zu vertices, KDSM %zu tets → %s\n", num_poses, nv,
              kdsm.tets.num_tets(), out.string().c_str());
  if (gt) {
    std::printf("  ground truth: %.1f s, %.1f poses/s (%.0f ms of solve per pose and thread), mean move "
                "from the skinned start %.2f cm, mean |strain| %.3f, deepest %.2f mm; "
                "%zu failed; previews gt_0000.png …\n",
                gt_seconds, double(num_poses) / gt_seconds, 1e3 * solve_seconds / double(num_poses),
                1e2 * mean_move, mean_strain, 1e3 * worst_depth, failures.size());
  }
  return 0;
}

}  // namespace kdsm::cli
