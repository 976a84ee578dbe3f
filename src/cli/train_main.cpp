// kdsm-train: `kdsm train` in its own executable, the only one that links libtorch (`kdsm
// train` execs it; train_command.cpp). Run alone it takes the same arguments.
#include <cstdio>
#include <string>
#include <vector>

#include "cli/commands.h"
#include "cli/entry.h"

int main(int argc, char** argv) {
  return kdsm::cli::guarded_main([&] {
    std::vector<std::string> words(argv + 1, argv + argc);
    for (const std::string& w : words) {
      if (w == "--help" || w == "-h") {
        std::printf("%s", kdsm::cli::kTrainHelp);
        return 0;
      }
    }
    kdsm::cli::Args args(std::move(words));
    return kdsm::cli::run_train(args);
  });
}
