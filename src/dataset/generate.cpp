// The dataset generator (generate.h): chunks of poses through ground truth, the three
// methods and the pixel images into .part arrays, one record per finished chunk.
#include "dataset/generate.h"

#include <omp.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <exception>
#include <fstream>
#include <future>
#include <map>
#include <memory>
#include <random>
#include <sstream>

#include "base/error.h"
#include "cloth/pixel_image.h"
#include "cloth/pixel_map.h"
#include "dataset/chunk_store.h"
#include "dataset/manifest.h"
#include "dataset/pose_rows.h"
#include "dataset/pose_sampler.h"
#include "dataset/stage_table.h"
#include "io/atomic_file.h"
#include "io/json_write.h"
#include "io/npy.h"

#ifndef KDSM_VERSION
#define KDSM_VERSION "unknown"
#endif

namespace kdsm::dataset {
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

std::atomic<bool> g_stop{false};

void on_sigint(int) { g_stop = true; }

double ms_since(Clock::time_point t) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
}

[[noreturn]] void fail(ErrorKind kind, const std::string& what) { throw Error("generate", kind, what); }

// The manifest's "timings" (an object's text).
std::string timings_json(const GenerateReport& r) {
  using io::json_round;
  const double rate = r.seconds > r.gt_seconds ? double(r.poses - r.done_before) / (r.seconds - r.gt_seconds) : 0.0;
  const io::Json j = {{"seconds", json_round(r.seconds)},
                      {"gt_seconds", json_round(r.gt_seconds)},
                      {"setup_seconds", json_round(r.setup_seconds)},
                      {"poses_per_second", json_round(rate)},
                      {"thread_ms",
                       {{"method1", json_round(r.ms_method1)},
                        {"method2", json_round(r.ms_method2)},
                        {"hybrid", json_round(r.ms_hybrid)},
                        {"table1", json_round(r.ms_table)},
                        {"images", json_round(r.ms_images)}}},
                      {"resumed_poses", r.done_before},
                      {"redone_chunks", r.redone_chunks},
                      {"device_fallbacks", r.device_fallbacks},
                      {"device_batch", r.device_batch},
                      {"threads", r.threads}};
  return io::json_text(j);
}

void write_text(const fs::path& path, const std::string& text) {
  io::write_atomically(path, [&](std::ostream& o) { o << text; });
}

}  // namespace

void request_stop() { g_stop = true; }

const char* method_name(GenMethod m) {
  switch (m) {
    case GenMethod::kMethod1: return "method1";
    case GenMethod::kMethod2: return "method2";
    case GenMethod::kHybrid: return "hybrid";
    case GenMethod::kUvn: return "uvn";
  }
  return "?";
}

std::vector<GenMethod> parse_methods(const std::string& list) {
  std::vector<GenMethod> out;
  std::stringstream in(list);
  std::string item;
  while (std::getline(in, item, ',')) {
    GenMethod m;
    if (item == "method1") m = GenMethod::kMethod1;
    else if (item == "method2") m = GenMethod::kMethod2;
    else if (item == "hybrid") m = GenMethod::kHybrid;
    else if (item == "uvn") m = GenMethod::kUvn;
    else throw Error("cli", ErrorKind::kUsage, "--methods: unknown method '" + item + "' (hybrid, method1, method2, uvn)");
    if (std::find(out.begin(), out.end(), m) != out.end()) {
      throw Error("cli", ErrorKind::kUsage, "--methods: '" + item + "' named twice");
    }
    out.push_back(m);
  }
  if (out.empty()) throw Error("cli", ErrorKind::kUsage, "--methods: no method named");
  return out;
}

std::string GenerateSettings::key() const {
  std::ostringstream o;
  o.precision(9);
  o << "methods=";
  for (size_t i = 0; i < methods.size(); ++i) o << (i ? "," : "") << method_name(methods[i]);
  o << " image=" << image_size << " dtype=" << (float16 ? "float16" : "float32") << " chunk=" << chunk
    << " seed=" << seed << " table_poses=" << table_poses << " threshold=" << hybrid.threshold
    << (hybrid.validation == embed::HybridValidation::kParentNearMorph
            ? std::string()
            : std::string(" validation=") + embed::validation_name(hybrid.validation))
    << " guard=" << hybrid.guard << " cotangent=" << hybrid.cotangent << " rounds=" << hybrid.max_rounds << " omega=" << hybrid.jacobi.omega
    << " tol=" << hybrid.jacobi.tolerance << " check=" << hybrid.jacobi.check_every;
  return o.str();
}

std::string split_json(size_t n, uint64_t seed, const std::vector<size_t>& failed, size_t begin, size_t end) {
  std::vector<size_t> order(n);
  for (size_t i = 0; i < n; ++i) order[i] = i;
  std::mt19937_64 rng(seed ^ 0x5eed5011ULL);
  for (size_t i = n; i > 1; --i) std::swap(order[i - 1], order[size_t(rng() % i)]);  // Fisher–Yates
  std::vector<size_t> kept;
  for (size_t p : order) {
    if (!std::binary_search(failed.begin(), failed.end(), p)) kept.push_back(p);
  }
  const size_t train = kept.size() * 8 / 10, val = kept.size() / 10;
  io::Json j = {{"seed", seed}, {"rows_from_pose", begin}};
  const char* names[3] = {"train", "val", "test"};
  const size_t cut[4] = {0, train, train + val, kept.size()};
  for (int s = 0; s < 3; ++s) {
    std::vector<size_t> rows;
    for (size_t k = cut[s]; k < cut[s + 1]; ++k) {
      if (kept[k] >= begin && kept[k] < end) rows.push_back(kept[k] - begin);
    }
    std::sort(rows.begin(), rows.end());
    j[names[s]] = rows;
  }
  return io::json_text(j) + "\n";
}

namespace {

// The workers that compute a chunk's rows: on the CPU one per thread (poses in parallel),
// on Vulkan one (the device's runs in turn), whose batches' host stages use the threads.
// Under --backend auto, a device that fails — while the workers are set up (the rigs and
// the mesh uploaded) or during a chunk — hands over to the CPU backend, which the rest of
// the run keeps; with --backend vulkan the failure ends the run (exit 6; --resume
// continues it).
class PoseWorkers {
 public:
  PoseWorkers(const GenerateJob& job, const GenerateSettings& settings, GenerateReport& report)
      : job_(job), settings_(settings), report_(report) {
    kernels::Kernels probe = kernels::make_kernels(settings.kernels);
    report.backend = probe.device_name;
    on_device_ = probe.backend == kernels::Backend::kVulkan;
    try {
      make(std::move(probe));
    } catch (const Error& e) {
      if (!may_fall_back(e)) throw;
      std::fprintf(stderr, "kdsm: the Vulkan device failed while setting up (%s); going on with the CPU backend\n",
                   e.message().c_str());
      fall_back_to_cpu();
    }
    report.device_batch = on_device_ ? device_batch() : 0;
    report.threads = host_threads_;
  }

  // The rows of poses [global_first, global_first + count) from their ground truth.
  std::vector<PoseRow> compute(const RowInputs& in, size_t global_first, size_t count,
                               const std::vector<std::vector<float>>& gt, const std::vector<std::string>& gt_error,
                               const std::vector<std::string>& gt_csv) {
    std::vector<PoseRow> rows(count);
    for (;;) {
      std::string device_error;
      // On the device, batches of device_batch() poses: each prepared, then its rows.
      const size_t step = on_device_ ? device_batch() : std::max<size_t>(count, 1);
      for (size_t b0 = 0; b0 < count && device_error.empty(); b0 += step) {
        const size_t b1 = std::min(count, b0 + step);
        if (on_device_) {
          device_error = prepare(global_first, b0, b1, gt, gt_error);
          if (device_error.empty()) device_error = device_rows(in, global_first, b0, b1, gt, gt_error, gt_csv, rows);
          continue;
        }
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads_)
        for (int64_t k = int64_t(b0); k < int64_t(b1); ++k) {
          const size_t i = size_t(k);
          try {
            rows[i] = compute_row(*workers_[size_t(omp_get_thread_num())].runner, in, global_first + i, gt[i],
                                  gt_error[i], gt_csv[i]);
          } catch (const std::exception& e) {  // compute_row lets only device failures out
#pragma omp critical(kdsm_generate_device_error)
            device_error = e.what();
          }
        }
      }
      if (device_error.empty()) return rows;
      if (!(on_device_ && settings_.kernels.backend == kernels::Backend::kAuto)) {
        throw Error("generate", ErrorKind::kDevice, device_error);
      }
      std::fprintf(stderr, "kdsm: the Vulkan device failed at pose %zu (%s); redoing that chunk and going on with the CPU backend\n",
                   global_first, device_error.c_str());
      fall_back_to_cpu();
    }
  }

  // Where each stage ran, over every worker's runs (those replaced after a failure too).
  std::vector<kernels::StageTally> stages() const {
    std::vector<kernels::StageTally> rows = retired_;
    add_stages(rows);
    return rows;
  }

 private:
  struct Worker {
    kernels::Kernels kernels;
    std::unique_ptr<embed::MethodsRunner> runner;
  };

  // The workers' stages into `rows` (a worker whose set-up failed has no runner).
  void add_stages(std::vector<kernels::StageTally>& rows) const {
    for (const Worker& w : workers_) {
      if (!w.runner) continue;
      for (const kernels::StageTally& row : w.runner->stages()) kernels::add_stage(rows, row);
    }
  }

  // On the device, the batch's three methods (MethodsRunner::prepare) for the poses whose
  // ground truth is there, finite and of the cloth's size (compute_row judges the others).
  // Returns a device failure's message, else "". Any other failure leaves the poses to
  // compute_row, which reports them one by one.
  std::string prepare(size_t global_first, size_t begin, size_t end, const std::vector<std::vector<float>>& gt,
                      const std::vector<std::string>& gt_error) {
    std::vector<const body::Pose*> poses;
    std::vector<std::span<const float>> gts;
    std::vector<uint64_t> indices;
    for (size_t i = begin; i < end; ++i) {
      if (!gt_error[i].empty() || gt[i].size() != job_.rest_cloth.size()) continue;
      // A non-finite ground truth fails its pose in compute_row: not worth a place in the batch
      // (its morph could sweep to the cap).
      if (!std::all_of(gt[i].begin(), gt[i].end(), [](float x) { return std::isfinite(x); })) continue;
      poses.push_back(&job_.poses[global_first + i]);
      gts.emplace_back(gt[i]);
      indices.push_back(global_first + i);
    }
    try {
      workers_[0].runner->prepare(poses, gts, indices);
    } catch (const Error& e) {
      if (e.kind() == ErrorKind::kDevice) return e.what();
    } catch (const std::exception&) {
    }
    return "";
  }

  // On the device, the rows of a prepared batch: each pose's methods from the one runner in
  // turn (its Table 1 embeddings run on the device), then the rest of the rows — the d's,
  // images, previews and CSV lines, host work alone — on host_threads_ threads. Returns a
  // device failure's message, else "".
  std::string device_rows(const RowInputs& in, size_t global_first, size_t begin, size_t end,
                          const std::vector<std::vector<float>>& gt, const std::vector<std::string>& gt_error,
                          const std::vector<std::string>& gt_csv, std::vector<PoseRow>& rows) {
    std::vector<PoseMethodsRow> methods(end - begin);
    try {
      for (size_t i = begin; i < end; ++i) {
        methods[i - begin] = run_pose_methods(*workers_[0].runner, in, global_first + i, gt[i], gt_error[i]);
      }
    } catch (const std::exception& e) {  // run_pose_methods lets only device failures out
      return e.what();
    }
#pragma omp parallel for schedule(dynamic, 1) num_threads(host_threads_)
    for (int64_t k = int64_t(begin); k < int64_t(end); ++k) {
      const size_t i = size_t(k);
      rows[i] = finish_row(in, global_first + i, std::move(methods[i - begin]), gt_csv[i]);
    }
    return "";
  }

  // Poses per device batch: --device-batch, else the chunk or fewer when a batch's arrays
  // would take more than half the device's memory (MethodsRunner::device_bytes_per_pose).
  size_t device_batch() const {
    const uint64_t memory = workers_[0].kernels.device_memory_bytes;
    const uint64_t per_pose = std::max<uint64_t>(1, workers_[0].runner->device_bytes_per_pose());
    const uint64_t fits = settings_.device_batch ? settings_.device_batch
                          : memory             ? std::max<uint64_t>(1, memory / 2 / per_pose)
                                               : settings_.chunk;
    return size_t(std::min<uint64_t>(settings_.chunk, fits));
  }

  bool may_fall_back(const Error& e) const {
    return on_device_ && settings_.kernels.backend == kernels::Backend::kAuto && e.kind() == ErrorKind::kDevice;
  }

  // Worker 0 takes `first` (the chosen backend's kernels); the others are CPU workers. The
  // rest KDSM's BVH and Method 2's anchors are built once for all of them
  // (embed::runner_setup), and their runners are set up in parallel.
  void make(kernels::Kernels first) {
    host_threads_ = settings_.threads > 0 ? settings_.threads : omp_get_max_threads();
    threads_ = on_device_ ? 1 : host_threads_;
    add_stages(retired_);
    workers_.clear();
    workers_.resize(size_t(threads_));
    for (size_t w = 0; w < workers_.size(); ++w) {
      if (w == 0) {
        workers_[w].kernels = std::move(first);
      } else {
        kernels::KernelOptions cpu = settings_.kernels;
        cpu.backend = kernels::Backend::kCpu;
        workers_[w].kernels = kernels::make_kernels(cpu);
      }
    }
    const embed::RunnerSetup setup = embed::runner_setup(*job_.kdsm, job_.rest_cloth);
    // A failure is rethrown as it was: a device failure keeps its kind, so --backend auto
    // can fall back (on the device there is one worker).
    std::exception_ptr failure;
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads_)
    for (int64_t w = 0; w < int64_t(workers_.size()); ++w) {
      try {
        workers_[size_t(w)].runner = std::make_unique<embed::MethodsRunner>(
            *job_.kdsm, job_.rest_cloth, job_.triangles, workers_[size_t(w)].kernels, settings_.seed,
            settings_.hybrid, &setup);
      } catch (...) {
#pragma omp critical(kdsm_generate_make)
        if (!failure) failure = std::current_exception();
      }
    }
    if (failure) std::rethrow_exception(failure);
    if (on_device_) workers_[0].runner->set_host_threads(host_threads_);
    const bool offsets = std::find(settings_.methods.begin(), settings_.methods.end(), GenMethod::kUvn) != settings_.methods.end();
    for (Worker& w : workers_) w.runner->set_method2_offsets(offsets);  // the baseline's target, only where written
  }

  void fall_back_to_cpu() {
    on_device_ = false;
    kernels::KernelOptions cpu = settings_.kernels;
    cpu.backend = kernels::Backend::kCpu;
    make(kernels::make_kernels(cpu));
    report_.backend = "cpu (after a Vulkan failure on " + report_.backend + ")";
    report_.device_batch = 0;
    ++report_.device_fallbacks;
  }

  const GenerateJob& job_;
  const GenerateSettings& settings_;
  GenerateReport& report_;
  bool on_device_ = false;
  int threads_ = 1;       // workers: on the device one, on the CPU one a thread
  int host_threads_ = 1;  // --threads: on the device, for the host stages of a batch
  std::vector<Worker> workers_;
  std::vector<kernels::StageTally> retired_;  // the stages of workers that are gone
};

void check_job(const GenerateJob& job, const GenerateSettings& settings) {
  if (!job.kdsm || job.kdsm->tets.num_tets() == 0) fail(ErrorKind::kInput, "the KDSM has no tets");
  if (job.rest_cloth.empty() || job.rest_cloth.size() % 3 || job.triangles.empty() || job.triangles.size() % 3) {
    fail(ErrorKind::kInput, "the rest cloth has no vertices or no triangles");
  }
  if (job.begin >= job.end || job.end > job.poses.size()) fail(ErrorKind::kUsage, "empty or bad pose range");
  if (settings.image_size < 8 || settings.image_size > 2048) fail(ErrorKind::kUsage, "--image-size must be 8..2048");
  if (settings.chunk == 0) fail(ErrorKind::kUsage, "--batch must be ≥ 1");
}

// The hybrid's threshold and validation rule as GenerateSettings::key spells them (for a
// merged table's text); what the key does not say stays at its default.
embed::HybridConfig hybrid_of_key(const std::string& key) {
  embed::HybridConfig c;
  std::istringstream in(key);
  std::string word;
  while (in >> word) {
    if (word.rfind("threshold=", 0) == 0) {
      char* end = nullptr;
      const float t = std::strtof(word.c_str() + 10, &end);
      if (end && *end == 0 && t > 0) c.threshold = t;
    } else if (word.rfind("validation=", 0) == 0) {
      for (embed::HybridValidation v : {embed::HybridValidation::kParentNearMorph, embed::HybridValidation::kMorphNearMethod2}) {
        if (word.substr(11) == embed::validation_name(v)) c.validation = v;
      }
    }
  }
  return c;
}

// What must agree between a run and its resume: settings, inputs, range.
std::string run_key(const GenerateJob& job, const GenerateSettings& settings) {
  return "settings " + settings.key() + "\ninputs " + job.inputs_key + "\nrange " + std::to_string(job.begin) + " " +
         std::to_string(job.end) + " " + std::to_string(job.poses.size()) + "\n";
}

// mask.npy: where the front and back images are covered.
void write_mask(const fs::path& out, const GenerateJob& job, const cloth::PixelMap& map) {
  const std::vector<uint8_t> covered = cloth::coverage_mask(map, job.rest_cloth, job.triangles);
  const std::vector<float> mask(covered.begin(), covered.end());
  const size_t shape[] = {2, map.resolution, map.resolution};
  io::write_npy(out / "mask.npy", mask, shape);
}

// The per-stage table: the ground truth, the workers' stages, the images.
std::vector<kernels::StageTally> stage_table(const GenerateJob& job, const GenerateReport& r, const PoseWorkers& workers) {
  kernels::KernelTally gt, images;
  gt.runs = images.runs = r.computed_poses;
  gt.host_ms = 1e3 * r.gt_seconds;
  images.host_ms = r.ms_images;
  // Generated here: simulated (with its plausibility columns) or the old drape; else read.
  const char* source = !job.gt_generated ? "ground truth (read)"
                       : job.gt_columns.empty() ? "ground truth (drape)" : "ground truth (simulator)";
  std::vector<kernels::StageTally> rows{{source, "cpu", gt}};
  for (const kernels::StageTally& row : workers.stages()) kernels::add_stage(rows, row);
  rows.push_back({"pixel images (rasteriser)", "cpu", images});
  return rows;
}

// The finished run's summaries and manifest (the arrays renamed into place first).
void write_summaries(const fs::path& out, const GenerateJob& job, const GenerateSettings& settings,
                     GenerateReport& report, const std::string& csv, std::vector<DatasetMeta::File> files) {
  write_text(out / "stats.csv", csv);
  write_text(out / "table1.md", report.table.markdown());
  write_text(out / "table1.json", report.table.json());
  std::vector<size_t> failed;
  for (const auto& f : report.failures) failed.push_back(f.first);
  std::sort(failed.begin(), failed.end());
  write_text(out / "split.json", split_json(job.poses.size(), settings.seed, failed, job.begin, job.end));
  DatasetMeta meta;
  meta.settings_key = settings.key();
  meta.inputs_key = job.inputs_key;
  meta.inputs_json = job.inputs_json;
  meta.backend = report.backend;
  meta.begin = job.begin;
  meta.end = job.end;
  meta.total = job.poses.size();
  meta.shard_index = job.shard_index;
  meta.shard_count = job.shard_count;
  meta.vertices = job.rest_cloth.size() / 3;
  meta.seed = settings.seed;
  meta.files = std::move(files);
  meta.table = report.table;
  meta.failures = report.failures;
  coverage_from_csv(csv, meta);
  report.uncovered = meta.uncovered;
  report.coverage_poses = meta.coverage_poses;
  meta.timings_json = timings_json(report);
  meta.stages_json = stage_table_json(report.stages, report.computed_poses, report.computed_chunks);
  write_dataset_meta(out, meta);
}

}  // namespace

GenerateReport run_generate(const GenerateJob& job, const GenerateSettings& settings, const fs::path& out,
                            bool resume, const std::function<void(size_t, size_t, bool)>& done) {
  const auto t_start = Clock::now();
  check_job(job, settings);
  const size_t rows = job.end - job.begin;
  ChunkStore store(out, run_key(job, settings), rows, dataset_arrays(job, settings), resume);
  std::error_code ec;
  fs::create_directories(out / "previews", ec);
  GenerateReport report;
  report.table.describe(settings.hybrid);  // the text's threshold and rule; add() keeps them
  const auto t_setup = Clock::now();
  PoseWorkers workers(job, settings, report);
  report.setup_seconds = ms_since(t_setup) / 1e3;
  const cloth::PixelMap map = cloth::make_pixel_map(job.rest_cloth, job.triangles, settings.image_size);
  write_mask(out, job, map);
  const RowInputs in{job, settings, map, out / "previews"};

  auto old_handler = std::signal(SIGINT, on_sigint);
  g_stop = false;
  std::string csv = stats_header(job);
  const size_t nchunks = (rows + settings.chunk - 1) / settings.chunk;
  size_t poses_done = 0;
  for (size_t c = 0; c < nchunks; ++c) {
    const size_t first = c * settings.chunk, count = std::min(settings.chunk, rows - first);
    const size_t gfirst = job.begin + first;
    ChunkRecord record;
    const bool kept = resume && [&] {  // a chunk an earlier run finished, its rows intact
      std::optional<ChunkRecord> r = store.finished(c, first, gfirst, count);
      if (r) record = std::move(*r);
      return r.has_value();
    }();
    if (kept) {
      report.done_before += count;
    } else {
      const auto t_gt = Clock::now();
      std::vector<std::vector<float>> gt(count);
      std::vector<std::string> gt_error(count), gt_csv(count);
      job.gt(gfirst, count, gt, gt_error, gt_csv);
      report.gt_seconds += ms_since(t_gt) / 1e3;
      std::vector<PoseRow> out_rows = workers.compute(in, gfirst, count, gt, gt_error, gt_csv);
      for (size_t k = 0; k < count; ++k) {
        const PoseRow& o = out_rows[k];
        if (!o.error.empty()) {
          record.failures.emplace_back(gfirst + k, o.error);
          if (settings.stop_on_error) fail(ErrorKind::kInput, "pose " + std::to_string(gfirst + k) + ": " + o.error);
        }
        record.table.add(o.table);
        record.rows.push_back(o.csv);
        report.ms_method1 += o.ms[0];
        report.ms_method2 += o.ms[1];
        report.ms_hybrid += o.ms[2];
        report.ms_table += o.ms[3];
        report.ms_images += o.ms[4];
      }
      // Written, checksummed and synced by the store's writer while the next chunk computes.
      store.write(c, first, gfirst, count, chunk_values(in, gfirst, out_rows, gt), record);
      report.computed_poses += count;
      ++report.computed_chunks;
    }
    for (const std::string& l : record.rows) csv += l + "\n";
    report.table.add(record.table);
    report.failures.insert(report.failures.end(), record.failures.begin(), record.failures.end());
    poses_done += count;
    if (done) done(poses_done, report.failures.size(), kept);
    if (g_stop && c + 1 < nchunks) {
      report.interrupted = true;
      break;
    }
  }
  store.wait();
  std::signal(SIGINT, old_handler);
  report.redone_chunks = store.redone_chunks();
  report.stages = stage_table(job, report, workers);
  report.poses = rows;
  report.seconds = ms_since(t_start) / 1e3;
  if (report.interrupted) return report;

  std::vector<DatasetMeta::File> files = store.finish();
  report.seconds = ms_since(t_start) / 1e3;
  write_summaries(out, job, settings, report, csv, std::move(files));
  store.close();
  return report;
}

GenerateReport merge_datasets(const std::vector<fs::path>& shards, const fs::path& out) {
  if (shards.empty()) fail(ErrorKind::kUsage, "kdsm merge needs shard directories");
  std::vector<std::pair<DatasetMeta, fs::path>> parts;
  for (const fs::path& d : shards) parts.emplace_back(read_dataset_meta(d), d);
  std::sort(parts.begin(), parts.end(), [](const auto& a, const auto& b) { return a.first.begin < b.first.begin; });
  const DatasetMeta& m0 = parts[0].first;
  size_t next = 0;
  for (const auto& part : parts) {
    const DatasetMeta& m = part.first;
    const fs::path& dir = part.second;  // not a structured binding: clang 14 cannot capture one
    auto bad = [&](const std::string& why) { fail(ErrorKind::kInput, dir.string() + ": " + why); };
    if (m.settings_key != m0.settings_key) bad("settings differ from " + parts[0].second.string() + "'s");
    if (m.inputs_key != m0.inputs_key) bad("inputs differ from " + parts[0].second.string() + "'s");
    if (m.total != m0.total) bad("a different pose count");
    if (m.files.size() != m0.files.size()) bad("other arrays");
    for (size_t f = 0; f < m.files.size(); ++f) {
      if (m.files[f].name != m0.files[f].name || m.files[f].dtype != m0.files[f].dtype ||
          std::vector<size_t>(m.files[f].shape.begin() + 1, m.files[f].shape.end()) !=
              std::vector<size_t>(m0.files[f].shape.begin() + 1, m0.files[f].shape.end())) {
        bad("array " + m.files[f].name + " differs in dtype or shape");
      }
    }
    if (m.begin != next) {
      bad(m.begin < next ? "poses from " + std::to_string(m.begin) + " overlap another shard"
                         : "poses " + std::to_string(next) + ".." + std::to_string(m.begin) + " are in no shard");
    }
    next = m.end;
  }
  if (next != m0.total) fail(ErrorKind::kInput, "poses " + std::to_string(next) + ".." + std::to_string(m0.total) + " are in no shard");
  std::error_code ec;
  fs::create_directories(out / "previews", ec);
  if (fs::exists(out / "manifest.json")) fail(ErrorKind::kUsage, out.string() + " already holds a dataset");
  // The world the shards share (their inputs digest agrees): the first shard's copy.
  for (const char* world : {"model.kdsm", "cloth.ply"}) {
    if (fs::exists(shards.front() / world)) fs::copy_file(shards.front() / world, out / world, fs::copy_options::overwrite_existing);
  }

  GenerateReport report;
  DatasetMeta meta = m0;
  meta.begin = 0;
  meta.end = meta.total;
  meta.shard_index = 0;
  meta.shard_count = 1;
  meta.failures.clear();
  meta.table = {};
  meta.table.describe(hybrid_of_key(m0.settings_key));
  std::string csv;
  for (const auto& [m, dir] : parts) {
    meta.table.add(m.table);
    meta.failures.insert(meta.failures.end(), m.failures.begin(), m.failures.end());
    std::ifstream in(dir / "stats.csv");
    std::string line;
    std::getline(in, line);  // the header: the first shard's (their inputs agree)
    if (csv.empty()) csv = line + "\n";
    while (std::getline(in, line)) csv += line + "\n";
    for (const auto& e : fs::directory_iterator(dir / "previews", ec)) {
      fs::copy_file(e.path(), out / "previews" / e.path().filename(), fs::copy_options::overwrite_existing, ec);
    }
  }
  fs::copy_file(parts[0].second / "mask.npy", out / "mask.npy", fs::copy_options::overwrite_existing, ec);
  if (ec) fail(ErrorKind::kIo, "cannot copy mask.npy into " + out.string() + ": " + ec.message());
  for (size_t f = 0; f < m0.files.size(); ++f) {
    std::vector<size_t> row_shape(m0.files[f].shape.begin() + 1, m0.files[f].shape.end());
    DatasetArray merged(out / m0.files[f].name, meta.total, row_shape, m0.files[f].dtype == "float16", false);
    for (const auto& [m, dir] : parts) {
      const fs::path src = dir / m0.files[f].name;
      const size_t offset = io::npy_data_offset(src);
      std::ifstream in(src, std::ios::binary);
      in.seekg(std::streamoff(offset));
      const size_t row = merged.row_bytes();
      std::vector<uint8_t> block;
      for (size_t r = m.begin; r < m.end;) {
        const size_t n = std::min<size_t>(m.end - r, std::max<size_t>(1, (64u << 20) / row));
        block.resize(n * row);
        if (!in.read(reinterpret_cast<char*>(block.data()), std::streamsize(block.size()))) {
          fail(ErrorKind::kInput, src.string() + ": shorter than its " + std::to_string(m.end - m.begin) + " rows");
        }
        merged.write_bytes(r, block);
        r += n;
      }
    }
    meta.files[f] = merged.finish(meta.total);
  }
  write_text(out / "stats.csv", csv);
  write_text(out / "table1.md", meta.table.markdown());
  write_text(out / "table1.json", meta.table.json());
  std::vector<size_t> failed;
  for (const auto& fl : meta.failures) failed.push_back(fl.first);
  std::sort(failed.begin(), failed.end());
  write_text(out / "split.json", split_json(meta.total, meta.seed, failed, 0, meta.total));
  coverage_from_csv(csv, meta);
  report.uncovered = meta.uncovered;
  report.coverage_poses = meta.coverage_poses;
  meta.timings_json = io::json_text(io::Json{{"merged_shards", parts.size()}});
  write_dataset_meta(out, meta);
  report.poses = meta.total;
  report.table = meta.table;
  report.failures = meta.failures;
  return report;
}

}  // namespace kdsm::dataset
