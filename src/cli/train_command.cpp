// `kdsm train`: the network on a dataset (net/train.h). Built twice: into kdsm-train, which
// links libtorch and trains, and into kdsm, whose run_train hands the arguments to the
// kdsm-train beside it (exec), so that no other command loads libtorch (issue 21: `kdsm
// --version` took 0.65 s and 190 MB with it).
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "base/error.h"
#include "cli/commands.h"
#include "cli/progress.h"
#ifdef KDSM_HAVE_TORCH
#include "net/train.h"
#endif

namespace kdsm::cli {

const char* const kTrainHelp =
    "usage: kdsm train --data DIR --out MODEL [--epochs N] [--batch B] [--preset NAME]\n"
    "                  [--target hybrid|method1|method2|uvn] [--lr RATE] [--seed S] [--threads T]\n"
    "                  [--max-train N] [--patience P] [--lr-schedule constant|plateau]\n"
    "                  [--lr-patience N] [--lr-factor F] [--min-lr RATE] [--resume] [--quiet]\n"
    "\n"
    "Trains the network that maps the 90 pose inputs to the 6×R×R images of d(θ) (the paper's\n"
    "§7, after Jin et al.) on a dataset made by `kdsm generate` (DIR): its training rows\n"
    "(split.json; --max-train keeps only the first N), images_<target>.npy (default hybrid;\n"
    "uvn is the body-surface baseline on Method 2's offsets), L2 loss over covered pixels of\n"
    "the per-channel normalised images, Adam at --lr (default 1e-3), --batch (default 32),\n"
    "--epochs (default 30), --preset small (default: trains on two cores in minutes), paper\n"
    "(3.5 M parameters), or their Jin et al.-style twins jin-small and jin (an 8×8 start and a\n"
    "final 3×3 layer; see src/net/network.h). Every epoch: the validation loss and RMS image error (cm), MODEL (a\n"
    "safetensors file: weights, architecture, normalisation; see src/net/model_file.h),\n"
    "MODEL.ckpt/ (the checkpoint) and MODEL.loss.png (the loss curve). --resume continues\n"
    "from the checkpoint, also after Ctrl-C (which stops after the current batch, saving it;\n"
    "exit code 130). MODEL always holds the weights of the epoch with the lowest validation\n"
    "loss (its info says which: best_epoch). To convergence: --patience P stops once the\n"
    "validation loss has not improved (relative 1e-4) for P epochs (default 0: every epoch\n"
    "runs); --lr-schedule plateau multiplies the rate by --lr-factor (default 0.5) once it has\n"
    "not improved for more than --lr-patience epochs (default 3), down to --min-lr (default\n"
    "1e-6). Needs a build with libtorch (KDSM_WITH_TORCH).\n";

int run_train(Args& args) {
#ifdef KDSM_HAVE_TORCH
  const std::optional<std::string> data = args.value("--data"), out = args.value("--out");
  net::TrainConfig c = net::TrainConfig::defaults();
  c.epochs = uint32_t(args.integer("--epochs", c.epochs, 1, 100000));
  c.batch = uint32_t(args.integer("--batch", c.batch, 2, 65536));
  c.preset = args.text("--preset", c.preset);
  c.target = args.text("--target", c.target);
  c.seed = args.integer("--seed", c.seed, 0, UINT64_MAX);
  c.threads = int(args.integer("--threads", 0, 0, 1024));
  c.max_train = args.integer("--max-train", 0, 0, UINT64_MAX);
  c.learning_rate = float(args.real("--lr", c.learning_rate, 0.0, 1.0));
  c.patience = uint32_t(args.integer("--patience", c.patience, 0, 100000));
  c.schedule = args.text("--lr-schedule", c.schedule);
  c.lr_patience = uint32_t(args.integer("--lr-patience", c.lr_patience, 0, 100000));
  c.lr_factor = float(args.real("--lr-factor", c.lr_factor, 0.0, 1.0));
  c.min_lr = float(args.real("--min-lr", c.min_lr, 0.0, 1.0));
  const bool resume = args.flag("--resume"), quiet = args.flag("--quiet");
  args.finish();
  if (!data || !out) throw Error("cli", ErrorKind::kUsage, "kdsm train needs --data DIR and --out MODEL");
  std::unique_ptr<Progress> progress;
  const net::TrainReport r = net::run_train(
      c, *data, *out, resume,
      [&](const std::string& line) {
        if (!quiet) std::fprintf(stderr, "train: %s\n", line.c_str());
      },
      [&](size_t done, size_t total) {
        if (!progress) progress = std::make_unique<Progress>("train", total, quiet);
        progress->update(done);
      });
  if (r.interrupted) {
    std::fprintf(stderr, "kdsm train: interrupted after %zu epochs; run again with --resume to continue\n",
                 r.epochs.size());
    return 130;
  }
  if (progress) progress->finish();
  if (!r.epochs.empty()) {
    const net::EpochReport& e = r.epochs.back();
    const net::EpochReport& b = r.schedule.best_epoch > 0 ? r.epochs[r.schedule.best_epoch - 1] : e;
    std::printf("kdsm train: %s after %u epochs%s: holds epoch %u, validation loss %.5f, RMS %.3f cm (%zu parameters; "
                "final rate %.3g after %u cuts)\n",
                out->c_str(), e.epoch, r.schedule.stop ? " (early stop)" : "", b.epoch, b.val_loss, b.val_rms_cm,
                r.parameters, double(r.schedule.learning_rate), r.schedule.reductions);
  }
  return 0;
#else
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  const fs::path trainer = self.parent_path() / "kdsm-train";
  if (ec || !fs::exists(trainer)) {
    throw Error("train", ErrorKind::kUnsupported,
                "this build has no libtorch: kdsm-train is not beside " + (ec ? std::string("kdsm") : self.string()) +
                    " (configure with -DKDSM_WITH_TORCH=ON)");
  }
  std::vector<std::string> words = {trainer.string()};
  words.insert(words.end(), args.all().begin(), args.all().end());
  std::vector<char*> argv;
  for (std::string& w : words) argv.push_back(w.data());
  argv.push_back(nullptr);
  std::fflush(nullptr);
  execv(trainer.c_str(), argv.data());
  throw Error("train", ErrorKind::kIo, "cannot run " + trainer.string() + ": " + std::strerror(errno));
#endif
}

}  // namespace kdsm::cli
