// `kdsm lbs`: batched LBS of a generated KDSM stand-in on the chosen backend, with
// throughput and an optional check against the CPU oracle.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>

#include <unistd.h>

#include "base/error.h"
#include "cli/commands.h"
#include "io/npy.h"
#include "io/ply.h"
#include "kernels/kernels.h"
#include "sample/lbs_sample.h"

namespace kdsm::cli {

const char* const kLbsHelp =
    "usage: kdsm lbs [--vertices N] [--poses B] [--influences K] [--repeat R] [--seed S]\n"
    "                [--indices N] [--check] [--out DIR] [--backend cpu|vulkan|auto]\n"
    "                [--device N]\n"
    "\n"
    "Skins a generated stand-in for a KDSM (points in capsules around a 1.75 m skeleton of\n"
    "20 joints, smooth weights) in B random poses at once, R times, and reports the best\n"
    "run: wall time, device time (Vulkan timestamps), vertex·poses per second and effective\n"
    "memory traffic.\n"
    "\n"
    "  --vertices N    tet vertices #V (default 100000)\n"
    "  --poses B       poses per batch (default 64)\n"
    "  --influences K  joint influences per vertex, 1..8 (default 4)\n"
    "  --repeat R      timed runs (default 5)\n"
    "  --seed S        seed of the generated points and poses (default 1)\n"
    "  --indices N     skin only N vertices (every #V/N-th), as at inference\n"
    "  --check         also run the CPU oracle and report the max relative error\n"
    "  --out DIR       write rest.ply, pose0.ply, positions.npy (B×I×3 float32, metres)\n"
    "                  and transforms.npy (B×J×3×4) into DIR\n"
    "  --backend X     cpu, vulkan or auto (default auto: Vulkan on a GPU, else CPU)\n"
    "  --device N      Vulkan device index (kdsm devices); also KDSM_DEVICE\n";

int run_lbs(Args& args) {
  sample::LbsSampleConfig config;
  config.vertices = uint32_t(args.integer("--vertices", 100000, 1, 50'000'000));
  config.poses = uint32_t(args.integer("--poses", 64, 1, 100'000));
  config.influences = uint32_t(args.integer("--influences", 4, 1, kernels::kLbsMaxInfluences));
  config.seed = args.integer("--seed", 1, 0, UINT64_MAX);
  const auto repeat = int(args.integer("--repeat", 5, 1, 1000));
  const uint64_t index_count = args.integer("--indices", 0, 0, config.vertices);
  const bool check = args.flag("--check");
  const std::optional<std::string> out_dir = args.value("--out");
  const kernels::KernelOptions options = read_backend_options(args);
  args.finish();

  // The output is held in memory whole: refuse sizes that cannot fit rather than die in
  // the allocator half-way.
  const double out_bytes = double(config.poses) *
                           double(index_count ? index_count : config.vertices) * 12.0;
  const double memory = double(sysconf(_SC_PHYS_PAGES)) * double(sysconf(_SC_PAGE_SIZE));
  if (out_bytes > 0.5 * memory) {
    throw Error("lbs", ErrorKind::kUsage,
                "the output of " + std::to_string(out_bytes / 1e9) +
                    " GB needs more than half of this machine's " +
                    std::to_string(memory / 1e9) + " GB; use fewer --poses or --vertices");
  }

  const auto t0 = std::chrono::steady_clock::now();
  const sample::LbsSample s = sample::make_lbs_sample(config);
  const auto t1 = std::chrono::steady_clock::now();
  const uint32_t j_count = uint32_t(s.skeleton.size());
  std::vector<uint32_t> indices;
  if (index_count > 0) {
    for (uint64_t i = 0; i < index_count; ++i) {
      indices.push_back(uint32_t(i * config.vertices / index_count));
    }
  }
  const size_t i_count = indices.empty() ? config.vertices : indices.size();

  kernels::Kernels k = kernels::make_kernels(options);
  if (!k.notice.empty()) std::fprintf(stderr, "%s\n", k.notice.c_str());
  std::printf("kdsm lbs: %u vertices (%zu skinned) × %u poses, K=%u, J=%u, backend %s (%s)\n",
              config.vertices, i_count, config.poses, config.influences, j_count,
              kernels::to_string(k.backend), k.device_name.c_str());
  std::printf("  generated the sample in %.1f ms\n",
              std::chrono::duration<double, std::milli>(t1 - t0).count());

  const kernels::LbsRig rig{s.rest, s.joints, s.weights, s.influences, j_count};
  const auto t2 = std::chrono::steady_clock::now();
  k.lbs->set_rig(rig);
  const auto t3 = std::chrono::steady_clock::now();
  std::printf("  rig set (copied/uploaded) in %.1f ms\n",
              std::chrono::duration<double, std::milli>(t3 - t2).count());

  std::vector<float> out(size_t(config.poses) * i_count * 3);
  double best_wall = 1e300, best_device = 0.0;
  for (int r = 0; r < repeat; ++r) {
    const auto a = std::chrono::steady_clock::now();
    k.lbs->run(s.transforms, indices, out);
    const double wall = std::chrono::duration<double, std::milli>(
                            std::chrono::steady_clock::now() - a).count();
    if (wall < best_wall) {
      best_wall = wall;
      best_device = k.lbs->last_device_ms();
    }
  }
  const double vp = double(config.poses) * double(i_count);
  const double bytes = vp * 12.0 + double(config.poses) * j_count * 48.0 +
                       double(i_count) * (12.0 + 8.0 * config.influences);
  std::printf("  best of %d: %.2f ms wall, %.2f ms device → %.3f G vertex·poses/s, %.1f GB/s "
              "effective\n",
              repeat, best_wall, best_device, vp / best_wall * 1e-6, bytes / best_wall * 1e-6);

  int status = 0;
  if (check) {
    std::vector<float> reference(out.size());
    kernels::lbs_cpu(rig, s.transforms, indices, reference);
    const kernels::LbsComparison c =
        kernels::compare_lbs(rig, s.transforms, indices, out, reference);
    const bool ok = c.non_finite == 0 && c.differing == 0;
    std::printf("  check against the CPU oracle: %zu of %zu coordinates differ (max relative error "
                "%.2e; the backends round alike, so none should) %s\n",
                c.differing, out.size(), c.max_rel_error, ok ? "ok" : "FAILED");
    if (!ok) status = 1;
  }
  if (out_dir) {
    const std::filesystem::path dir(*out_dir);
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (ec) throw Error("io", ErrorKind::kIo, "cannot create " + dir.string() + ": " + ec.message());
    io::write_ply_points(dir / "rest.ply", s.rest);
    io::write_ply_points(dir / "pose0.ply", std::span(out).first(i_count * 3));
    const size_t p_shape[3] = {config.poses, i_count, 3};
    io::write_npy(dir / "positions.npy", out, p_shape);
    const size_t t_shape[4] = {config.poses, j_count, 3, 4};
    io::write_npy(dir / "transforms.npy", s.transforms, t_shape);
    std::printf("  wrote rest.ply, pose0.ply, positions.npy, transforms.npy to %s\n",
                dir.string().c_str());
  }
  return status;
}

}  // namespace kdsm::cli
