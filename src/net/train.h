#pragma once
// Training the network with libtorch (paper §7 "Network Training"; DESIGN.md §9): L2 loss
// on the normalised images over covered pixels only, Adam, the dataset's split, per-channel
// normalisation from the training rows, a validation loss every epoch, a checkpoint every
// epoch (resumable), the model file rewritten every epoch with the best epoch's weights
// (lowest validation loss), an optional early stop and learning-rate schedule, a
// loss-curve PNG.
//
// The only translation unit with torch/torch.h (it compiles slowly), with torch_forward,
// the libtorch forward pass the kernels are checked against.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "net/network.h"

namespace kdsm::net {

struct TrainConfig {
  std::string preset = "small";  // NetSpec::preset
  std::string target = "hybrid"; // images_<target>.npy
  uint32_t epochs = 30;
  uint32_t batch = 32;
  float learning_rate = 1e-3f;
  uint64_t seed = 1;             // initial weights and the shuffle of every epoch
  int threads = 0;               // 0: every core
  size_t max_train = 0;          // use only the first rows of the training split; 0: all
  // Training to convergence (issue 20, item 6). patience > 0: stop once the validation loss
  // has not improved (by a relative 1e-4) for that many epochs; 0: run every epoch.
  uint32_t patience = 0;
  // "constant", or "plateau": multiply the rate by lr_factor once the validation loss has
  // not improved for lr_patience epochs (PyTorch's ReduceLROnPlateau, mode min, rel 1e-4),
  // not below min_lr.
  std::string schedule = "constant";
  uint32_t lr_patience = 3;
  float lr_factor = 0.5f;
  float min_lr = 1e-6f;
  static TrainConfig defaults() { return {}; }
};

struct EpochReport {
  uint32_t epoch = 0;            // 1-based
  double train_loss = 0;         // mean over the epoch's batches (normalised units²)
  double val_loss = 0;           // over the whole validation split, eval mode
  double val_rms_cm = 0;         // RMS of the image error over covered pixels, in cm
  double seconds = 0;
};

// Where a run stands after `history` (its epochs so far): the rate the next epoch uses,
// the best epoch (lowest validation loss; its weights are what MODEL holds) and whether
// the early stop has fired. A function of the history alone, so a resumed run replays it.
struct TrainSchedule {
  float learning_rate = 0;
  uint32_t best_epoch = 0;  // 0: none yet
  double best_val = 0;
  bool stop = false;
  uint32_t reductions = 0;  // times the rate was cut
};
TrainSchedule replay_schedule(const TrainConfig& config, const std::vector<EpochReport>& history);

struct TrainReport {
  std::vector<EpochReport> epochs;  // every epoch so far, resumed ones included
  TrainSchedule schedule;           // after the last epoch: best epoch, rate, early stop
  bool interrupted = false;
  size_t parameters = 0;
};

// Trains on `data` (a dataset directory) and writes `model` (model_file.h), beside it
// "<model>.ckpt/" (the checkpoint: torch state, optimiser, epoch history) and
// "<model>.loss.png". resume: continue from the checkpoint (its settings must match).
// SIGINT finishes the current batch, saves the checkpoint and returns interrupted.
// Throws kdsm::Error (stage "train").
TrainReport run_train(const TrainConfig& config, const std::filesystem::path& data,
                      const std::filesystem::path& model, bool resume,
                      const std::function<void(const std::string&)>& say,
                      const std::function<void(size_t, size_t)>& progress);

// libtorch's forward pass of `network` in eval mode (batch norm with running statistics),
// de-normalised: batch × 6×R×R images, channel-major. inputs: batch × 90.
std::vector<float> torch_forward(const Network& network, std::span<const float> inputs, size_t batch,
                                 int threads = 0);

// The same, keeping the torch module between calls (for benchmarks).
class TorchForward {
 public:
  explicit TorchForward(const Network& network, int threads = 0);
  ~TorchForward();
  std::vector<float> run(std::span<const float> inputs, size_t batch);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Seconds per training step (forward, masked L2 loss, backward, Adam) of a network of this
// spec at this batch on random data, averaged over `steps` after one warm-up step.
double time_train_steps(const NetSpec& spec, uint32_t batch, int steps, int threads = 0);

// libtorch's CPU thread count after set (0: every core).
int torch_threads(int threads);

}  // namespace kdsm::net
