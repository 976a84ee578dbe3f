// `kdsm generate` and `kdsm merge`: the dataset in bulk (src/dataset/generate.h).
#include <zlib.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <regex>
#include <sstream>

#include "body/bvh_import.h"
#include "body/gltf_import.h"
#include "body/mannequin.h"
#include "cli/commands.h"
#include "cli/ground_truth_source.h"
#include "cli/progress.h"
#include "cloth/cloth_import.h"
#include "cloth/tshirt.h"
#include "dataset/generate.h"
#include "dataset/pose_sampler.h"
#include "dataset/stage_table.h"
#include "error.h"
#include "io/mesh_io.h"
#include "io/npy.h"
#include "io/ply.h"
#include "kdsm/build.h"

namespace kdsm::cli {
namespace fs = std::filesystem;

const char* const kGenerateHelp =
    "usage: kdsm generate --out DIR [data] [--methods LIST] [--poses N] [--seed S]\n"
    "                     [--backend cpu|vulkan|auto] [--threads T] [--batch B]\n"
    "                     [--image-size R] [--dtype float32|float16] [--table-poses K|all]\n"
    "                     [--shard I/N] [--resume] [--on-error skip|stop] [--previews K]\n"
    "                     [--threshold CM] [--quiet]\n"
    "\n"
    "Makes the training data of the paper: for every pose its ground truth, the displacement\n"
    "d(θ) of each method and its front/back pixel images, as numpy arrays in DIR.\n"
    "\n"
    "Data (none: the built-in sample — the mannequin's KDSM, built once and kept as\n"
    "DIR/model.kdsm, the sample T-shirt, --poses N random poses (default 10000), and their\n"
    "ground truth simulated from the rest pose, src/sim/ground_truth.h):\n"
    "  --kdsm FILE | --body FILE.glb   a KDSM from `kdsm build`, or a body to build one for\n"
    "  --cloth REST.obj|.ply           the rest cloth (default: the sample T-shirt on the body)\n"
    "  --poses FILE.npy                N×J×4 float32 local joint rotations (w, x, y, z)\n"
    "  --motion FILE.bvh               poses from a BVH motion, retargeted by joint name\n"
    "  --gt FILE.npy | DIR             N×V×3 float32 ground truth, or a folder of one OBJ/PLY per\n"
    "                                  pose (the last digits of a name give its pose); without\n"
    "                                  it the ground truth is simulated here and kept as gt.npy;\n"
    "                                  a pose it judges implausible is rejected: out of the\n"
    "                                  split, named in the manifest, its cloth kept in gt.npy\n"
    KDSM_GROUND_TRUTH_OPTIONS_HELP
    "Settings:\n"
    "  --methods LIST    of hybrid, method1, method2, uvn (Method 2's body-surface offsets,\n"
    "                    the Jin et al. baseline's target); default hybrid\n"
    "  --image-size R    pixel images R×R (default 128); --dtype their dtype (default float32)\n"
    "  --batch B         poses per chunk, the unit of writing, resuming and device batches\n"
    "                    (default 256)\n"
    "  --table-poses K   vertex errors of Table 1 on about K poses spread evenly (default 500;\n"
    "                    all: every pose); ‖Δd‖ and the hybrid's states count every pose\n"
    "  --shard I/N       only the I-th of N equal shares of the poses (0 ≤ I < N), into its own\n"
    "                    DIR; `kdsm merge` joins the shards\n"
    "  --resume          continue an interrupted run in DIR: finished chunks are checked\n"
    "                    against their CRC-32s and kept, damaged ones redone\n"
    "  --on-error skip   a failing pose is recorded in the manifest, its rows are NaN, the\n"
    "                    run goes on (default); stop: the first one ends the run (exit 3)\n"
    "  --threshold CM    the hybrid's validation distance (default 1)\n"
    "\n"
    "Writes inputs.npy (N×90), rotations.npy (N×J×4), d_<m>.npy (N×V×3), images_<m>.npy\n"
    "(N×6×R×R), gt.npy when simulated, mask.npy, stats.csv, table1.md/.json, split.json,\n"
    "previews/*.png and manifest.json (src/dataset/generate.h). While running, arrays are\n"
    "*.part files; they are renamed, and manifest.json written, only when every pose is done.\n"
    "Ctrl-C finishes the current chunk and stops (exit 130; --resume continues).\n"
    "Exit codes: 0 done, 2 usage (or DIR holds another run), 3 bad input (a missing or\n"
    "malformed file, a topology mismatch, an empty KDSM; with --on-error stop a failed pose),\n"
    "5 i/o (disk full, unwritable DIR), 6 Vulkan device, 130 interrupted.\n";

const char* const kMergeHelp =
    "usage: kdsm merge --out DIR SHARD_DIR...\n"
    "\n"
    "Joins the finished shards of one `kdsm generate --shard I/N` job into one dataset in DIR,\n"
    "checking that their settings and inputs agree and that their pose ranges tile the whole\n"
    "set. The result equals the unsharded run's arrays byte for byte.\n";

namespace {

uint32_t crc_floats(std::span<const float> v, uint32_t crc = 0) {
  return uint32_t(crc32(crc, reinterpret_cast<const Bytef*>(v.data()), uInt(v.size_bytes())));
}
uint32_t crc_u32(std::span<const uint32_t> v, uint32_t crc = 0) {
  return uint32_t(crc32(crc, reinterpret_cast<const Bytef*>(v.data()), uInt(v.size_bytes())));
}

std::string hex(uint32_t v) {
  char b[16];
  std::snprintf(b, sizeof(b), "%08x", v);
  return b;
}

std::string quoted(const std::string& s) {
  std::string o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    o += c;
  }
  return o + "\"";
}

// The sample KDSM, built at default settings or loaded from `cache` when it was built so.
build::Kdsm sample_kdsm(const fs::path& cache, bool quiet) {
  const body::Body body = body::make_mannequin();
  const build::BuildConfig config = build::BuildConfig::defaults();
  const std::string want = build::settings_json(config, body);
  if (fs::exists(cache)) {
    try {
      build::Kdsm k = build::read_kdsm(cache.string());
      if (k.settings_json == want) return k;
    } catch (const Error&) {
    }
    if (!quiet) std::fprintf(stderr, "generate: %s was built otherwise; rebuilding\n", cache.c_str());
  }
  build::Kdsm k = build::run_build(config, body, nullptr, [&](const std::string& line) {
    if (!quiet) std::fprintf(stderr, "build: %s\n", line.c_str());
  });
  build::write_kdsm(cache.string(), k);
  return k;
}


// The shard spec "I/N".
std::pair<size_t, size_t> parse_shard(const std::string& s) {
  const std::regex form("([0-9]{1,9})/([0-9]{1,9})");
  std::smatch m;
  if (!std::regex_match(s, m, form)) {
    throw Error("cli", ErrorKind::kUsage, "--shard " + s + ": expected I/N, e.g. 0/4");
  }
  const size_t i = std::stoul(m[1]), n = std::stoul(m[2]);
  if (n == 0 || i >= n) {
    throw Error("cli", ErrorKind::kUsage, "--shard " + s + ": needs 0 ≤ I < N (the shards are 0/" + std::to_string(n) +
                                              " … " + std::to_string(n ? n - 1 : 0) + "/" + std::to_string(n) + ")");
  }
  return {i, n};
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

int run_generate(Args& args) {
  const std::optional<std::string> out_arg = args.value("--out");
  const std::optional<std::string> kdsm_arg = args.value("--kdsm"), body_arg = args.value("--body");
  const std::optional<std::string> cloth_arg = args.value("--cloth"), motion_arg = args.value("--motion");
  const std::optional<std::string> gt_arg = args.value("--gt"), poses_arg = args.value("--poses");
  const std::optional<std::string> shard_arg = args.value("--shard");
  const GroundTruthOptions gt_options = read_ground_truth_options(args);
  dataset::GenerateSettings settings;
  settings.methods = dataset::parse_methods(args.text("--methods", "hybrid"));
  settings.seed = args.integer("--seed", 1, 0, UINT64_MAX);
  settings.threads = int(args.integer("--threads", 0, 0, 1024));
  settings.chunk = size_t(args.integer("--batch", 256, 1, 1'000'000));
  settings.image_size = uint32_t(args.integer("--image-size", 128, 8, 2048));
  const std::string dtype = args.text("--dtype", "float32");
  if (dtype != "float32" && dtype != "float16") {
    throw Error("cli", ErrorKind::kUsage, "--dtype " + dtype + ": float32 or float16");
  }
  settings.float16 = dtype == "float16";
  const std::string table = args.text("--table-poses", "500");
  if (table != "all" && !std::regex_match(table, std::regex("[1-9][0-9]{0,11}"))) {
    throw Error("cli", ErrorKind::kUsage, "--table-poses " + table + ": a pose count ≥ 1, or all");
  }
  settings.table_poses = table == "all" ? 0 : size_t(std::stoull(table));
  settings.previews = size_t(args.integer("--previews", 4, 0, 1000));
  const std::string on_error = args.text("--on-error", "skip");
  if (on_error != "skip" && on_error != "stop") {
    throw Error("cli", ErrorKind::kUsage, "--on-error " + on_error + ": skip or stop");
  }
  settings.stop_on_error = on_error == "stop";
  if (const auto cm = args.value("--threshold")) {
    char* end = nullptr;
    const double v = std::strtod(cm->c_str(), &end);
    if (!end || *end || !(v > 0) || v > 100) throw Error("cli", ErrorKind::kUsage, "--threshold " + *cm + ": a distance in cm, 0 < x ≤ 100");
    settings.hybrid.threshold = float(v / 100);
  }
  settings.kernels = read_backend_options(args);
  const bool resume = args.flag("--resume"), quiet = args.flag("--quiet");
  args.finish();
  if (!out_arg) throw Error("cli", ErrorKind::kUsage, "kdsm generate needs --out DIR");
  if (kdsm_arg && body_arg) throw Error("cli", ErrorKind::kUsage, "--kdsm and --body: give one");
  if (motion_arg && poses_arg) throw Error("cli", ErrorKind::kUsage, "--motion and --poses: give one");
  // What can be refused without the inputs is refused before they are loaded.
  const std::optional<std::pair<size_t, size_t>> shard =
      shard_arg ? std::optional(parse_shard(*shard_arg)) : std::nullopt;
  const fs::path out = *out_arg;
  dataset::check_output_folder(out, resume);
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec) throw Error("generate", ErrorKind::kIo, "cannot create " + out.string() + ": " + ec.message());
  auto say = [&](const std::string& line) {
    if (!quiet) std::fprintf(stderr, "generate: %s\n", line.c_str());
  };

  // The KDSM.
  dataset::GenerateJob job;
  build::Kdsm kdsm;
  std::string inputs;
  if (kdsm_arg) {
    kdsm = build::read_kdsm(*kdsm_arg);
    inputs += "\"kdsm\": " + quoted(*kdsm_arg);
  } else if (body_arg) {
    kdsm = build::run_build(build::BuildConfig::defaults(), body::load_gltf(*body_arg), nullptr,
                            [&](const std::string& line) { say("build: " + line); });
    inputs += "\"body\": " + quoted(*body_arg);
  } else {
    kdsm = sample_kdsm(out / "model.kdsm", quiet);
    inputs += "\"kdsm\": \"sample (mannequin, default build settings)\"";
  }
  if (kdsm.tets.num_tets() == 0) throw Error("generate", ErrorKind::kInput, "the KDSM has no tets");
  job.kdsm = &kdsm;
  const body::Skeleton& skeleton = kdsm.body.skeleton;

  // The cloth.
  if (cloth_arg) {
    const io::TriMesh rest = io::read_mesh(*cloth_arg);
    cloth::check_rest_mesh(rest, *cloth_arg);
    job.rest_cloth = rest.vertices;
    job.triangles = rest.triangles;
    inputs += ", \"cloth\": " + quoted(*cloth_arg);
  } else {
    const cloth::Tshirt shirt = cloth::make_tshirt_cached({}, kdsm.body, cloth::shirt_cache_dir());
    job.rest_cloth = shirt.vertices;
    job.triangles = shirt.triangles;
    inputs += ", \"cloth\": \"sample T-shirt\"";
  }
  const size_t nv = job.rest_cloth.size() / 3;

  // The poses.
  std::vector<std::string> pose_error;
  if (poses_arg && !std::regex_match(*poses_arg, std::regex("[0-9]{1,9}"))) {
    job.poses = dataset::read_pose_rotations(*poses_arg, skeleton, pose_error);
    inputs += ", \"poses\": " + quoted(*poses_arg);
  } else if (motion_arg) {
    const body::Animation motion = body::retarget(body::load_bvh(*motion_arg), skeleton);
    job.poses = motion.frames;
    if (job.poses.empty()) throw Error("generate", ErrorKind::kInput, *motion_arg + ": no frames");
    inputs += ", \"motion\": " + quoted(*motion_arg);
  } else {
    const size_t n = poses_arg ? std::stoul(*poses_arg) : 10000;
    if (n == 0) throw Error("cli", ErrorKind::kUsage, "--poses 0: at least one pose");
    dataset::PoseSampler sampler(skeleton, settings.seed);
    for (size_t i = 0; i < n; ++i) job.poses.push_back(sampler.next().pose);
    inputs += ", \"poses\": \"" + std::to_string(n) + " sampled (seed " + std::to_string(settings.seed) + ")\"";
  }
  pose_error.resize(job.poses.size());
  const size_t total = job.poses.size();

  // The ground truth.
  std::unique_ptr<GroundTruthSource> rig;
  std::shared_ptr<io::NpyRowReader> gt_npy;
  // The run's progress (made below, once its range is known): poses done, counted after
  // each chunk and, while the simulator works through a chunk (a chunk of 256 poses takes
  // half an hour on two cores), after each pose it finishes.
  std::unique_ptr<Progress> progress;
  std::atomic<size_t> progress_done{0};
  dataset::GtLoader loader;
  if (gt_arg && fs::is_directory(*gt_arg)) {
    loader = folder_gt(*gt_arg, total, nv);
    inputs += ", \"gt\": " + quoted(*gt_arg);
  } else if (gt_arg) {
    gt_npy = std::make_shared<io::NpyRowReader>(*gt_arg);
    const std::vector<size_t>& s = gt_npy->shape();
    if (s.size() != 3 || s[1] != nv || s[2] != 3) {
      std::string dims;
      for (size_t d : s) dims += (dims.empty() ? "" : "×") + std::to_string(d);
      throw Error("generate", ErrorKind::kInput,
                  *gt_arg + ": ground truth of shape " + dims + "; the cloth has " + std::to_string(nv) +
                      " vertices (expected N×" + std::to_string(nv) + "×3)");
    }
    if (s[0] != total) {
      throw Error("generate", ErrorKind::kInput, *gt_arg + ": " + std::to_string(s[0]) + " poses of ground truth for " +
                                                     std::to_string(total) + " poses");
    }
    loader = [gt_npy, nv](size_t first, size_t count, std::vector<std::vector<float>>& gt, std::vector<std::string>&,
                          std::vector<std::string>&) {
      const std::vector<float> rows = gt_npy->read_rows(first, count);
      for (size_t k = 0; k < count; ++k) gt[k].assign(rows.begin() + std::ptrdiff_t(k * 3 * nv), rows.begin() + std::ptrdiff_t((k + 1) * 3 * nv));
    };
    inputs += ", \"gt\": " + quoted(*gt_arg) + ", \"gt_bytes\": " + std::to_string(fs::file_size(*gt_arg));
  } else {
    try {
      rig = std::make_unique<GroundTruthSource>(gt_options, kdsm, job.rest_cloth, job.triangles);
    } catch (const Error& e) {  // name the cloth (a user's file) and the KDSM or body it missed
      if (e.kind() != ErrorKind::kInput) throw;
      throw Error(e.stage(), e.kind(),
                  (cloth_arg ? *cloth_arg : std::string("the sample T-shirt")) +
                      (gt_options.drape ? " in " : " on the body of ") +
                      (kdsm_arg ? *kdsm_arg : body_arg ? *body_arg : std::string("the sample KDSM")) + ": " + e.message());
    }
    job.gt_generated = true;
    rig->note_backend(settings.kernels.backend);
    if (rig->simulated()) job.gt_columns = sim::kGroundTruthCsvColumns;
    const int threads = settings.threads;
    loader = [&rig, &job, threads, &progress, &progress_done](size_t first, size_t count,
                                                              std::vector<std::vector<float>>& gt,
                                                              std::vector<std::string>& error,
                                                              std::vector<std::string>& csv) {
      rig->run(std::span(job.poses).subspan(first, count), threads, [&](size_t i, sim::GroundTruthResult&& r) {
                              if (progress) progress->update(progress_done.fetch_add(1) + 1);
                              if (!r.error.empty()) {
                                error[i] = "simulation: " + r.error;
                                return;
                              }
                              if (rig->simulated()) csv[i] = sim::ground_truth_csv(r.stats);
                              // A rejected pose is out of the split, its cloth kept in gt.npy to look at.
                              if (!r.rejected.empty()) error[i] = dataset::kRejectedPrefix + r.rejected;
                              gt[i] = std::move(r.positions);
                            });
    };
    inputs += ", \"gt\": " + quoted(rig->describe());
  }
  // Poses that could not be read fail alone.
  job.gt = [loader, &pose_error](size_t first, size_t count, std::vector<std::vector<float>>& gt,
                                 std::vector<std::string>& error, std::vector<std::string>& csv) {
    loader(first, count, gt, error, csv);
    for (size_t k = 0; k < count; ++k) {
      if (!pose_error[first + k].empty()) error[k] = pose_error[first + k];
    }
  };

  // The inputs' digest: what resume and merge check.
  uint32_t crc = crc_floats(kdsm.tets.vertices);
  crc = crc_u32(kdsm.tets.tets, crc);
  crc = crc_floats(kdsm.weights, crc);
  crc = crc_floats(job.rest_cloth, crc);
  crc = crc_u32(job.triangles, crc);
  for (const body::Pose& p : job.poses) {
    for (const Eigen::Quaterniond& q : p.local_rotations) {
      const float v[4] = {float(q.w()), float(q.x()), float(q.y()), float(q.z())};
      crc = crc_floats(v, crc);
    }
  }
  job.inputs_key = hex(crc) + " poses=" + std::to_string(total) + " vertices=" + std::to_string(nv) +
                   " gt=" + (job.gt_generated ? rig->describe() : *gt_arg);
  job.inputs_json = inputs + ", \"digest\": \"" + hex(crc) + "\"";

  job.begin = 0;
  job.end = total;
  if (shard) {
    const auto [i, n] = *shard;
    job.shard_index = i;
    job.shard_count = n;
    job.begin = total * i / n;
    job.end = total * (i + 1) / n;
    if (job.begin == job.end) throw Error("cli", ErrorKind::kUsage, "--shard " + *shard_arg + ": no poses in it");
  }
  say(std::to_string(job.end - job.begin) + " poses (" + std::to_string(job.begin) + ".." + std::to_string(job.end) +
      " of " + std::to_string(total) + "), cloth " + std::to_string(nv) + " vertices, KDSM " +
      std::to_string(kdsm.tets.num_tets()) + " tets");

  // The world travels with the data: inference and evaluation read DIR/model.kdsm and
  // DIR/cloth.ply. (Not over a finished dataset: run_generate refuses that below.)
  if (!fs::exists(out / "manifest.json")) {
    io::write_ply_mesh(out / "cloth.ply", job.rest_cloth, job.triangles);
    if ((kdsm_arg || body_arg) &&
        !(kdsm_arg && fs::exists(out / "model.kdsm") && fs::equivalent(*kdsm_arg, out / "model.kdsm"))) {
      build::write_kdsm((out / "model.kdsm").string(), kdsm);
    }
  }
  progress = std::make_unique<Progress>("generate", job.end - job.begin, quiet);
  size_t chunk_end = 0;  // the poses done after the last chunk
  const dataset::GenerateReport r = dataset::run_generate(job, settings, out, resume, [&](size_t done, size_t, bool kept) {
    progress_done = done;
    if (kept) {
      progress->resumed(done - chunk_end, done);
    } else {
      progress->update(done);
    }
    chunk_end = done;
  });
  progress->finish();
  if (r.interrupted) {
    std::fprintf(stderr, "kdsm generate: interrupted after %zu of %zu poses; run again with --resume to continue\n",
                 r.poses, job.end - job.begin);
    return 130;
  }
  const double compute = r.seconds - r.gt_seconds;
  std::printf("kdsm generate: %zu poses → %s on %s in %.1f s (ground truth %.1f s; the rest %.1f poses/s)%s\n",
              r.poses, out.string().c_str(), r.backend.c_str(), r.seconds, r.gt_seconds,
              compute > 0 ? double(r.poses - r.done_before) / compute : 0.0,
              r.done_before ? (", " + std::to_string(r.done_before) + " resumed").c_str() : "");
  if (!r.failures.empty()) {
    std::printf("  %zu failed poses (manifest.json lists them), first: pose %zu: %s\n", r.failures.size(),
                r.failures[0].first, r.failures[0].second.c_str());
  }
  std::printf("\nstages (this run's %zu poses, %zu chunks; manifest.json \"stages\"):\n%s", r.computed_poses,
              r.computed_chunks, dataset::stage_table_text(r.stages, r.computed_poses, r.computed_chunks).c_str());
  std::printf("%s", dataset::cpu_stages_note(r.stages).c_str());
  std::printf("\n%s", r.table.markdown().c_str());
  return 0;
}

int run_merge(Args& args) {
  const std::optional<std::string> out_arg = args.value("--out");
  const bool quiet = args.flag("--quiet");
  const std::vector<std::string> dirs = args.positional();
  args.finish();
  if (!out_arg || dirs.empty()) throw Error("cli", ErrorKind::kUsage, "usage: kdsm merge --out DIR SHARD_DIR...");
  std::vector<fs::path> shards(dirs.begin(), dirs.end());
  const dataset::GenerateReport r = dataset::merge_datasets(shards, *out_arg);
  if (!quiet) std::printf("kdsm merge: %zu shards, %zu poses → %s\n\n%s", shards.size(), r.poses, out_arg->c_str(),
                          r.table.markdown().c_str());
  return 0;
}


}  // namespace kdsm::cli
