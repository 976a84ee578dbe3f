#pragma once
// The dataset generator behind `kdsm generate` (DESIGN.md §7–8): for every pose of a range
// (the whole set, or one shard of it), its ground truth, the three methods' displacements
// d(θ) and their pixel images, written as numpy arrays in chunks that survive a kill.
//
// Output directory (rows: the range's poses in order; V cloth vertices; R image size):
//   inputs.npy           rows×90 float32      network input (dataset::network_input)
//   rotations.npy        rows×J×4 float32     local joint rotations (w, x, y, z)
//   d_<m>.npy            rows×V×3 float32     d(θ) of method m (metres); uvn: Method 2's
//                                             body-surface offsets (U, V, N) instead
//   images_<m>.npy       rows×6×R×R f32|f16   d as front (0–2) and back (3–5) pixel images
//   gt.npy               rows×V×3 float32     the ground truth, when it was generated here
//   mask.npy             2×R×R float32        1 where the front / back image is covered
//   stats.csv            one line per pose    embedding, hybrid and timing figures
//   table1.md/.json      Table 1 over the range (vertex errors on a spread subset)
//   split.json           80/10/10 train/val/test rows, seeded, failed poses left out
//   previews/            PNGs of the first poses' images
//   manifest.json        inputs, settings, versions, shapes, CRC-32s, timings, failures
//   dataset.txt          the same facts, one per line, for `kdsm merge` and --resume
// While running: "<file>.part" for each array and chunks/chunk_NNNNNN.txt, one record per
// finished chunk (its rows' CRC-32 per file, its stats lines, its Table 1 terms), written
// to a temporary name and renamed once its rows are on disk (fsync). --resume re-reads
// each record, checks its rows' CRC-32 in the .part files, and redoes any chunk that does
// not match. The arrays are renamed into place, and manifest.json written, only when every
// chunk is done: a kill at any moment leaves no file that looks complete but is not.
//
// A failed pose (its ground truth missing or not finite, its drape failed, a method threw)
// is listed in the manifest with its reason, its rows are NaN, and the run goes on (unless
// stop_on_error). Memory: one chunk of poses at a time.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "body/body.h"
#include "dataset/chunk_store.h"  // check_output_folder
#include "dataset/manifest.h"
#include "embed/hybrid.h"
#include "embed/methods.h"
#include "kdsm/kdsm.h"
#include "kernels/kernels.h"

namespace kdsm::dataset {

enum class GenMethod { kMethod1, kMethod2, kHybrid, kUvn };
const char* method_name(GenMethod m);
// "hybrid,method1,method2,uvn" in any order and subset; throws kdsm::Error (kUsage).
std::vector<GenMethod> parse_methods(const std::string& list);

struct GenerateSettings {
  std::vector<GenMethod> methods{GenMethod::kHybrid};
  uint32_t image_size = 128;
  bool float16 = false;     // images_<m>.npy dtype
  size_t chunk = 256;       // poses per chunk (and at most per device batch)
  size_t device_batch = 0;  // on Vulkan, poses per device batch (≤ chunk); 0: sized to the device's memory
  int threads = 0;          // 0: every core
  uint64_t seed = 1;        // Method 1's choice, the split
  size_t table_poses = 500; // vertex errors of Table 1 on about this many poses, spread
                            // evenly (pose i when i % max(1, N / table_poses) == 0); 0: all
  size_t previews = 4;
  bool stop_on_error = false;
  kernels::KernelOptions kernels;
  embed::HybridConfig hybrid;
  // What must agree between a run and its resume, and between shards: one line.
  std::string key() const;
};

// Ground truth of poses [first, first + count) (global indices): gt[k] #V×3 or, for a pose
// that has none, empty with error[k] saying why; csv[k] the pose's values of
// GenerateJob::gt_columns (the simulator's plausibility figures), or empty. Throws
// kdsm::Error only for what stops the whole job (an unreadable file).
using GtLoader = std::function<void(size_t first, size_t count, std::vector<std::vector<float>>& gt,
                                    std::vector<std::string>& error, std::vector<std::string>& csv)>;

struct GenerateJob {
  const build::Kdsm* kdsm = nullptr;
  std::vector<float> rest_cloth;     // #V×3 u^{m_o}
  std::vector<uint32_t> triangles;   // #F×3
  std::vector<body::Pose> poses;     // all N poses of the dataset (every shard sees them)
  size_t begin = 0, end = 0;         // this run's range of them
  size_t shard_index = 0, shard_count = 1;
  GtLoader gt;
  bool gt_generated = false;         // gt comes from the simulator: write gt.npy
  // stats.csv's ground-truth columns (sim::kGroundTruthCsvColumns when simulated here),
  // placed before its last column, `error`; empty: none.
  std::string gt_columns;
  std::string inputs_key;            // digest of the inputs: must agree on resume and merge
  std::string inputs_json;           // the inputs for the manifest (a JSON object's text)
};

struct GenerateReport {
  size_t poses = 0, done_before = 0;   // rows; chunks' poses found finished by --resume
  size_t redone_chunks = 0;            // chunks --resume found damaged and redid
  size_t device_fallbacks = 0;         // --backend auto: the Vulkan device failed, the CPU took over
  std::vector<std::pair<size_t, std::string>> failures;  // global pose, reason
  embed::Table1 table;
  // Poses with cloth vertices in no deformed tet (pose, vertices), of coverage_poses
  // computed ones (manifest.json "coverage"; DatasetMeta).
  std::vector<std::pair<size_t, size_t>> uncovered;
  size_t coverage_poses = 0;
  double seconds = 0, gt_seconds = 0;
  // Of seconds: the workers' set-up (the rest KDSM's BVH, Method 2's anchors, each worker's
  // kernels and runner), paid once a run, however many poses it has.
  double setup_seconds = 0;
  double ms_method1 = 0, ms_method2 = 0, ms_hybrid = 0, ms_table = 0, ms_images = 0;  // summed
  bool interrupted = false;            // stopped by SIGINT after a finished chunk
  std::string backend;
  // Where each stage ran and what it cost (kernel_tally.h; stage_table.h prints it), over
  // this run's computed poses and chunks (not those --resume found finished).
  std::vector<kernels::StageTally> stages;
  size_t computed_poses = 0, computed_chunks = 0;
  // Poses per device batch on Vulkan (the chunk, or fewer to fit half the device's memory;
  // MethodsRunner::prepare); 0 on the CPU.
  size_t device_batch = 0;
  // Threads: on the CPU, the workers (a pose each); on Vulkan, those of a batch's host
  // stages (Method 1's choice, the hybrid's validation, the images) beside the one device worker.
  int threads = 0;
};

// done(poses_done, failures, kept) after each chunk (kept: a chunk an earlier run finished,
// found whole on resume; none of this run's work). Throws kdsm::Error for bad settings or
// inputs (kUsage/kInput), an existing dataset or unfinished run in `out` without resume
// (kUsage), i/o failures (kIo).
GenerateReport run_generate(const GenerateJob& job, const GenerateSettings& settings,
                            const std::filesystem::path& out, bool resume,
                            const std::function<void(size_t, size_t, bool)>& done = {});

// The train/val/test split of poses 0..n−1 less `failed` (sorted), seeded: 80/10/10 of a
// seeded permutation. Rows relative to `begin` for those in [begin, end).
std::string split_json(size_t n, uint64_t seed, const std::vector<size_t>& failed, size_t begin,
                       size_t end);

// `kdsm merge`: joins shard directories (each a finished run of one shard) into `out`,
// checking that their settings and inputs agree and that their ranges tile 0..N. Returns
// the merged report (table, failures). Throws kdsm::Error (kInput) naming the directory.
GenerateReport merge_datasets(const std::vector<std::filesystem::path>& shards,
                              const std::filesystem::path& out);

// Set by SIGINT (installed by run_generate): finish the current chunk and stop.
void request_stop();


}  // namespace kdsm::dataset
