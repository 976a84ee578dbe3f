#pragma once
// The kdsm subcommands. Each takes its arguments (after the subcommand name), prints
// what it did and returns the process exit code; errors are thrown as kdsm::Error.
#include "cli/args.h"
#include "kernels/kernels.h"

namespace kdsm::cli {

struct Command {
  const char* name;
  const char* summary;
  const char* help;  // full --help text
  int (*run)(Args& args);
};

// --backend cpu|vulkan|auto and --device N, shared by every command that runs kernels.
kernels::KernelOptions read_backend_options(Args& args);

int run_devices(Args& args);
int run_body(Args& args);
int run_build(Args& args);
int run_shirt(Args& args);
int run_sample(Args& args);
int run_simulate(Args& args);
int run_methods(Args& args);
int run_lbs(Args& args);
int run_import(Args& args);
int run_generate(Args& args);
int run_merge(Args& args);
int run_train(Args& args);
int run_infer(Args& args);
int run_eval(Args& args);

extern const char* const kDevicesHelp;
extern const char* const kBodyHelp;
extern const char* const kBuildHelp;
extern const char* const kShirtHelp;
extern const char* const kSampleHelp;
extern const char* const kSimulateHelp;
extern const char* const kMethodsHelp;
extern const char* const kLbsHelp;
extern const char* const kImportHelp;
extern const char* const kGenerateHelp;
extern const char* const kMergeHelp;
extern const char* const kTrainHelp;
extern const char* const kInferHelp;
extern const char* const kEvalHelp;


}  // namespace kdsm::cli
