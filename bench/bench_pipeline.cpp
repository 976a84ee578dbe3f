// bench_pipeline: `kdsm generate`'s engine (src/dataset/generate.h) end to end on the sample
// — skinning the KDSM, Method 1, Method 2, the Hybrid, pixel images, Table 1 terms on 1 pose
// in 16 (as the default does at N = 10 000: 500 poses), writing and syncing the arrays —
// with the ground truth precomputed (the 8 sample-world drapes, cycled over 64 poses), CPU
// and Vulkan side by side.
//   BM_pipeline/<backend>/sample/B:<b>   64 poses, --methods hybrid, chunks of b (1, 16, 64)
//   BM_pipeline/cpu/sample_long/B:64     640 poses once: the long run's pace, where the
//                                        set-up is paid once (CPU only: lavapipe would take
//                                        ~2 minutes for it)
// Counters: poses/s; rows_poses/s, the same less the run's set-up (GenerateReport::
// setup_seconds: the rest BVH, the anchors, the workers), setup_ms; per-pose thread
// milliseconds of each stage; from the run's stage table
// (dataset/stage_table.h): the kernels' submits per chunk, host↔device bytes per pose (up,
// down) and the device's busy share of the wall time (the kernels' timestamped GPU time over
// the run's wall time; 0 on the CPU).
//   BM_method1_step/cpu/<case>           the whole Method 1 step of one pose on one thread:
//                                        the KDSM's skinning, the point-in-tet query and
//                                        pruning, the choice (embed::run_method1); the
//                                        median over the case's poses, 3 times each
//   BM_method1_step/peer/<case>          ../shared/tools/peer_method1.py's method1() on the
//                                        same KDSM, deformed vertices and points
//                                        (bench/peer_method1_on.py; skinning not timed), the
//                                        median of the poses, 3 times each, on one thread
//                                        (OMP_NUM_THREADS=1); the peer/cpu ratio after the
//                                        table is kdsm's speed-up per thread
//     case sample: the sample's first 3 poses and their ground truth; rest: the rest pose
//     and the rest shirt
//   BM_method2/cpu/pose                  Method 2 on one sampled pose's GT (8 poses in turn)
//   BM_hybrid/<backend>/pose             the Hybrid method on that pose (its Poisson morph,
//                                        kernels/poisson_jacobi.h, on <backend>), given
//                                        Method 1's pruned parents; counter: rounds
//   BM_m2_hybrid/cpu/pose                Method 2 feeding the Hybrid: both methods' cost a pose
// KDSM_BENCH_QUICK=1 (bench/gpu_suite.sh --quick): 16 poses, B = 16 only, one iteration,
// no peer and no per-stage rows.
#include <benchmark/benchmark.h>

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "bench/ratio_reporter.h"
#include "bench/sample_world.h"
#include "dataset/generate.h"
#include "embed/embed.h"
#include "embed/hybrid.h"
#include "embed/method2.h"
#include "io/npy.h"
#include "kernels/kernels.h"
#include "sample/mannequin.h"

namespace kdsm::bench {
namespace {

bool quick() {
  const char* q = std::getenv("KDSM_BENCH_QUICK");
  return q && std::string(q) == "1";
}

void bm_pipeline(benchmark::State& state, const std::string& backend, size_t long_run) {
  const SampleWorld& w = sample_world("sample");
  dataset::GenerateJob job;
  job.kdsm = &w.kdsm;
  job.rest_cloth = w.shirt.vertices;
  job.triangles = w.shirt.triangles;
  const size_t n = long_run ? long_run : quick() ? 16 : 64;
  for (size_t i = 0; i < n; ++i) job.poses.push_back(w.poses[i % w.poses.size()]);
  job.begin = 0;
  job.end = n;
  job.gt = [&](size_t first, size_t count, std::vector<std::vector<float>>& gt, std::vector<std::string>&,
                std::vector<std::string>&) {
    for (size_t k = 0; k < count; ++k) gt[k] = w.gt[(first + k) % w.gt.size()];
  };
  job.inputs_key = "bench";
  dataset::GenerateSettings settings;
  settings.chunk = size_t(state.range(0));
  settings.table_poses = n / 16;  // 1 pose in 16: poses 0, 16, 32, 48
  settings.previews = 0;
  settings.kernels.backend = backend == "vk" ? kernels::Backend::kVulkan : kernels::Backend::kCpu;
  const std::filesystem::path out = std::filesystem::temp_directory_path() / ("kdsm_bench_pipeline_" + backend);
  dataset::GenerateReport sum;
  size_t poses = 0, chunks = 0;
  kernels::KernelTally kernel;  // the stages that ran on Vulkan, together
  double wall_ms = 0, setup_ms = 0;
  for (auto _ : state) {
    state.PauseTiming();
    std::filesystem::remove_all(out);
    state.ResumeTiming();
    dataset::GenerateReport r;
    try {
      r = dataset::run_generate(job, settings, out, false);
    } catch (const std::exception& e) {
      state.SkipWithError(e.what());
      return;
    }
    poses += r.poses;
    chunks += r.computed_chunks;
    wall_ms += 1e3 * r.seconds;
    setup_ms += 1e3 * r.setup_seconds;
    for (const kernels::StageTally& row : r.stages) {
      if (row.backend == "vulkan") kernel += row.tally;
    }
    sum.ms_method1 += r.ms_method1;
    sum.ms_method2 += r.ms_method2;
    sum.ms_hybrid += r.ms_hybrid;
    sum.ms_table += r.ms_table;
    sum.ms_images += r.ms_images;
  }
  std::filesystem::remove_all(out);
  state.counters["poses/s"] = benchmark::Counter(double(poses), benchmark::Counter::kIsRate);
  const double p = double(poses);
  state.counters["rows_poses/s"] = wall_ms > setup_ms ? 1e3 * p / (wall_ms - setup_ms) : 0.0;
  state.counters["setup_ms"] = setup_ms / double(state.iterations());
  state.counters["m1_ms"] = sum.ms_method1 / p;
  state.counters["m2_ms"] = sum.ms_method2 / p;
  state.counters["hybrid_ms"] = sum.ms_hybrid / p;
  state.counters["table_ms"] = sum.ms_table / p;
  state.counters["images_ms"] = sum.ms_images / p;
  state.counters["submits/chunk"] = double(kernel.submits) / double(chunks);
  state.counters["up_B/pose"] = double(kernel.bytes_up) / p;
  state.counters["down_B/pose"] = double(kernel.bytes_down) / p;
  state.counters["device_busy"] = backend == "vk" ? kernel.device_ms / wall_ms : 0.0;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

// The Method 1 step's inputs: "sample", the sample's first 3 poses and their ground truth;
// "rest", the rest pose and the rest shirt (the peer's best case: no tet is stretched, so
// its ball radius, the largest tet's, stays the rest mesh's).
struct StepCase {
  std::vector<body::Pose> poses;
  std::vector<std::vector<float>> deformed, points;
};

StepCase step_case(const SampleWorld& w, const std::string& which) {
  StepCase c;
  const build::Kdsm& k = w.kdsm;
  if (which == "rest") {
    c.poses.push_back(body::Pose::rest(k.body.skeleton));
    c.points.push_back(w.shirt.vertices);
  } else {
    for (size_t i = 0; i < 3; ++i) {
      c.poses.push_back(w.poses[i]);
      c.points.push_back(w.gt[i]);
    }
  }
  const kernels::LbsRig rig{k.tets.vertices, k.joints, k.weights, k.influences, uint32_t(k.body.skeleton.size())};
  for (const body::Pose& pose : c.poses) {
    std::vector<float> transforms;
    body::append_skinning_transforms(k.body.skeleton, pose, transforms);
    c.deformed.emplace_back(k.tets.vertices.size());
    kernels::lbs_cpu(rig, transforms, {}, c.deformed.back());
  }
  return c;
}

void bm_method1_step(benchmark::State& state, const std::string& which) {
  const SampleWorld& w = sample_world("sample");
  const build::Kdsm& k = w.kdsm;
  const StepCase c = step_case(w, which);
  kernels::Kernels cpu = kernels::make_kernels({kernels::Backend::kCpu});
  cpu.lbs->set_rig({k.tets.vertices, k.joints, k.weights, k.influences, uint32_t(k.body.skeleton.size())});
  cpu.point_in_tet->set_mesh(k.tets.tets, uint32_t(k.tets.num_vertices()), w.bvh);
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);  // per thread, as the peer runs
  std::vector<double> seconds;
  size_t defined = 0;
  // The pose's buffers are made once, as a pipeline's worker keeps them from pose to pose.
  std::vector<float> transforms, deformed(k.tets.vertices.size());
  for (auto _ : state) {
    for (int repeat = 0; repeat < 3; ++repeat) {
      for (size_t i = 0; i < c.poses.size(); ++i) {
        const auto t0 = std::chrono::steady_clock::now();
        transforms.clear();
        body::append_skinning_transforms(k.body.skeleton, c.poses[i], transforms);
        cpu.lbs->run(transforms, {}, deformed);
        const embed::Method1Result r = embed::run_method1(*cpu.point_in_tet, k.tets.tets, k.tets.vertices, deformed,
                                                          c.points[i], w.shirt.vertices, 1, i);
        seconds.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
        defined = c.points[i].size() / 3 - r.stats.parents[0];
        benchmark::DoNotOptimize(r.um.data());
      }
    }
    state.SetIterationTime(median(seconds));
  }
  omp_set_num_threads(threads);
  state.counters["points"] = double(c.points[0].size() / 3);
  state.counters["tets"] = double(k.tets.num_tets());
  state.counters["defined"] = double(defined);  // the last pose's points with a parent
}

// The peer on the same inputs, through bench/peer_method1_on.py (KDSM_SOURCE_DIR/..: the
// shared folder beside the checkout holds the peer). KDSM_BENCH_KEEP_PEER=1 keeps the
// folder of .npy files it reads (in the temporary directory).
void bm_method1_step_peer(benchmark::State& state, const std::string& which) {
  const SampleWorld& w = sample_world("sample");
  const build::Kdsm& k = w.kdsm;
  const StepCase c = step_case(w, which);
  const std::filesystem::path source = KDSM_SOURCE_DIR;
  const std::filesystem::path peer = source.parent_path() / "shared" / "tools" / "peer_method1.py";
  if (!std::filesystem::exists(peer)) {
    state.SkipWithError(("no peer at " + peer.string()).c_str());
    return;
  }
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("kdsm_bench_peer_" + which);
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const size_t nv = k.tets.num_vertices(), nt = k.tets.num_tets(), np = c.points[0].size() / 3;
  io::write_npy(dir / "rest.npy", std::span<const float>(k.tets.vertices), std::vector<size_t>{nv, 3});
  io::write_npy(dir / "tets.npy", std::span<const uint32_t>(k.tets.tets), std::vector<size_t>{nt, 4});
  for (size_t i = 0; i < c.poses.size(); ++i) {
    io::write_npy(dir / ("deformed_" + std::to_string(i) + ".npy"), std::span<const float>(c.deformed[i]),
                  std::vector<size_t>{nv, 3});
    io::write_npy(dir / ("points_" + std::to_string(i) + ".npy"), std::span<const float>(c.points[i]),
                  std::vector<size_t>{np, 3});
  }
  const std::string python = std::filesystem::exists("/usr/bin/python3") ? "/usr/bin/python3" : "python3";
  // One thread, as kdsm's side runs (NumPy's batched solves and cKDTree use one anyway).
  const std::string command = "OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 " + python + " '" + (source / "bench" / "peer_method1_on.py").string() + "' '" +
                              peer.string() + "' '" + dir.string() + "' " +
                              std::to_string(kernels::PointInTetParams{}.epsilon) + " 2>&1";
  for (auto _ : state) {
    std::string output;
    if (FILE* pipe = popen(command.c_str(), "r")) {
      char buffer[4096];
      while (fgets(buffer, sizeof buffer, pipe)) output += buffer;
      if (pclose(pipe) != 0) output = "failed: " + output;
    }
    const size_t at = output.find("\"median\": ");
    if (output.rfind("failed", 0) == 0 || at == std::string::npos) {
      state.SkipWithError(("the peer did not run (python3 with numpy and scipy): " + output).c_str());
      break;
    }
    state.SetIterationTime(std::strtod(output.c_str() + at + 10, nullptr));
    const size_t d = output.find("\"defined\": [");
    if (d != std::string::npos) state.counters["defined"] = std::strtod(output.c_str() + d + 12, nullptr);
  }
  if (!std::getenv("KDSM_BENCH_KEEP_PEER")) std::filesystem::remove_all(dir);
  state.counters["points"] = double(np);
  state.counters["tets"] = double(nt);
}

// Per pose of the sample world: Method 1's parents (input to the hybrid) and Method 2.
struct MorphPoses {
  embed::SurfaceAnchors anchors;
  std::vector<kernels::TetCandidates> parents;
  std::vector<std::vector<float>> posed_body, um2;
  kernels::PoissonJacobiSystem laplacian;
};

const MorphPoses& morph_poses() {
  static const MorphPoses m = [] {
    const SampleWorld& w = sample_world("sample");
    MorphPoses r;
    r.anchors = embed::make_anchors(w.kdsm.body.mesh, w.shirt.vertices);
    r.laplacian = embed::morph_laplacian({}, w.shirt.vertices, w.shirt.triangles);
    auto kernel = kernels::make_point_in_tet_cpu();
    kernel->set_mesh(w.kdsm.tets.tets, uint32_t(w.kdsm.tets.num_vertices()), w.bvh);
    embed::BodyPoser pose_body(w.kdsm.body, kernels::make_kernels({kernels::Backend::kCpu}));
    for (size_t i = 0; i < w.poses.size(); ++i) {
      r.parents.push_back(embed::run_method1(*kernel, w.kdsm.tets.tets, w.kdsm.tets.vertices, w.deformed[i],
                                             w.gt[i], w.shirt.vertices, 1, i).parents);
      r.posed_body.push_back(pose_body(w.poses[i]));
      r.um2.push_back(embed::run_method2(w.kdsm.body.mesh, r.posed_body.back(), r.anchors, w.gt[i],
                                         w.shirt.vertices).um);
    }
    return r;
  }();
  return m;
}

// What: 1 = Method 2, 2 = Hybrid, 3 = both (Method 2's result feeding the Hybrid).
void bm_pose(benchmark::State& state, const std::string& backend, int what) {
  const SampleWorld& w = sample_world("sample");
  const MorphPoses& m = morph_poses();
  std::unique_ptr<kernels::PoissonJacobiKernel> jacobi;
  if (what & 2) {
    kernels::KernelOptions options;
    options.backend = backend == "vk" ? kernels::Backend::kVulkan : kernels::Backend::kCpu;
    try {
      jacobi = std::move(kernels::make_kernels(options).jacobi);
    } catch (const std::exception& e) {
      state.SkipWithError((std::string("no Vulkan device: ") + e.what()).c_str());
      return;
    }
  }
  embed::BodyPoser pose_body(w.kdsm.body, kernels::make_kernels({kernels::Backend::kCpu}));
  size_t i = 0, rounds = 0;
  for (auto _ : state) {
    const size_t pose = i++ % w.poses.size();
    std::vector<float> um2 = m.um2[pose];
    if (what & 1) {
      // The body is posed per pose here too: Method 2's whole cost.
      um2 = embed::run_method2(w.kdsm.body.mesh, pose_body(w.poses[pose]), m.anchors,
                               w.gt[pose], w.shirt.vertices).um;
    }
    if (what & 2) {
      const embed::HybridResult h =
          embed::run_hybrid({}, m.parents[pose], w.kdsm.tets.tets, w.kdsm.tets.vertices, w.deformed[pose],
                            w.gt[pose], um2, w.shirt.vertices, w.shirt.triangles, *jacobi, &m.laplacian);
      rounds += size_t(h.rounds);
    }
    benchmark::DoNotOptimize(um2);
  }
  if (what & 2) state.counters["rounds"] = double(rounds) / double(state.iterations());
}

void register_all() {
  for (const char* backend : {"cpu", "vk"}) {
    auto* b = benchmark::RegisterBenchmark((std::string("BM_pipeline/") + backend + "/sample").c_str(), bm_pipeline,
                                           std::string(backend), size_t(0));
    b->ArgName("B")->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(quick() ? 1 : 3);
    if (quick()) b->Arg(16);
    else b->Arg(1)->Arg(16)->Arg(64);
  }
  if (!quick()) {
    for (const char* which : {"sample", "rest"}) {
      benchmark::RegisterBenchmark((std::string("BM_method1_step/cpu/") + which).c_str(), bm_method1_step,
                                   std::string(which))
          ->Unit(benchmark::kMillisecond)->UseManualTime()->Iterations(1);
      benchmark::RegisterBenchmark((std::string("BM_method1_step/peer/") + which).c_str(), bm_method1_step_peer,
                                   std::string(which))
          ->Unit(benchmark::kMillisecond)->UseManualTime()->Iterations(1);
    }
    benchmark::RegisterBenchmark("BM_pipeline/cpu/sample_long", bm_pipeline, std::string("cpu"), size_t(640))
        ->ArgName("B")->Arg(64)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
    for (const char* backend : {"cpu", "vk"}) {
      benchmark::RegisterBenchmark((std::string("BM_hybrid/") + backend + "/pose").c_str(), bm_pose,
                                   std::string(backend), 2)
          ->Unit(benchmark::kMillisecond)->UseRealTime();
    }
    benchmark::RegisterBenchmark("BM_method2/cpu/pose", bm_pose, std::string("cpu"), 1)
        ->Unit(benchmark::kMillisecond)->UseRealTime();
    benchmark::RegisterBenchmark("BM_m2_hybrid/cpu/pose", bm_pose, std::string("cpu"), 3)
        ->Unit(benchmark::kMillisecond)->UseRealTime();
  }
}

}  // namespace
}  // namespace kdsm::bench

int main(int argc, char** argv) {
  return kdsm::bench::run_with_ratios(argc, argv, kdsm::bench::register_all);
}
