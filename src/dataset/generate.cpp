// The dataset generator (generate.h): chunks of poses through ground truth, the three
// methods and the pixel images into .part arrays, one record per finished chunk.
#include "dataset/generate.h"

#include <omp.h>
#include <zlib.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <future>
#include <map>
#include <memory>
#include <random>
#include <sstream>

#include "cloth/pixel_image.h"
#include "cloth/pixel_map.h"
#include "dataset/pose_sampler.h"
#include "error.h"
#include "io/atomic_file.h"
#include "io/npy.h"
#include "dataset/manifest.h"
#include "dataset/stage_table.h"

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

uint32_t crc_of(std::span<const uint8_t> bytes, uint32_t crc = 0) {
  // zlib's crc32 takes uInt lengths: feed it in pieces.
  size_t at = 0;
  do {
    const size_t n = std::min<size_t>(bytes.size() - at, size_t(1) << 30);
    crc = uint32_t(crc32(crc, bytes.data() + at, uInt(n)));
    at += n;
  } while (at < bytes.size());
  return crc;
}

// One array of the dataset: its name and row shape, and the CRC-32 of its data so far.
struct ArrayFile {
  std::string name;  // "d_hybrid.npy"
  std::vector<size_t> row_shape;
  bool half = false;
  std::unique_ptr<io::NpyPartFile> file;
  uint32_t data_crc = 0;
  size_t data_bytes = 0;
  std::string dtype() const { return half ? "float16" : "float32"; }
};

// The whole file's CRC-32 from its header and the data CRC combined chunk by chunk.
uint32_t file_crc(const ArrayFile& a) {
  const std::string& h = a.file->header_bytes();
  const uint32_t head = crc_of({reinterpret_cast<const uint8_t*>(h.data()), h.size()});
  return uint32_t(crc32_combine(head, a.data_crc, z_off_t(a.data_bytes)));
}

// What one pose produced.
struct PoseOut {
  std::string error;
  std::vector<std::vector<float>> d, images;  // per requested method
  embed::Table1 table;
  std::string csv;
  double ms[5] = {0, 0, 0, 0, 0};  // method1, method2, hybrid, table, images
};

// stats.csv's columns, less the ground truth's (GenerateJob::gt_columns) and the last, error.
const char* const kCsvColumns =
    "pose,ok,inverted_tets,candidates_0,candidates_1,candidates_many,parents_0,parents_1,"
    "parents_many,largest_list,hybrid_single,hybrid_chosen,hybrid_validated,hybrid_morphed,"
    "hybrid_rounds,evaluated,error_method1_cm,error_method2_cm,error_hybrid_cm,ms_method1,"
    "ms_method2,ms_hybrid,ms_table,ms_images";

std::string csv_header(const std::string& gt_columns) {
  return std::string(kCsvColumns) + (gt_columns.empty() ? "" : "," + gt_columns) + ",error\n";
}

// The ground-truth fields of a row, each followed by its comma: the loader's values, or as
// many empty fields as the columns when it gave none.
std::string gt_fields(const std::string& gt_columns, const std::string& values) {
  if (gt_columns.empty()) return "";
  if (!values.empty()) return values + ",";
  return std::string(size_t(std::count(gt_columns.begin(), gt_columns.end(), ',')) + 1, ',');
}

bool evaluated(size_t pose, size_t total, size_t table_poses) {
  if (table_poses == 0) return true;
  return pose % std::max<size_t>(1, total / table_poses) == 0;
}

std::string timings_json(const GenerateReport& r) {
  std::ostringstream o;
  o.precision(6);
  o << "\"seconds\": " << r.seconds << ", \"gt_seconds\": " << r.gt_seconds << ", \"poses_per_second\": "
    << (r.seconds > r.gt_seconds ? double(r.poses - r.done_before) / (r.seconds - r.gt_seconds) : 0.0)
    << ", \"thread_ms\": {\"method1\": " << r.ms_method1 << ", \"method2\": " << r.ms_method2
    << ", \"hybrid\": " << r.ms_hybrid << ", \"table1\": " << r.ms_table << ", \"images\": " << r.ms_images
    << "}, \"resumed_poses\": " << r.done_before << ", \"redone_chunks\": " << r.redone_chunks
    << ", \"device_fallbacks\": " << r.device_fallbacks;
  return o.str();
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
    << " cotangent=" << hybrid.cotangent << " rounds=" << hybrid.max_rounds << " omega=" << hybrid.jacobi.omega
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
  std::ostringstream o;
  o << "{\"seed\": " << seed << ", \"rows_from_pose\": " << begin;
  const char* names[3] = {"train", "val", "test"};
  const size_t cut[4] = {0, train, train + val, kept.size()};
  for (int s = 0; s < 3; ++s) {
    std::vector<size_t> rows;
    for (size_t k = cut[s]; k < cut[s + 1]; ++k) {
      if (kept[k] >= begin && kept[k] < end) rows.push_back(kept[k] - begin);
    }
    std::sort(rows.begin(), rows.end());
    o << ", \"" << names[s] << "\": [";
    for (size_t k = 0; k < rows.size(); ++k) o << (k ? ", " : "") << rows[k];
    o << "]";
  }
  o << "}\n";
  return o.str();
}

void check_output_folder(const fs::path& out, bool resume) {
  if (fs::exists(out / "manifest.json")) {
    fail(ErrorKind::kUsage, out.string() + " already holds a finished dataset (manifest.json): remove it or choose another --out");
  }
  if (!resume && fs::exists(out / "run.txt")) {
    fail(ErrorKind::kUsage, out.string() + " holds an unfinished run: pass --resume to continue it, or choose another --out");
  }
}

GenerateReport run_generate(const GenerateJob& job, const GenerateSettings& settings, const fs::path& out,
                            bool resume, const std::function<void(size_t, size_t, bool)>& done) {
  const auto t_start = Clock::now();
  // Checks of the job as a whole: these stop at once.
  if (!job.kdsm || job.kdsm->tets.num_tets() == 0) fail(ErrorKind::kInput, "the KDSM has no tets");
  const size_t nv = job.rest_cloth.size() / 3;
  if (nv == 0 || job.rest_cloth.size() % 3 || job.triangles.empty() || job.triangles.size() % 3) {
    fail(ErrorKind::kInput, "the rest cloth has no vertices or no triangles");
  }
  const size_t total = job.poses.size();
  if (job.begin >= job.end || job.end > total) fail(ErrorKind::kUsage, "empty or bad pose range");
  if (settings.image_size < 8 || settings.image_size > 2048) fail(ErrorKind::kUsage, "--image-size must be 8..2048");
  if (settings.chunk == 0) fail(ErrorKind::kUsage, "--batch must be ≥ 1");
  const size_t rows = job.end - job.begin, nj = job.kdsm->body.skeleton.size();
  const uint32_t R = settings.image_size;

  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec) fail(ErrorKind::kIo, "cannot create " + out.string() + ": " + ec.message());
  check_output_folder(out, resume);
  const fs::path chunks = out / "chunks", run_file = out / "run.txt";
  const std::string run_key = "settings " + settings.key() + "\ninputs " + job.inputs_key + "\nrange " +
                              std::to_string(job.begin) + " " + std::to_string(job.end) + " " +
                              std::to_string(total) + "\n";
  if (fs::exists(run_file)) {
    std::ifstream in(run_file);
    const std::string have((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (have != run_key) {
      fail(ErrorKind::kUsage, out.string() + ": the unfinished run there has other settings or inputs:\n" + have +
                                  "this run:\n" + run_key);
    }
  } else {
    resume = false;  // nothing to resume: a fresh run
    fs::remove_all(chunks, ec);
    write_text(run_file, run_key);
  }
  fs::create_directories(chunks, ec);
  fs::create_directories(out / "previews", ec);

  // The arrays.
  std::vector<ArrayFile> arrays;
  auto add_array = [&](std::string name, std::vector<size_t> row_shape, bool half) {
    ArrayFile a;
    a.name = std::move(name);
    a.row_shape = std::move(row_shape);
    a.half = half;
    a.file = std::make_unique<io::NpyPartFile>(out / a.name, rows, a.row_shape,
                                               half ? io::NpyPartFile::Dtype::kFloat16 : io::NpyPartFile::Dtype::kFloat32,
                                               resume);
    arrays.push_back(std::move(a));
  };
  add_array("inputs.npy", {90}, false);
  add_array("rotations.npy", {nj, 4}, false);
  for (GenMethod m : settings.methods) add_array(std::string("d_") + method_name(m) + ".npy", {nv, 3}, false);
  for (GenMethod m : settings.methods) {
    add_array(std::string("images_") + method_name(m) + ".npy", {6, R, R}, settings.float16);
  }
  if (job.gt_generated) add_array("gt.npy", {nv, 3}, false);
  const size_t first_d = 2, first_image = 2 + settings.methods.size(), gt_array = first_image + settings.methods.size();
  bool all_reopened = true;
  for (const ArrayFile& a : arrays) all_reopened &= a.file->reopened();
  if (resume && !all_reopened) {  // a .part is gone or changed: no record can be trusted
    fs::remove_all(chunks, ec);
    fs::create_directories(chunks, ec);
  }

  // Workers: on the CPU one per thread (poses in parallel), on Vulkan one (poses in turn).
  kernels::Kernels probe = kernels::make_kernels(settings.kernels);
  GenerateReport report;
  report.backend = probe.device_name;
  bool on_device = probe.backend == kernels::Backend::kVulkan;
  int threads = 0;
  struct Worker {
    kernels::Kernels kernels;
    std::unique_ptr<embed::MethodsRunner> runner;
  };
  std::vector<Worker> workers;
  // The stages' tallies of workers that are gone (replaced after a device failure).
  auto retire_workers = [&] {
    for (const Worker& w : workers) {
      if (!w.runner) continue;
      for (const kernels::StageTally& row : w.runner->stages()) kernels::add_stage(report.stages, row);
    }
  };
  // Worker 0 takes `first` (the chosen backend's kernels); the others are CPU workers.
  auto make_workers = [&](kernels::Kernels first) {
    threads = on_device ? 1 : (settings.threads > 0 ? settings.threads : omp_get_max_threads());
    retire_workers();
    workers.clear();
    workers.resize(static_cast<size_t>(threads));
    for (size_t w = 0; w < workers.size(); ++w) {
      if (w == 0) {
        workers[w].kernels = std::move(first);
      } else {
        kernels::KernelOptions cpu = settings.kernels;
        cpu.backend = kernels::Backend::kCpu;
        workers[w].kernels = kernels::make_kernels(cpu);
      }
      workers[w].runner = std::make_unique<embed::MethodsRunner>(*job.kdsm, job.rest_cloth, job.triangles,
                                                                 workers[w].kernels, settings.seed, settings.hybrid);
    }
  };
  // Under --backend auto a device that fails while the workers are set up (the rigs and the
  // mesh uploaded) hands over to the CPU backend as one that fails mid-chunk does.
  auto fall_back_to_cpu = [&] {
    on_device = false;
    kernels::KernelOptions cpu = settings.kernels;
    cpu.backend = kernels::Backend::kCpu;
    make_workers(kernels::make_kernels(cpu));
    report.backend = "cpu (after a Vulkan failure on " + report.backend + ")";
    ++report.device_fallbacks;
  };
  try {
    make_workers(std::move(probe));
  } catch (const Error& e) {
    if (!(on_device && settings.kernels.backend == kernels::Backend::kAuto && e.kind() == ErrorKind::kDevice)) throw;
    std::fprintf(stderr, "kdsm: the Vulkan device failed while setting up (%s); going on with the CPU backend\n",
                 e.message().c_str());
    fall_back_to_cpu();
  }
  const cloth::PixelMap map = cloth::make_pixel_map(job.rest_cloth, job.triangles, R);
  {
    const cloth::PixelImage blank = cloth::encode_pixels(map, job.rest_cloth, job.triangles, std::vector<float>(3 * nv, 0.0f));
    const std::vector<float> mask(blank.mask.begin(), blank.mask.end());
    const size_t shape[] = {2, R, R};
    io::write_npy(out / "mask.npy", mask, shape);
  }

  auto old_handler = std::signal(SIGINT, on_sigint);
  g_stop = false;
  std::string csv = csv_header(job.gt_columns);
  const size_t nchunks = (rows + settings.chunk - 1) / settings.chunk;
  size_t poses_done = 0;
  std::future<void> writer;  // the previous chunk's writing
  for (size_t c = 0; c < nchunks; ++c) {
    const size_t first = c * settings.chunk, count = std::min(settings.chunk, rows - first);
    const size_t gfirst = job.begin + first;
    char name[32];
    std::snprintf(name, sizeof(name), "chunk_%06zu.txt", c);
    const fs::path record = chunks / name;

    // A finished chunk: verify its rows against its record, then take its results.
    if (resume && fs::exists(record)) {
      if (writer.valid()) writer.get();  // the arrays' running CRCs stay in chunk order
      std::ifstream in(record);
      std::string line, head;
      std::getline(in, head);
      std::map<std::string, uint32_t> crcs;
      std::vector<std::string> lines;
      embed::Table1 table;
      std::vector<std::pair<size_t, std::string>> fails;
      bool ok = head == "kdsm-chunk 1 " + std::to_string(gfirst) + " " + std::to_string(count);
      bool ended = false;
      while (ok && !ended && std::getline(in, line)) {
        try {  // a damaged record (a number that does not parse) means: redo the chunk
          if (line.rfind("crc ", 0) == 0) {
            const size_t sp = line.rfind(' ');
            crcs[line.substr(4, sp - 4)] = uint32_t(std::stoul(line.substr(sp + 1), nullptr, 16));
          } else if (line.rfind("row ", 0) == 0) {
            lines.push_back(line.substr(4));
          } else if (line.rfind("table ", 0) == 0) {
            table = embed::Table1::parse(line.substr(6));
          } else if (line.rfind("fail ", 0) == 0) {
            const size_t sp = line.find(' ', 5);
            fails.emplace_back(std::stoul(line.substr(5, sp - 5)), line.substr(sp + 1));
          } else if (line == "end") {
            ended = true;
          } else {
            ok = false;
          }
        } catch (const std::exception&) {
          ok = false;
        }
      }
      ok &= ended && lines.size() == count && crcs.size() == arrays.size();
      std::vector<uint32_t> chunk_crc(arrays.size());
      for (size_t a = 0; ok && a < arrays.size(); ++a) {
        const std::vector<uint8_t> bytes = arrays[a].file->read_rows(first, count);
        chunk_crc[a] = crc_of(bytes);
        ok = crcs.count(arrays[a].name) && crcs[arrays[a].name] == chunk_crc[a];
      }
      if (ok) {
        for (size_t a = 0; a < arrays.size(); ++a) {
          arrays[a].data_crc = uint32_t(crc32_combine(arrays[a].data_crc, chunk_crc[a], z_off_t(count * arrays[a].file->row_bytes())));
          arrays[a].data_bytes += count * arrays[a].file->row_bytes();
        }
        for (const std::string& l : lines) csv += l + "\n";
        report.table.add(table);
        report.failures.insert(report.failures.end(), fails.begin(), fails.end());
        report.done_before += count;
        poses_done += count;
        if (done) done(poses_done, report.failures.size(), true);
        continue;
      }
      ++report.redone_chunks;
      fs::remove(record, ec);
    }

    // Ground truth of the chunk.
    const auto t_gt = Clock::now();
    std::vector<std::vector<float>> gt(count);
    std::vector<std::string> gt_error(count), gt_csv(count);
    job.gt(gfirst, count, gt, gt_error, gt_csv);
    report.gt_seconds += ms_since(t_gt) / 1e3;
    report.computed_poses += count;
    ++report.computed_chunks;

    // The poses, in parallel on the CPU. A device failure is not the pose's fault: under
    // --backend auto the chunk is redone on the CPU backend, which the rest of the run
    // keeps; with --backend vulkan it ends the run (exit 6; --resume continues it).
    std::vector<PoseOut> outs;
    for (;;) {
      outs.assign(count, PoseOut{});
      std::string device_error;
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
      for (int64_t k = 0; k < int64_t(count); ++k) {
        PoseOut& o = outs[size_t(k)];
        const size_t p = gfirst + size_t(k);
        try {
          if (!gt_error[size_t(k)].empty()) throw Error("gt", ErrorKind::kInput, gt_error[size_t(k)]);
          const std::vector<float>& g = gt[size_t(k)];
          if (g.size() != 3 * nv) {
            throw Error("gt", ErrorKind::kInput, "ground truth has " + std::to_string(g.size() / 3) +
                                                     " vertices, the cloth " + std::to_string(nv));
          }
          for (size_t i = 0; i < g.size(); ++i) {
            if (!std::isfinite(g[i])) {
              throw Error("gt", ErrorKind::kInput, "ground truth vertex " + std::to_string(i / 3) + " is not finite");
            }
          }
          embed::MethodsRunner& runner = *workers[size_t(omp_get_thread_num())].runner;
          const bool eval = evaluated(p, total, settings.table_poses);
          const embed::PoseMethods m = runner.run(job.poses[p], g, p, eval);
          o.table = m.table;
          o.ms[0] = m.ms_method1;
          o.ms[1] = m.ms_method2;
          o.ms[2] = m.ms_hybrid;
          o.ms[3] = m.ms_table;
          const auto t_img = Clock::now();
          for (GenMethod gm : settings.methods) {
            std::vector<float> d;
            if (gm == GenMethod::kMethod1) {
              d = m.method1.d;  // undefined vertices (no candidate) take Method 2's value
              for (size_t i = 0; i < d.size(); ++i) d[i] = std::isnan(d[i]) ? m.method2.d[i] : d[i];
            } else if (gm == GenMethod::kMethod2) {
              d = m.method2.d;
            } else if (gm == GenMethod::kHybrid) {
              d = m.hybrid.d;
            } else {
              d = m.method2.offsets;
            }
            cloth::PixelImage image = cloth::encode_pixels(map, job.rest_cloth, job.triangles, d);
            if (p - job.begin < settings.previews) {
              char png[64];
              std::snprintf(png, sizeof(png), "pose_%06zu_%s.png", p, method_name(gm));
              cloth::write_pixel_preview(out / "previews" / png, image);
            }
            o.d.push_back(std::move(d));
            o.images.push_back(std::move(image.data));
          }
          o.ms[4] = ms_since(t_img);
          const embed::Table1& t = m.table;
          std::ostringstream r;
          r.precision(6);
          const embed::PoseStats& s = m.method1.stats;
          r << p << ",1," << s.inverted_tets << ',' << s.candidates[0] << ',' << s.candidates[1] << ','
            << s.candidates[2] << ',' << s.parents[0] << ',' << s.parents[1] << ',' << s.parents[2] << ','
            << s.largest_list << ',' << m.hybrid.single << ',' << m.hybrid.chosen << ',' << m.hybrid.validated << ','
            << m.hybrid.morphed << ',' << m.hybrid.rounds << ',' << (eval ? 1 : 0) << ',';
          for (const embed::MethodStats* ms : {&t.method1, &t.method2, &t.hybrid}) {
            if (eval) r << 1e2 * ms->mean_error();
            r << ',';
          }
          for (double x : o.ms) r << x << ',';
          o.csv = r.str() + gt_fields(job.gt_columns, gt_csv[size_t(k)]);
        } catch (const std::exception& e) {
          const auto* error = dynamic_cast<const Error*>(&e);
          if (error && error->kind() == ErrorKind::kDevice) {
#pragma omp critical(kdsm_generate_device_error)
            device_error = e.what();
          }
          o.error = e.what();
          o.d.clear();
          o.images.clear();
          o.table = {};
          o.csv = std::to_string(p) + ",0,,,,,,,,,,,,,,,,,,,,,,," + gt_fields(job.gt_columns, gt_csv[size_t(k)]) +
                  one_line(o.error);
        }
      }
      if (device_error.empty()) break;
      if (!(on_device && settings.kernels.backend == kernels::Backend::kAuto)) fail(ErrorKind::kDevice, device_error);
      std::fprintf(stderr, "kdsm: the Vulkan device failed at pose %zu (%s); redoing that chunk and going on with the CPU backend\n",
                   gfirst, device_error.c_str());
      fall_back_to_cpu();
    }

    // Rows into the arrays (NaN for failed poses), synced, then the chunk's record.
    std::vector<std::vector<float>> values(arrays.size());
    for (size_t a = 0; a < arrays.size(); ++a) values[a].reserve(count * arrays[a].file->row_values());
    std::vector<std::pair<size_t, std::string>> fails;
    embed::Table1 table;
    for (size_t k = 0; k < count; ++k) {
      const size_t p = gfirst + k;
      PoseOut& o = outs[k];
      if (!o.error.empty()) {
        fails.emplace_back(p, o.error);
        if (settings.stop_on_error) fail(ErrorKind::kInput, "pose " + std::to_string(p) + ": " + o.error);
      }
      const std::array<float, 90> in = network_input(job.kdsm->body.skeleton, job.poses[p]);
      values[0].insert(values[0].end(), in.begin(), in.end());
      for (const Eigen::Quaterniond& q : job.poses[p].local_rotations) {
        for (double x : {q.w(), q.x(), q.y(), q.z()}) values[1].push_back(float(x));
      }
      for (size_t mi = 0; mi < settings.methods.size(); ++mi) {
        std::vector<float>& dv = values[first_d + mi];
        std::vector<float>& iv = values[first_image + mi];
        if (o.error.empty()) {
          dv.insert(dv.end(), o.d[mi].begin(), o.d[mi].end());
          iv.insert(iv.end(), o.images[mi].begin(), o.images[mi].end());
          std::vector<float>().swap(o.d[mi]);  // one copy of the chunk in memory at a time
          std::vector<float>().swap(o.images[mi]);
        } else {
          dv.insert(dv.end(), 3 * nv, NAN);
          iv.insert(iv.end(), size_t(6) * R * R, NAN);
        }
      }
      if (job.gt_generated) {
        std::vector<float>& gv = values[gt_array];
        if (gt[k].size() == 3 * nv) gv.insert(gv.end(), gt[k].begin(), gt[k].end());
        else gv.insert(gv.end(), 3 * nv, NAN);
      }
      table.add(o.table);
      report.ms_method1 += o.ms[0];
      report.ms_method2 += o.ms[1];
      report.ms_hybrid += o.ms[2];
      report.ms_table += o.ms[3];
      report.ms_images += o.ms[4];
    }
    // The rows are written, checksummed and synced, and the record renamed into place, by a
    // writer thread while the next chunk computes (one chunk in flight; chunks in order).
    std::string tail = "table " + table.serialize() + "\n";
    for (const auto& [p, why] : fails) tail += "fail " + std::to_string(p) + ' ' + one_line(why) + "\n";
    for (const PoseOut& o : outs) tail += "row " + o.csv + "\n";
    tail += "end\n";
    if (writer.valid()) writer.get();
    writer = std::async(std::launch::async, [&arrays, values = std::move(values), tail = std::move(tail), record,
                                             first, gfirst, count]() {
      std::string rec = "kdsm-chunk 1 " + std::to_string(gfirst) + ' ' + std::to_string(count) + "\n";
      for (size_t a = 0; a < arrays.size(); ++a) {
        const std::vector<uint8_t> bytes = arrays[a].file->write_rows(first, values[a]);
        const uint32_t crc = crc_of(bytes);
        arrays[a].data_crc = uint32_t(crc32_combine(arrays[a].data_crc, crc, z_off_t(bytes.size())));
        arrays[a].data_bytes += bytes.size();
        rec += "crc " + arrays[a].name + ' ' + hex(crc) + "\n";
      }
      for (ArrayFile& a : arrays) a.file->sync();
      write_text(record, rec + tail);
    });
    for (const PoseOut& o : outs) csv += o.csv + "\n";
    report.table.add(table);
    report.failures.insert(report.failures.end(), fails.begin(), fails.end());
    poses_done += count;
    if (done) done(poses_done, report.failures.size(), false);
    if (g_stop && c + 1 < nchunks) {
      report.interrupted = true;
      break;
    }
  }
  if (writer.valid()) writer.get();
  std::signal(SIGINT, old_handler);
  {  // the stage table: the ground truth, the workers' stages, the images
    std::vector<kernels::StageTally> stages;
    kernels::KernelTally gt;
    gt.runs = report.computed_poses;
    gt.host_ms = 1e3 * report.gt_seconds;
    stages.push_back({job.gt_generated ? "ground truth (simulator)" : "ground truth (read)", "cpu", gt});
    for (const kernels::StageTally& row : report.stages) kernels::add_stage(stages, row);
    report.stages.clear();
    retire_workers();
    for (const kernels::StageTally& row : report.stages) kernels::add_stage(stages, row);
    kernels::KernelTally images;
    images.runs = report.computed_poses;
    images.host_ms = report.ms_images;
    stages.push_back({"pixel images (rasteriser)", "cpu", images});
    report.stages = std::move(stages);
  }
  report.poses = rows;
  report.seconds = ms_since(t_start) / 1e3;
  if (report.interrupted) return report;

  // Finished: the summaries, the arrays renamed into place, the manifest last.
  write_text(out / "stats.csv", csv);
  write_text(out / "table1.md", report.table.markdown());
  write_text(out / "table1.json", report.table.json());
  std::vector<size_t> failed;
  for (const auto& f : report.failures) failed.push_back(f.first);
  std::sort(failed.begin(), failed.end());
  write_text(out / "split.json", split_json(total, settings.seed, failed, job.begin, job.end));
  DatasetMeta meta;
  meta.settings_key = settings.key();
  meta.inputs_key = job.inputs_key;
  meta.inputs_json = job.inputs_json;
  meta.backend = report.backend;
  meta.begin = job.begin;
  meta.end = job.end;
  meta.total = total;
  meta.shard_index = job.shard_index;
  meta.shard_count = job.shard_count;
  meta.vertices = nv;
  meta.seed = settings.seed;
  for (ArrayFile& a : arrays) {
    std::vector<size_t> shape{rows};
    shape.insert(shape.end(), a.row_shape.begin(), a.row_shape.end());
    meta.files.push_back({a.name, a.dtype(), shape, file_crc(a)});
    a.file->finish();
  }
  meta.table = report.table;
  meta.failures = report.failures;
  report.seconds = ms_since(t_start) / 1e3;
  meta.timings_json = timings_json(report);
  meta.stages_json = stage_table_json(report.stages, report.computed_poses, report.computed_chunks);
  write_dataset_meta(out, meta);
  fs::remove_all(chunks, ec);
  fs::remove(run_file, ec);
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
    const bool half = m0.files[f].dtype == "float16";
    io::NpyPartFile merged(out / m0.files[f].name, meta.total, row_shape,
                           half ? io::NpyPartFile::Dtype::kFloat16 : io::NpyPartFile::Dtype::kFloat32, false);
    const std::string& h = merged.header_bytes();
    uint32_t crc = crc_of({reinterpret_cast<const uint8_t*>(h.data()), h.size()});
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
        crc = crc_of(block, crc);
        r += n;
      }
    }
    merged.finish();
    meta.files[f].shape[0] = meta.total;
    meta.files[f].crc = crc;
  }
  write_text(out / "stats.csv", csv);
  write_text(out / "table1.md", meta.table.markdown());
  write_text(out / "table1.json", meta.table.json());
  std::vector<size_t> failed;
  for (const auto& fl : meta.failures) failed.push_back(fl.first);
  std::sort(failed.begin(), failed.end());
  write_text(out / "split.json", split_json(meta.total, meta.seed, failed, 0, meta.total));
  meta.timings_json = "\"merged_shards\": " + std::to_string(parts.size());
  write_dataset_meta(out, meta);
  report.poses = meta.total;
  report.table = meta.table;
  report.failures = meta.failures;
  return report;
}

}  // namespace kdsm::dataset
