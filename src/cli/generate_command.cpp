// `kdsm generate` and `kdsm merge`: the dataset in bulk (src/dataset/generate.h).

#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <regex>
#include <sstream>

#include "base/error.h"
#include "body/bvh_import.h"
#include "body/gltf_import.h"
#include "cli/commands.h"
#include "cli/ground_truth_source.h"
#include "cli/progress.h"
#include "cloth/cloth_import.h"
#include "dataset/generate.h"
#include "dataset/generate_inputs.h"
#include "dataset/pose_sampler.h"
#include "dataset/stage_table.h"
#include "io/mesh_io.h"
#include "io/npy.h"
#include "io/ply.h"
#include "kdsm/build.h"
#include "sample/mannequin.h"
#include "sample/tshirt.h"
#include "sample/pose_limits.h"

namespace kdsm::cli {
namespace fs = std::filesystem;

const char* const kGenerateHelp =
    "usage: kdsm generate --out DIR [data] [--methods LIST] [--poses N] [--seed S]\n"
    "                     [--backend cpu|vulkan|auto] [--threads T] [--batch B] [--device-batch B]\n"
    "                     [--image-size R] [--dtype float32|float16] [--table-poses K|all]\n"
    "                     [--shard I/N] [--resume] [--on-error skip|stop] [--previews K]\n"
    "                     [--threshold CM] [--validation RULE] [--no-guard] [--quiet]\n"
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
    "  --name-map FILE                 with --motion: 'bvh_name body_name' lines for names\n"
    "                                  the body spells differently\n"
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
    "  --batch B         poses per chunk, the unit of writing and resuming; on Vulkan also\n"
    "                    the device batch, unless half the device's memory holds fewer\n"
    "                    (default 256)\n"
    "  --device-batch B  on Vulkan, poses per device batch (≤ --batch; default: sized to\n"
    "                    the device's memory)\n"
    "  --threads T       threads (default: all): on the CPU, poses in parallel; on Vulkan,\n"
    "                    a device batch's host stages (Method 1's choice, the hybrid's\n"
    "                    validation, the images) and the ground truth's simulation\n"
    "  --table-poses K   vertex errors of Table 1 on about K poses spread evenly (default 500;\n"
    "                    all: every pose); ‖Δd‖ and the hybrid's states count every pose\n"
    "  --shard I/N       only the I-th of N equal shares of the poses (0 ≤ I < N), into its own\n"
    "                    DIR; `kdsm merge` joins the shards\n"
    "  --resume          continue an interrupted run in DIR: finished chunks are checked\n"
    "                    against their CRC-32s and kept, damaged ones redone\n"
    "  --on-error skip   a failing pose is recorded in the manifest, its rows are NaN, the\n"
    "                    run goes on (default); stop: the first one ends the run (exit 3)\n"
    "  --threshold CM    the hybrid's validation distance (default 1)\n"
    "  --validation RULE what the hybrid validates a morphed vertex against:\n"
    "                    parent-near-morph (default: a parent within the threshold of its\n"
    "                    morphed position, whose Method 1 value it takes) or\n"
    "                    morph-near-method2 (the paper's words: its morphed position within\n"
    "                    the threshold of Method 2's, kept); src/embed/hybrid.h\n"
    "  --no-guard        keep every morphed value, even where Method 2's lands nearer the\n"
    "                    ground truth (default: the hybrid takes Method 2's there)\n"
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

}  // namespace

int run_generate(Args& args) {
  const std::optional<std::string> out_arg = args.value("--out");
  const std::optional<std::string> kdsm_arg = args.value("--kdsm"), body_arg = args.value("--body");
  const std::optional<std::string> cloth_arg = args.value("--cloth"), motion_arg = args.value("--motion");
  const std::optional<std::string> gt_arg = args.value("--gt"), poses_arg = args.value("--poses");
  const std::optional<std::string> shard_arg = args.value("--shard"), name_map_arg = args.value("--name-map");
  const GroundTruthOptions gt_options = read_ground_truth_options(args);
  dataset::GenerateSettings settings;
  settings.methods = dataset::parse_methods(args.text("--methods", "hybrid"));
  settings.seed = args.integer("--seed", sample::kPoseSeed, 0, UINT64_MAX);
  settings.threads = int(args.integer("--threads", 0, 0, 1024));
  settings.chunk = size_t(args.integer("--batch", 256, 1, 1'000'000));
  settings.device_batch = size_t(args.integer("--device-batch", 0, 0, 1'000'000));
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
  settings.hybrid.validation = embed::parse_validation(args.text("--validation", "parent-near-morph"));
  settings.hybrid.guard = !args.flag("--no-guard");
  settings.kernels = read_backend_options(args);
  const bool resume = args.flag("--resume"), quiet = args.flag("--quiet");
  args.finish();
  if (!out_arg) throw Error("cli", ErrorKind::kUsage, "kdsm generate needs --out DIR");
  if (kdsm_arg && body_arg) throw Error("cli", ErrorKind::kUsage, "--kdsm and --body: give one");
  if (motion_arg && poses_arg) throw Error("cli", ErrorKind::kUsage, "--motion and --poses: give one");
  if (name_map_arg && !motion_arg) throw Error("cli", ErrorKind::kUsage, "--name-map goes with --motion");
  for (const auto& [name, value] : {std::pair{"--kdsm", &kdsm_arg}, {"--body", &body_arg}, {"--cloth", &cloth_arg},
                                    {"--motion", &motion_arg}, {"--gt", &gt_arg}, {"--poses", &poses_arg},
                                    {"--name-map", &name_map_arg}}) {
    if (*value && (*value)->empty()) throw Error("cli", ErrorKind::kUsage, std::string(name) + " needs a value");
  }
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

  // The inputs. The run's progress (made once its range is known) counts poses after each
  // chunk and, while the simulator works through a chunk (256 poses take half an hour on
  // two cores), after each pose it finishes.
  dataset::GenerateSources sources;
  sources.kdsm = kdsm_arg.value_or("");
  sources.body = body_arg.value_or("");
  sources.cloth = cloth_arg.value_or("");
  sources.poses = poses_arg.value_or("");
  sources.motion = motion_arg.value_or("");
  sources.name_map = name_map_arg.value_or("");
  sources.gt = gt_arg.value_or("");
  sources.gt_options = gt_options;
  sources.shard = shard;
  sources.seed = settings.seed;
  sources.threads = settings.threads;
  sources.backend = settings.kernels.backend;
  std::unique_ptr<Progress> progress;
  std::atomic<size_t> progress_done{0};
  const dataset::GenerateInputs inputs(sources, out, say, [&] {
    if (progress) progress->update(progress_done.fetch_add(1) + 1);
  });
  const dataset::GenerateJob& job = inputs.job();
  say(std::to_string(job.end - job.begin) + " poses (" + std::to_string(job.begin) + ".." + std::to_string(job.end) +
      " of " + std::to_string(job.poses.size()) + "), cloth " + std::to_string(job.rest_cloth.size() / 3) +
      " vertices, KDSM " + std::to_string(inputs.kdsm().tets.num_tets()) + " tets");
  inputs.write_world(out);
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
  const double compute = r.seconds - r.gt_seconds - r.setup_seconds;  // "the rest": the methods, images, writing
  std::printf("kdsm generate: %zu poses → %s on %s in %.1f s (ground truth %.1f s, set-up %.1f s; the rest %.1f poses/s)%s\n",
              r.poses, out.string().c_str(), r.backend.c_str(), r.seconds, r.gt_seconds, r.setup_seconds,
              compute > 0 ? double(r.poses - r.done_before) / compute : 0.0,
              r.done_before ? (", " + std::to_string(r.done_before) + " resumed").c_str() : "");
  if (!r.failures.empty()) {
    std::printf("  %zu failed poses (manifest.json lists them), first: pose %zu: %s\n", r.failures.size(),
                r.failures[0].first, r.failures[0].second.c_str());
  }
  if (!r.uncovered.empty()) {
    size_t n = 0;
    for (const auto& u : r.uncovered) n += u.second;
    std::printf("  coverage: %zu of %zu poses have cloth vertices in no KDSM tet (%zu vertex·poses; "
                "manifest.json \"coverage\" names them), first: pose %zu, %zu vertices;\n"
                "  `kdsm build --fit-gt DIR` (DIR holding this ground truth's gt.npy and rotations.npy) chooses a "
                "thickness that reaches it\n",
                r.uncovered.size(), r.coverage_poses, n, r.uncovered[0].first, r.uncovered[0].second);
  } else if (r.coverage_poses > 0) {
    std::printf("  coverage: every cloth vertex of the %zu poses lies in a KDSM tet\n", r.coverage_poses);
  }
  const std::string threads = std::to_string(r.threads) + (r.threads == 1 ? " thread" : " threads");
  const std::string batches =
      r.device_batch ? ", device batches of " + std::to_string(r.device_batch) + ", host stages on " + threads : "";
  std::printf("\nstages (this run's %zu poses, %zu chunks%s; manifest.json \"stages\"):\n%s", r.computed_poses,
              r.computed_chunks, batches.c_str(),
              dataset::stage_table_text(r.stages, r.computed_poses, r.computed_chunks).c_str());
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
