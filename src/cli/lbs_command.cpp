// `kdsm lbs`: batched LBS of a KDSM (the built-in sample's, or a .kdsm file) in sampled
// poses on the chosen backend, with throughput and an optional check against the CPU oracle.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>

#include <unistd.h>

#include "base/error.h"
#include "body/skeleton.h"
#include "cli/commands.h"
#include "dataset/pose_sampler.h"
#include "io/npy.h"
#include "io/ply.h"
#include "kdsm/build.h"
#include "kdsm/kdsm.h"
#include "kernels/kernels.h"
#include "sample/mannequin.h"
#include "sample/pose_limits.h"

namespace kdsm::cli {

const char* const kLbsHelp =
    "usage: kdsm lbs [--kdsm FILE] [--poses B] [--repeat R] [--seed S] [--indices N]\n"
    "                [--check] [--out DIR] [--backend cpu|vulkan|auto] [--device N]\n"
    "\n"
    "Skins a KDSM's tet vertices (kdsm build's model.kdsm; default: the built-in sample's,\n"
    "built here at default settings) in B poses drawn by the pose sampler at once, R times,\n"
    "and reports the best run: wall time, device time (Vulkan timestamps), vertex·poses per\n"
    "second and effective memory traffic.\n"
    "\n"
    "  --kdsm FILE     the KDSM to skin (default: build the sample's, ~10 s)\n"
    "  --poses B       poses per batch (default 64)\n"
    "  --repeat R      timed runs (default 5)\n"
    "  --seed S        seed of the pose sampler (default 1)\n"
    "  --indices N     skin only N vertices (every #V/N-th), as at inference\n"
    "  --check         also run the CPU oracle and report the max relative error\n"
    "  --out DIR       write rest.ply, pose0.ply, positions.npy (B×I×3 float32, metres)\n"
    "                  and transforms.npy (B×J×3×4) into DIR\n"
    "  --backend X     cpu, vulkan or auto (default auto: Vulkan on a GPU, else CPU)\n"
    "  --device N      Vulkan device index (kdsm devices); also KDSM_DEVICE\n";

int run_lbs(Args& args) {
  const std::optional<std::string> kdsm_file = args.value("--kdsm");
  const auto poses = uint32_t(args.integer("--poses", 64, 1, 10'000'000));
  const uint64_t seed = args.integer("--seed", sample::kPoseSeed, 0, UINT64_MAX);
  const auto repeat = int(args.integer("--repeat", 5, 1, 1000));
  const uint64_t index_count = args.integer("--indices", 0, 0, UINT32_MAX);
  const bool check = args.flag("--check");
  const std::optional<std::string> out_dir = args.value("--out");
  const kernels::KernelOptions options = read_backend_options(args);
  args.finish();

  const auto t0 = std::chrono::steady_clock::now();
  build::Kdsm kdsm;
  if (kdsm_file) {
    kdsm = build::read_kdsm(*kdsm_file);
  } else {
    std::fprintf(stderr, "kdsm lbs: building the sample KDSM at default settings (--kdsm FILE skips this)\n");
    kdsm = build::run_build(build::BuildConfig::defaults(), sample::make_mannequin(), nullptr);
  }
  const auto t1 = std::chrono::steady_clock::now();
  const auto v_count = uint32_t(kdsm.tets.num_vertices());
  const uint32_t j_count = uint32_t(kdsm.body.skeleton.size());
  if (index_count > v_count) {
    throw Error("lbs", ErrorKind::kUsage,
                "--indices " + std::to_string(index_count) + ": the KDSM has " + std::to_string(v_count) +
                    " vertices");
  }

  // The output and transforms are held in memory whole: refuse sizes that cannot fit rather
  // than die in the allocator half-way.
  const size_t i_count = index_count ? size_t(index_count) : size_t(v_count);
  const double out_bytes = double(poses) * (double(i_count) * 12.0 + double(j_count) * 48.0);
  const double memory = double(sysconf(_SC_PHYS_PAGES)) * double(sysconf(_SC_PAGE_SIZE));
  if (out_bytes > 0.5 * memory) {
    throw Error("lbs", ErrorKind::kUsage,
                "the output of " + std::to_string(out_bytes / 1e9) +
                    " GB needs more than half of this machine's " +
                    std::to_string(memory / 1e9) + " GB; use fewer --poses or --indices");
  }
  std::vector<uint32_t> indices;
  for (uint64_t i = 0; i < index_count; ++i) indices.push_back(uint32_t(i * v_count / index_count));

  std::vector<float> transforms;
  transforms.reserve(size_t(poses) * j_count * 12);
  dataset::PoseSampler sampler(kdsm.body.skeleton, seed);
  for (uint32_t b = 0; b < poses; ++b) body::append_skinning_transforms(kdsm.body.skeleton, sampler.next().pose, transforms);

  kernels::Kernels k = kernels::make_kernels(options);
  if (!k.notice.empty()) std::fprintf(stderr, "%s\n", k.notice.c_str());
  std::printf("kdsm lbs: %u vertices (%zu skinned) × %u poses, K=%u, J=%u, backend %s (%s)\n", v_count, i_count,
              poses, kdsm.influences, j_count, kernels::to_string(k.backend), k.device_name.c_str());
  std::printf("  %s the KDSM in %.1f ms\n", kdsm_file ? "read" : "built",
              std::chrono::duration<double, std::milli>(t1 - t0).count());

  const kernels::LbsRig rig{kdsm.tets.vertices, kdsm.joints, kdsm.weights, kdsm.influences, j_count};
  const auto t2 = std::chrono::steady_clock::now();
  k.lbs->set_rig(rig);
  const auto t3 = std::chrono::steady_clock::now();
  std::printf("  rig set (copied/uploaded) in %.1f ms\n",
              std::chrono::duration<double, std::milli>(t3 - t2).count());

  std::vector<float> out(size_t(poses) * i_count * 3);
  double best_wall = 1e300, best_device = 0.0;
  for (int r = 0; r < repeat; ++r) {
    const auto a = std::chrono::steady_clock::now();
    k.lbs->run(transforms, indices, out);
    const double wall = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a).count();
    if (wall < best_wall) {
      best_wall = wall;
      best_device = k.lbs->last_device_ms();
    }
  }
  const double vp = double(poses) * double(i_count);
  const double bytes = vp * 12.0 + double(poses) * j_count * 48.0 + double(i_count) * (12.0 + 8.0 * kdsm.influences);
  std::printf("  best of %d: %.2f ms wall, %.2f ms device → %.3f G vertex·poses/s, %.1f GB/s "
              "effective\n",
              repeat, best_wall, best_device, vp / best_wall * 1e-6, bytes / best_wall * 1e-6);

  int status = 0;
  if (check) {
    std::vector<float> reference(out.size());
    kernels::lbs_cpu(rig, transforms, indices, reference);
    const kernels::LbsComparison c = kernels::compare_lbs(rig, transforms, indices, out, reference);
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
    io::write_ply_points(dir / "rest.ply", kdsm.tets.vertices);
    io::write_ply_points(dir / "pose0.ply", std::span(out).first(i_count * 3));
    const size_t p_shape[3] = {poses, i_count, 3};
    io::write_npy(dir / "positions.npy", out, p_shape);
    const size_t t_shape[4] = {poses, j_count, 3, 4};
    io::write_npy(dir / "transforms.npy", transforms, t_shape);
    std::printf("  wrote rest.ply, pose0.ply, positions.npy, transforms.npy to %s\n", dir.string().c_str());
  }
  return status;
}

}  // namespace kdsm::cli
