// kdsm: the command line. Parses the subcommand, runs it, maps kdsm::Error kinds to exit
// codes (kernels/error.h) and prints one clear line for an error.
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "base/error.h"
#include "cli/commands.h"
#include "cli/entry.h"

#ifndef KDSM_VERSION
#define KDSM_VERSION "unknown"
#endif

namespace kdsm::cli {

kernels::KernelOptions read_backend_options(Args& args) {
  kernels::KernelOptions options;
  options.backend = kernels::parse_backend(args.text("--backend", "auto"));
  if (const auto device = args.optional_integer("--device", 0, 1023)) {
    options.device_index = int(*device);
  }
  options.workgroup_size = uint32_t(args.integer("--workgroup", 0, 0, 1024));
  options.lbs_poses_per_invocation =
      uint32_t(args.integer("--poses-per-invocation", 0, 0, 1024));
  return options;
}

namespace {

const Command kCommands[] = {
    {"devices", "list the Vulkan devices", kDevicesHelp, run_devices},
    {"body", "load a skinned glTF character and summarise or export it", kBodyHelp, run_body},
    {"build", "build the KDSM of a body (or the built-in mannequin)", kBuildHelp, run_build},
    {"shirt", "make the sample T-shirt of a body, with its pixel coordinates", kShirtHelp, run_shirt},
    {"sample", "write the sample world: body, KDSM, shirt, poses and simulated ground truth",
     kSampleHelp, run_sample},
    {"simulate", "simulate the cloth through a motion clip: PLY frames, cloth.npy, per-frame checks",
     kSimulateHelp, run_simulate},
    {"methods", "Method 1, Method 2 and the Hybrid on the sample: the paper's Table 1",
     kMethodsHelp, run_methods},
    {"lbs", "batched LBS of a KDSM in sampled poses: throughput and CPU check", kLbsHelp,
     run_lbs},
    {"import", "import a rest cloth mesh and its ground-truth frames, checked", kImportHelp,
     run_import},
    {"generate", "the training dataset in bulk: GT, d(θ) of each method, pixel images",
     kGenerateHelp, run_generate},
    {"merge", "join the shards of a `generate --shard` job into one dataset", kMergeHelp,
     run_merge},
    {"train", "train the network on a dataset (libtorch): d(θ) images from the pose", kTrainHelp,
     run_train},
    {"infer", "a trained model's cloth for poses, a BVH clip or random poses", kInferHelp, run_infer},
    {"eval", "trained models against the ground truth: the paper's Tables 2 and 3", kEvalHelp, run_eval},
};

void print_help() {
  std::printf(
      "kdsm %s — skinned tetrahedral parameterization of 3-D space for neural-network cloth\n"
      "\n"
      "usage: kdsm <command> [options]     kdsm <command> --help     kdsm --version\n"
      "\n"
      "commands:\n",
      KDSM_VERSION);
  for (const Command& c : kCommands) std::printf("  %-10s %s\n", c.name, c.summary);
  std::printf(
      "\n"
      "Options shared by commands that run kernels:\n"
      "  --backend cpu|vulkan|auto   kernel backend (default auto: Vulkan on a GPU, else CPU)\n"
      "  --device N                  Vulkan device index from `kdsm devices` (or KDSM_DEVICE)\n"
      "  --workgroup N               Vulkan workgroup size (default 64 on CPU devices, 128)\n"
      "  --poses-per-invocation N    poses one LBS shader invocation loops over\n"
      "\n"
      "Environment: KDSM_DEVICE=N, KDSM_VK_VALIDATION=1 (Vulkan validation layers; any\n"
      "validation message is an error), VK_DRIVER_FILES (choose the Vulkan driver).\n"
      "\n"
      "Exit codes: 0 ok, 1 a check failed, 2 usage, 3 bad input, 4 unsupported, 5 i/o,\n"
      "6 Vulkan device, 70 internal error.\n");
}

int run(int argc, char** argv) {
  std::vector<std::string> words(argv + 1, argv + argc);
  if (words.empty() || words[0] == "--help" || words[0] == "-h" || words[0] == "help") {
    print_help();
    return words.empty() ? 2 : 0;
  }
  if (words[0] == "--version") {
    std::printf("kdsm %s (%s%s)\n", KDSM_VERSION, kernels::vulkan_built() ? "vulkan" : "no vulkan",
#ifdef KDSM_HAVE_TETGEN
                ", tetgen: AGPL-3 binary"
#else
                ""
#endif
    );
    return 0;
  }
  for (const Command& c : kCommands) {
    if (words[0] != c.name) continue;
    std::vector<std::string> rest(words.begin() + 1, words.end());
    for (const std::string& w : rest) {
      if (w == "--help" || w == "-h") {
        std::printf("%s", c.help);
        return 0;
      }
    }
    Args args(std::move(rest));
    return c.run(args);
  }
  throw Error("cli", ErrorKind::kUsage, "unknown command " + words[0] + " (see kdsm --help)");
}

}  // namespace
}  // namespace kdsm::cli

int main(int argc, char** argv) {
  return kdsm::cli::guarded_main([&] { return kdsm::cli::run(argc, argv); });
}
