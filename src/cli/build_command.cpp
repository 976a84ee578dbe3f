// `kdsm build`: body → KDSM, with the files a user opens and the later stages load.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <cstdio>
#include <filesystem>
#include <random>
#include <sstream>

#include "base/error.h"
#include "body/bvh_import.h"
#include "body/gltf_import.h"
#include "cli/commands.h"
#include "dataset/manifest.h"
#include "dataset/pose_sampler.h"
#include "io/atomic_file.h"
#include "io/json_write.h"
#include "io/npy.h"
#include "io/ply.h"
#include "io/vtu.h"
#include "kdsm/build.h"
#include "kdsm/cloth_reach.h"
#include "sample/mannequin.h"
#include "sample/pose_limits.h"

namespace kdsm::cli {

const char* const kBuildHelp =
    "usage: kdsm build (--sample | --body FILE.glb) --out DIR [options]\n"
    "\n"
    "Builds the KDSM of a body: its signed distance on a grid over the region, a red/green\n"
    "BCC tet mesh of the region thickened by δ, refined toward the band where cloth lives,\n"
    "and skinning weights for every tet vertex. Lengths are in centimetres.\n"
    "\n"
    "  --sample             the built-in mannequin (1.75 m, named skeleton)\n"
    "  --body FILE          a skinned glTF 2.0 character (.glb/.gltf)\n"
    "  --out DIR            where to write (created)\n"
    "  --region A,B,...     joints whose vertices make the region (default: the upper body,\n"
    "                       Hips,Spine,Spine1,Spine2,Neck,Left/RightShoulder,Arm,ForeArm)\n"
    "  --spacing CM         level-set grid spacing (default 1)\n"
    "  --thickness CM       δ, how far the KDSM reaches outside the body (default 12)\n"
    "  --tet-size CM        finest BCC cube size, the tets' long edge (default 2)\n"
    "  --levels N           red refinement levels below the coarse cubes (default 3)\n"
    "  --influences K       skinning weights kept per tet vertex, 1..8 (default 4)\n"
    "  --near-distance CM   tet vertices with φ below this take the nearest body surface's\n"
    "                       weights; the rest are harmonic (default 1)\n"
    "  --shell CM           > 0: only −shell < φ < near-distance takes them, the body's\n"
    "                       interior is harmonic too (default 0: all of it takes them).\n"
    "                       For Mixamo-style bodies: --shell 0.5 --near-distance 0\n"
    "                       --influences 8 (bench/RESULTS.md, issue 20, item 8)\n"
    "  --mesher bcc|tetgen  red/green BCC (default) or TetGen (KDSM_WITH_TETGEN builds)\n"
    "  --fit-gt DIR         choose δ from ground truth: DIR's gt.npy (N×V×3) and rotations.npy\n"
    "                       (a kdsm generate or simulate output); δ = the largest distance of\n"
    "                       a cloth vertex from the body in its own pose + --fit-margin,\n"
    "                       rounded up to 0.5 cm (poses the dataset failed are left out)\n"
    "  --fit-margin CM      added to the cloth's reach (default 1)\n"
    "  --fit-poses N        measure N of the poses, evenly spread (default 0: all; ~0.1 s a\n"
    "                       pose on the sample)\n"
    "  --report-poses N     skin the KDSM in N random upper-body poses (the pose sampler's\n"
    "                       joint limits) and report inverted tets, per pose and by the\n"
    "                       joint that dominates them\n"
    "  --report-animation NAME  the same for every frame of one of the body's animations\n"
    "  --report-bvh FILE    the same for every frame of a BVH motion, retargeted by joint\n"
    "                       name (--name-map FILE: 'bvh_name body_name' lines)\n"
    "  --seed S             seed of the report poses (default 1)\n"
    "  --backend, --device  kernel backend for the pose report (see kdsm --help)\n"
    "\n"
    "Writes DIR/model.kdsm (binary, versioned, checksummed; what later stages load),\n"
    "DIR/kdsm.vtu (ParaView: dominant joint per vertex, quality and level per tet),\n"
    "DIR/body.ply, DIR/kdsm.node + DIR/kdsm.ele (TetGen), DIR/build.json (counts, angle and\n"
    "volume ranges, settings, timings) and, with a pose report, DIR/pose_report.csv.\n";

namespace {

// An option in centimetres, in metres; absent: `fallback` (metres), untouched.
double cm(Args& args, const char* name, double fallback, double lo, double hi) {
  const std::optional<std::string> v = args.value(name);
  if (!v) return fallback;
  char* end = nullptr;
  const double x = std::strtod(v->c_str(), &end);
  if (end == v->c_str() || *end != '\0' || !(x >= lo && x <= hi)) {
    throw Error("cli", ErrorKind::kUsage,
                std::string(name) + " " + *v + ": expected centimetres from " + std::to_string(lo) +
                    " to " + std::to_string(hi));
  }
  return x / 100.0;
}

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  for (std::string item; std::getline(ss, item, ',');) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

// Per-pose count of tets whose skinned volume is ≤ 0.
void report_poses(const build::Kdsm& k, const std::vector<body::Pose>& poses,
                  const kernels::KernelOptions& options, const std::filesystem::path& csv) {
  kernels::Kernels kern = kernels::make_kernels(options);
  if (!kern.notice.empty()) std::fprintf(stderr, "%s\n", kern.notice.c_str());
  const uint32_t nj = uint32_t(k.body.skeleton.size());
  kern.lbs->set_rig({k.tets.vertices, k.joints, k.weights, k.influences, nj});
  std::vector<float> transforms;
  for (const body::Pose& p : poses) body::append_skinning_transforms(k.body.skeleton, p, transforms);
  std::vector<float> posed(poses.size() * k.tets.vertices.size());
  kern.lbs->run(transforms, {}, posed);
  std::ostringstream table;
  table << "pose,inverted_tets,fraction\n";
  std::printf("  pose report (%s): inverted tets after LBS\n    %6s %10s %10s\n",
              kernels::to_string(kern.backend), "pose", "inverted", "fraction");
  size_t total = 0;
  tetmesh::TetMesh m = k.tets;
  // Where the KDSM folds: inverted tets by the joint that dominates them (the largest
  // weight summed over the tet's four vertices).
  std::vector<uint32_t> dominant(m.num_tets(), 0);
  {
    std::vector<double> sum(nj, 0.0);
    for (size_t t = 0; t < m.num_tets(); ++t) {
      std::fill(sum.begin(), sum.end(), 0.0);
      for (int c = 0; c < 4; ++c) {
        const size_t v = m.tets[4 * t + size_t(c)];
        for (uint32_t i = 0; i < k.influences; ++i) sum[k.joints[v * k.influences + i]] += k.weights[v * k.influences + i];
      }
      dominant[t] = uint32_t(std::max_element(sum.begin(), sum.end()) - sum.begin());
    }
  }
  std::vector<size_t> by_joint(nj, 0), tets_of_joint(nj, 0);
  for (uint32_t j : dominant) ++tets_of_joint[j];
  for (size_t b = 0; b < poses.size(); ++b) {
    std::copy(posed.begin() + long(b * m.vertices.size()), posed.begin() + long((b + 1) * m.vertices.size()),
              m.vertices.begin());
    size_t inverted = 0;
    for (size_t t = 0; t < m.num_tets(); ++t) {
      const bool flipped = tetmesh::tet_volume(m, t) <= 0;
      inverted += flipped;
      by_joint[dominant[t]] += flipped;
    }
    total += inverted;
    const double fraction = double(inverted) / double(m.num_tets());
    std::printf("    %6zu %10zu %9.4f%%\n", b, inverted, 100 * fraction);
    table << b << ',' << inverted << ',' << fraction << '\n';
  }
  std::printf("    mean %.1f inverted tets per pose (%.4f%%)\n", double(total) / double(poses.size()),
              100.0 * double(total) / double(poses.size() * m.num_tets()));
  io::write_atomically(csv, [&](std::ostream& out) { out << table.str(); });
  std::vector<uint32_t> order(nj);
  for (uint32_t j = 0; j < nj; ++j) order[j] = j;
  std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return by_joint[a] > by_joint[b]; });
  std::printf("    by dominant joint (inverted per pose; share of that joint's tets):\n");
  for (size_t i = 0; i < std::min<size_t>(8, nj) && by_joint[order[i]] > 0; ++i) {
    const uint32_t j = order[i];
    std::printf("      %-24s %9.1f  %7.3f%%\n", k.body.skeleton.names[j].c_str(), double(by_joint[j]) / double(poses.size()),
                100.0 * double(by_joint[j]) / double(poses.size() * tets_of_joint[j]));
  }
}

// --fit-gt: δ from the ground truth in DIR (cloth_reach.h). Sets config's thickness and
// returns build.json's "fit" object.
std::string fit_thickness(const std::filesystem::path& dir, double margin, size_t at_most, const body::Body& body,
                          const kernels::KernelOptions& options, build::BuildConfig& config,
                          const std::function<void(const std::string&)>& progress) {
  const std::filesystem::path gt_path = dir / "gt.npy", rot_path = dir / "rotations.npy";
  for (const auto& p : {gt_path, rot_path}) {
    if (!std::filesystem::exists(p)) throw Error("fit", ErrorKind::kInput, p.string() + ": missing (--fit-gt needs gt.npy and rotations.npy)");
  }
  std::vector<std::string> pose_errors;
  const std::vector<body::Pose> all = dataset::read_pose_rotations(rot_path, body.skeleton, pose_errors);
  const io::NpyRowReader gt(gt_path);
  if (gt.shape().size() != 3 || gt.shape()[2] != 3) throw Error("fit", ErrorKind::kInput, gt_path.string() + ": not N×V×3");
  if (gt.rows() != all.size()) {
    throw Error("fit", ErrorKind::kInput, gt_path.string() + " has " + std::to_string(gt.rows()) + " poses, " +
                                              rot_path.string() + " " + std::to_string(all.size()));
  }
  // A finished dataset's failed poses (rejected ground truth is kept in gt.npy) are left out.
  std::vector<char> skip(all.size(), 0);
  for (size_t p = 0; p < all.size(); ++p) skip[p] = !pose_errors[p].empty();
  if (std::filesystem::exists(dir / "dataset.txt")) {
    const dataset::DatasetMeta meta = dataset::read_dataset_meta(dir);
    for (const auto& f : meta.failures) {
      if (f.first >= meta.begin && f.first - meta.begin < skip.size()) skip[f.first - meta.begin] = 1;
    }
  }
  std::vector<body::Pose> poses;
  std::vector<size_t> rows;
  for (size_t p = 0; p < all.size(); ++p) {
    if (!skip[p]) {
      poses.push_back(all[p]);
      rows.push_back(p);
    }
  }
  if (poses.empty()) throw Error("fit", ErrorKind::kInput, dir.string() + ": no usable pose to fit δ to");
  if (at_most > 0 && at_most < poses.size()) {  // evenly spread: pose i · n / at_most
    std::vector<body::Pose> some;
    std::vector<size_t> some_rows;
    for (size_t i = 0; i < at_most; ++i) {
      const size_t k = i * poses.size() / at_most;
      some.push_back(poses[k]);
      some_rows.push_back(rows[k]);
    }
    poses = std::move(some);
    rows = std::move(some_rows);
  }
  kernels::Kernels kern = kernels::make_kernels(options);
  if (!kern.notice.empty()) std::fprintf(stderr, "%s\n", kern.notice.c_str());
  const size_t nv = gt.shape()[1];
  // Each pose's row, read when measured; a non-finite value is named by file, row, vertex.
  auto row = [&](size_t i) {
    std::vector<float> g = gt.read_rows(rows[i], 1);
    for (size_t k = 0; k < g.size(); ++k) {
      if (!std::isfinite(g[k])) {
        throw Error("fit", ErrorKind::kInput, gt_path.string() + ": pose " + std::to_string(rows[i]) + " vertex " +
                                                  std::to_string(k / 3) + " is not finite");
      }
    }
    return g;
  };
  const build::ClothReach r = build::cloth_reach(body, poses, nv, row, kern, [&](size_t i) {
    if ((i + 1) % 100 == 0 || i + 1 == poses.size()) progress("fit: " + std::to_string(i + 1) + " of " + std::to_string(poses.size()) + " poses");
  });
  const double delta = std::ceil((r.max + margin) * 200.0 - 1e-9) / 200.0;
  if (delta > 0.30) {
    throw Error("fit", ErrorKind::kInput,
                gt_path.string() + ": pose " + std::to_string(rows[r.pose]) + " vertex " + std::to_string(r.vertex) +
                    " lies " + std::to_string(r.max * 100) + " cm from the body; the KDSM's thickness is at most 30 cm");
  }
  config.level_set.thickness = delta;
  char line[256];
  std::snprintf(line, sizeof(line), "fit: the cloth reaches %.2f cm from the body (pose %zu, vertex %zu; p99 %.2f, median %.2f cm) → δ = %.1f cm",
                r.max * 100, rows[r.pose], r.vertex, r.p99 * 100, r.p50 * 100, delta * 100);
  progress(line);
  auto cm = [](double v) { return io::json_round(v * 100); };
  const io::Json j = {{"gt", gt_path.string()},
                      {"poses", r.poses},
                      {"of", all.size()},
                      {"left_out", all.size() - poses.size()},
                      {"reach_max_cm", cm(r.max)},
                      {"reach_p99_cm", cm(r.p99)},
                      {"reach_median_cm", cm(r.p50)},
                      {"worst_pose", rows[r.pose]},
                      {"worst_vertex", r.vertex},
                      {"margin_cm", cm(margin)},
                      {"thickness_cm", cm(delta)}};
  return io::json_text(j);
}

}  // namespace

int run_build(Args& args) {
  const bool sample = args.flag("--sample");
  const std::optional<std::string> body_file = args.value("--body");
  const std::optional<std::string> out_dir = args.value("--out");
  build::BuildConfig config = build::BuildConfig::defaults();
  if (const auto region = args.value("--region")) config.level_set.region_joints = split(*region);
  // The library's defaults are the CLI's (a build with no options is the sample's model).
  config.level_set.spacing = cm(args, "--spacing", config.level_set.spacing, 0.2, 10.0);
  config.level_set.thickness = cm(args, "--thickness", config.level_set.thickness, 0.0, 30.0);
  config.red_green.fine_cube = cm(args, "--tet-size", config.red_green.fine_cube, 0.2, 20.0);
  config.red_green.levels = int(args.integer("--levels", uint64_t(config.red_green.levels), 0, 6));
  config.weights.influences = uint32_t(args.integer("--influences", config.weights.influences, 1, 8));
  config.weights.near_distance = cm(args, "--near-distance", config.weights.near_distance, -5.0, 10.0);
  config.weights.shell = cm(args, "--shell", config.weights.shell, 0.0, 30.0);
  config.mesher = args.text("--mesher", "bcc");
  const uint64_t report_n = args.integer("--report-poses", 0, 0, 10000);
  const std::optional<std::string> report_animation = args.value("--report-animation");
  const std::optional<std::string> report_bvh = args.value("--report-bvh");
  const std::optional<std::string> name_map = args.value("--name-map");
  const uint64_t seed = args.integer("--seed", sample::kPoseSeed, 0, UINT64_MAX);
  const std::optional<std::string> fit_gt = args.value("--fit-gt");
  const double fit_margin = cm(args, "--fit-margin", 0.01, 0.0, 30.0);
  const size_t fit_poses = size_t(args.integer("--fit-poses", 0, 0, 100000000));
  if (fit_gt && args.value("--thickness")) {
    throw Error("cli", ErrorKind::kUsage, "kdsm build takes --thickness or --fit-gt, not both");
  }
  const kernels::KernelOptions backend = read_backend_options(args);
  args.finish();
  if (sample == bool(body_file)) {
    throw Error("cli", ErrorKind::kUsage, "kdsm build needs exactly one of --sample and --body FILE");
  }
  if (!out_dir) throw Error("cli", ErrorKind::kUsage, "kdsm build needs --out DIR");

  const auto t0 = std::chrono::steady_clock::now();
  auto progress = [&](const std::string& line) {
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::fprintf(stderr, "[%6.1f s] %s\n", s, line.c_str());
  };
  const body::Body body = sample ? sample::make_mannequin() : body::load_gltf(*body_file);
  progress("body: " + body.source + ", " + std::to_string(body.skeleton.size()) + " joints, " +
           std::to_string(body.mesh.num_vertices()) + " vertices");

  const std::filesystem::path dir(*out_dir);
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw Error("io", ErrorKind::kIo, "cannot create " + dir.string() + ": " + ec.message());

  // The pose report's inputs are read before the build, so a bad one fails in seconds
  // and leaves no KDSM behind.
  std::vector<body::Pose> poses;
  if (report_animation) {
    bool found = false;
    for (const body::Animation& a : body.animations) {
      if (a.name == *report_animation) {
        poses = a.frames;
        found = true;
      }
    }
    if (!found) throw Error("cli", ErrorKind::kUsage, "no animation " + *report_animation + " in " + body.source);
  }
  if (report_bvh) {
    body::RetargetConfig rc;
    if (name_map) rc.name_map = body::load_name_map(*name_map);
    const body::Animation motion = body::retarget(body::load_bvh(*report_bvh), body.skeleton, rc);
    progress("motion: " + *report_bvh + ", " + std::to_string(motion.frames.size()) + " frames");
    poses.insert(poses.end(), motion.frames.begin(), motion.frames.end());
  }
  if (report_n > 0) {
    dataset::PoseSampler sampler(body.skeleton, seed);
    for (uint64_t i = 0; i < report_n; ++i) poses.push_back(sampler.next().pose);
  }

  std::string fit_json;
  if (fit_gt) fit_json = fit_thickness(*fit_gt, fit_margin, fit_poses, body, backend, config, progress);

  build::BuildReport report;
  const build::Kdsm k = build::run_build(config, body, &report, progress);
  report.fit_json = fit_json;

  build::write_kdsm((dir / "model.kdsm").string(), k);
  std::vector<io::VtuArray> point_data(2), cell_data(4);
  point_data[0].name = "dominant_joint";
  point_data[1].name = "dominant_weight";
  for (size_t v = 0; v < k.tets.num_vertices(); ++v) {
    point_data[0].values.push_back(k.joints[v * k.influences]);
    point_data[1].values.push_back(k.weights[v * k.influences]);
  }
  cell_data[0].name = "min_dihedral_deg";
  cell_data[1].name = "volume_cm3";
  cell_data[2].name = "level";
  cell_data[3].name = "green";
  for (size_t t = 0; t < k.tets.num_tets(); ++t) {
    const auto a = tetmesh::dihedral_angles(k.tets, t);
    cell_data[0].values.push_back(*std::min_element(a.begin(), a.end()));
    cell_data[1].values.push_back(tetmesh::tet_volume(k.tets, t) * 1e6);
    cell_data[2].values.push_back(k.tets.levels[t]);
    cell_data[3].values.push_back(k.tets.green[t]);
  }
  io::write_vtu(dir / "kdsm.vtu", k.tets.vertices, k.tets.tets, point_data, cell_data);
  io::write_ply_mesh(dir / "body.ply", k.body.mesh.vertices, k.body.mesh.triangles);
  io::write_tetgen(dir / "kdsm", k.tets.vertices, k.tets.tets);
  const std::string json = build::report_json(k, report);
  io::write_atomically(dir / "build.json", [&](std::ostream& out) { out << json; });
  progress("wrote model.kdsm, kdsm.vtu, body.ply, kdsm.node/.ele, build.json to " + dir.string());

  std::printf("kdsm build: %s → %zu tets, %zu vertices (%zu green tets), K=%u\n", body.source.c_str(),
              k.tets.num_tets(), k.tets.num_vertices(),
              size_t(std::count(k.tets.green.begin(), k.tets.green.end(), 1)), k.influences);
  std::printf("  dihedral angles %.1f°–%.1f°, volumes %.4f–%.3f cm³, edges %.2f–%.2f cm\n",
              report.quality.min_dihedral_deg, report.quality.max_dihedral_deg,
              report.quality.min_volume * 1e6, report.quality.max_volume * 1e6,
              report.quality.min_edge * 100, report.quality.max_edge * 100);
  std::printf("  times: level set %.1f s, tets %.1f s, weights %.1f s\n", report.level_set_s,
              report.mesh_s, report.weights_s);

  if (!poses.empty()) report_poses(k, poses, backend, dir / "pose_report.csv");
  return 0;
}

}  // namespace kdsm::cli
