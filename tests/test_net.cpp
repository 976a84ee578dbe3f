// The model file (net/model_file.h) and, in builds with libtorch, training and libtorch's
// forward pass (net/train.h): the kernels against libtorch on the same weights, the loss
// falling on a tiny dataset, a checkpoint resuming to the same loss.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include "base/error.h"
#include "io/npy.h"
#include "kernels/conv_transpose.h"
#include "net/model_file.h"
#include "net/network.h"
#include "tests/vk_test_env.h"
#ifdef KDSM_HAVE_TORCH
#include "net/train.h"
#endif

namespace kdsm {
namespace {

namespace fs = std::filesystem;

fs::path temp_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("kdsm_test_net_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

net::NetSpec spec_of(uint32_t resolution, std::vector<uint32_t> widths) {
  net::NetSpec s;
  s.resolution = resolution;
  s.widths = std::move(widths);
  return s;
}

std::string error_of(const fs::path& path) {
  try {
    net::read_model(path);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(ModelFile, RoundTripsEveryTensorAndTheMetadata) {
  const fs::path d = temp_dir("roundtrip");
  net::Network n = net::random_network(spec_of(32, {20, 10, 5}), 5);
  n.info = {{"target", "hybrid"}, {"epochs", "3"}};
  net::write_model(d / "m.safetensors", n);
  const net::Network r = net::read_model(d / "m.safetensors");
  EXPECT_EQ(r.spec.json(), n.spec.json());
  ASSERT_EQ(r.layers.size(), n.layers.size());
  for (size_t i = 0; i < n.layers.size(); ++i) {
    EXPECT_EQ(r.layers[i].weight, n.layers[i].weight);
    EXPECT_EQ(r.layers[i].bias, n.layers[i].bias);
    EXPECT_EQ(r.layers[i].bn_var, n.layers[i].bn_var);
  }
  EXPECT_EQ(r.norm_std, n.norm_std);
  EXPECT_EQ(r.info.at("epochs"), "3");
  // The Jin-style shape (8×8 kernel first, a final 3×3 layer) round-trips too.
  const net::Network j = net::random_network(net::NetSpec::preset("jin-small", 32), 6);
  net::write_model(d / "j.safetensors", j);
  const net::Network jr = net::read_model(d / "j.safetensors");
  EXPECT_EQ(jr.spec.start, 8u);
  EXPECT_EQ(jr.spec.final_kernel, 3u);
  ASSERT_EQ(jr.layers.size(), j.layers.size());
  for (size_t i = 0; i < j.layers.size(); ++i) {
    EXPECT_EQ(jr.layers[i].kernel, j.layers[i].kernel);
    EXPECT_EQ(jr.layers[i].weight, j.layers[i].weight);
  }
  fs::remove_all(d);
}

TEST(ModelFile, BadFilesNameTheFileAndTheProblem) {
  const fs::path d = temp_dir("bad");
  const fs::path good = d / "good.safetensors";
  net::write_model(good, net::random_network(spec_of(16, {8, 4}), 1));
  std::string bytes;
  {
    std::ifstream in(good, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  auto write = [&](const std::string& name, const std::string& b) {
    std::ofstream(d / name, std::ios::binary) << b;
    return d / name;
  };
  // Truncated data.
  EXPECT_NE(error_of(write("short.safetensors", bytes.substr(0, bytes.size() - 10))).find("short.safetensors"),
            std::string::npos);
  // A header length past the end.
  std::string huge = bytes;
  huge[5] = char(0x7f);
  EXPECT_NE(error_of(write("huge.safetensors", huge)).find("does not fit the file"), std::string::npos);
  // An architecture that does not match the weights: widths [8, 4] claimed as [9, 4].
  std::string other = bytes;
  const size_t at = other.find("[8,4]");
  ASSERT_NE(at, std::string::npos);
  other.replace(at, 5, "[9,4]");
  const std::string e = error_of(write("arch.safetensors", other));
  EXPECT_NE(e.find("arch.safetensors"), std::string::npos) << e;
  EXPECT_NE(e.find("the architecture in the header needs"), std::string::npos) << e;
  // Not a model at all.
  EXPECT_NE(error_of(write("text.safetensors", "hello")).find("text.safetensors"), std::string::npos);
  // An architecture far larger than the file (the fuzzer found one whose weights came to a
  // terabyte): refused by its tensors' shapes, before anything is allocated.
  uint64_t n = 0;
  for (int i = 0; i < 8; ++i) n |= uint64_t(uint8_t(bytes[size_t(i)])) << (8 * i);
  std::string header = bytes.substr(8, n);
  const size_t in_at = header.find("\\\"inputs\\\":90");
  ASSERT_NE(in_at, std::string::npos) << header;
  auto with_inputs = [&](const std::string& value) {
    std::string h = header;
    h.replace(in_at, 13, "\\\"inputs\\\":" + value);
    std::string file(8, '\0');
    for (int i = 0; i < 8; ++i) file[size_t(i)] = char(uint8_t(h.size() >> (8 * i)));
    return file + h + bytes.substr(8 + n);
  };
  const std::string g = error_of(write("giant.safetensors", with_inputs("4000000000")));
  EXPECT_NE(g.find("giant.safetensors"), std::string::npos) << g;
  EXPECT_NE(g.find("the architecture in the header needs [4000000000, 8, 4, 4]"), std::string::npos) << g;
  // A count written as a float too large for it (the fuzzer again: converting it was
  // undefined behaviour), and a negative one.
  for (const std::string v : {"1e+105", "-3", "2.5"}) {
    const std::string f = error_of(write("float.safetensors", with_inputs(v)));
    EXPECT_NE(f.find("\"inputs\" is " + v + ", not a count"), std::string::npos) << f;
  }
  fs::remove_all(d);
}

#ifdef KDSM_HAVE_TORCH

// The forward pass of both backends against libtorch's on the same random weights, over
// the presets and an odd-width network. backend: nullptr for the CPU kernel.
void expect_kernel_matches_libtorch(bool vulkan) {
  struct Case {
    net::NetSpec spec;
    size_t batch;
  };
  const Case cases[] = {{net::NetSpec::preset("small", 32), 1},
                        {net::NetSpec::preset("small", 128), 4},
                        {spec_of(64, {33, 17, 9, 5}), 3},
                        {net::NetSpec::preset("paper", 128), 2},
                        {net::NetSpec::preset("jin-small", 64), 3},
                        {net::NetSpec::preset("jin", 128), 1}};
  uint64_t seed = 1;
  for (const Case& c : cases) {
    const net::Network n = net::random_network(c.spec, seed++);
    std::mt19937_64 rng(seed++);
    std::uniform_real_distribution<float> u(-1, 1);
    std::vector<float> x(c.batch * 90);
    for (float& v : x) v = u(rng);
    const std::vector<float> want = net::torch_forward(n, x, c.batch);
    auto kernel = vulkan ? kernels::make_conv_transpose_vk() : kernels::make_conv_transpose_cpu();
    kernel->set_network(net::fold_network(n));
    std::vector<float> got(want.size(), NAN);
    kernel->run(x, c.batch, got);
    // libtorch sums in its own order: 1e-4 norm-wise, and 1e-4 element-wise with each image
    // channel judged on its own scale (floor 1 % of the channel's largest value).
    EXPECT_LT(kernels::conv_relative_error(got, want), 1e-4) << kernel->backend_name() << ", R " << c.spec.resolution;
    const kernels::ConvTransposeErrorReport e = kernels::conv_elementwise_error(got, want, c.batch, 6, c.spec.resolution);
    std::printf("%s, R %u: %s\n", std::string(kernel->backend_name()).c_str(), c.spec.resolution, e.describe().c_str());
    EXPECT_LT(e.worst, 1e-4) << kernel->backend_name() << ", R " << c.spec.resolution << ": " << e.describe();
  }
}

TEST(TorchForward, CpuKernelMatchesLibtorchOnTheSameWeights) { expect_kernel_matches_libtorch(false); }

TEST(TorchForward, VulkanKernelMatchesLibtorchOnTheSameWeights) {
  KDSM_REQUIRE_VULKAN();
  expect_kernel_matches_libtorch(true);
  kdsm::test::expect_no_validation_messages();
}

// A dataset directory of `rows` examples whose images are smooth functions of the inputs
// (what a network can learn in a few epochs), with the files TrainingData reads.
fs::path tiny_dataset(const std::string& name, size_t rows, uint32_t r) {
  const fs::path d = temp_dir(name);
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<float> inputs(rows * 90), images(rows * 6 * r * r), mask(2 * r * r);
  for (size_t i = 0; i < 2 * r * r; ++i) {
    const size_t p = i % (r * r), y = p / r, x = p % r;
    mask[i] = (x > 1 && y > 1 && x + 2 < r && y + 2 < r) ? 1.0f : 0.0f;
  }
  for (size_t k = 0; k < rows; ++k) {
    float* in = &inputs[k * 90];
    for (size_t j = 0; j < 90; ++j) in[j] = u(rng);
    for (size_t c = 0; c < 6; ++c) {
      for (size_t y = 0; y < r; ++y) {
        for (size_t x = 0; x < r; ++x) {
          const float fx = float(x) / float(r), fy = float(y) / float(r);
          images[((k * 6 + c) * r + y) * r + x] =
              0.02f * (in[c] * fx + in[c + 6] * fy + in[c + 12] * fx * fy + 0.5f * in[c + 18]);
        }
      }
    }
  }
  const size_t is[] = {rows, 90}, ims[] = {rows, 6, r, r}, ms[] = {2, r, r};
  io::write_npy(d / "inputs.npy", inputs, is);
  io::write_npy(d / "images_hybrid.npy", images, ims);
  io::write_npy(d / "mask.npy", mask, ms);
  std::ofstream split(d / "split.json");
  const size_t train = rows * 8 / 10, val = rows / 10;
  split << "{\"train\": [";
  for (size_t k = 0; k < train; ++k) split << (k ? ", " : "") << k;
  split << "], \"val\": [";
  for (size_t k = train; k < train + val; ++k) split << (k > train ? ", " : "") << k;
  split << "], \"test\": [";
  for (size_t k = train + val; k < rows; ++k) split << (k > train + val ? ", " : "") << k;
  split << "]}\n";
  std::ofstream(d / "manifest.json") << "{}\n";
  return d;
}

net::TrainConfig tiny_config(uint32_t epochs) {
  net::TrainConfig c;
  c.epochs = epochs;
  c.batch = 16;
  c.threads = 2;
  return c;
}

const auto kQuiet = [](const std::string&) {};
const auto kNoProgress = [](size_t, size_t) {};

TEST(Training, TheLossFallsWithinAFewEpochs) {
  const fs::path d = tiny_dataset("falls", 160, 16);
  const net::TrainReport r = net::run_train(tiny_config(6), d, d / "model.safetensors", false, kQuiet, kNoProgress);
  ASSERT_EQ(r.epochs.size(), 6u);
  // Normalised targets start near unit variance. Over 6 epochs of 8 batches the training
  // loss of this learnable map falls at least 4× (measured: 1.19 → 0.19) and the loss on
  // the 16 unseen validation rows at least 1.5× (0.97 → 0.48); a network that does not
  // learn, or a loss that ignores the targets, falls by neither.
  EXPECT_LT(r.epochs.back().train_loss, r.epochs.front().train_loss / 4) << r.epochs.front().train_loss;
  EXPECT_LT(r.epochs.back().val_loss, r.epochs.front().val_loss / 1.5) << r.epochs.front().val_loss;
  EXPECT_TRUE(fs::exists(d / "model.safetensors.loss.png"));
  const net::Network m = net::read_model(d / "model.safetensors");
  EXPECT_EQ(m.info.at("epochs"), "6");
  fs::remove_all(d);
}

TEST(Training, ACheckpointResumesToTheSameLoss) {
  const fs::path d = tiny_dataset("resume", 96, 16);
  const net::TrainReport full = net::run_train(tiny_config(3), d, d / "a.safetensors", false, kQuiet, kNoProgress);
  net::run_train(tiny_config(2), d, d / "b.safetensors", false, kQuiet, kNoProgress);
  const net::TrainReport resumed = net::run_train(tiny_config(3), d, d / "b.safetensors", true, kQuiet, kNoProgress);
  ASSERT_EQ(full.epochs.size(), 3u);
  ASSERT_EQ(resumed.epochs.size(), 3u);
  EXPECT_NEAR(resumed.epochs[2].train_loss, full.epochs[2].train_loss, 1e-6 * full.epochs[2].train_loss);
  EXPECT_NEAR(resumed.epochs[2].val_loss, full.epochs[2].val_loss, 1e-6 * full.epochs[2].val_loss);
  const net::Network a = net::read_model(d / "a.safetensors"), b = net::read_model(d / "b.safetensors");
  EXPECT_LT(kernels::conv_relative_error(b.layers[2].weight, a.layers[2].weight), 1e-6);
  fs::remove_all(d);
}

// The schedule as a function of the history, worked by hand: rate cut by half after more
// than lr_patience epochs without a relative 1e-4 improvement, never below min_lr; the
// best epoch the strictly lowest loss; the stop once `patience` epochs pass without one.
TEST(Training, TheScheduleReplaysTheHistoryAsWorkedByHand) {
  net::TrainConfig c;
  c.learning_rate = 1e-3f;
  c.schedule = "plateau";
  c.lr_patience = 1;
  c.lr_factor = 0.5f;
  c.min_lr = 2e-4f;
  c.patience = 3;
  const double val[] = {1.0, 0.8, 0.8, 0.81, 0.79999, 0.9, 0.95, 0.96};
  std::vector<net::EpochReport> h;
  for (uint32_t e = 0; e < 8; ++e) h.push_back({e + 1, 1.0, val[e], 0.0, 0.0});
  auto first = [&](size_t n) { return net::replay_schedule(c, std::vector<net::EpochReport>(h.begin(), h.begin() + long(n))); };
  // Epochs 1, 2 improve; 3 and 4 do not: the second bad epoch (> 1) halves the rate.
  EXPECT_FLOAT_EQ(first(3).learning_rate, 1e-3f);
  EXPECT_FLOAT_EQ(first(4).learning_rate, 5e-4f);
  EXPECT_EQ(first(4).best_epoch, 2u);
  EXPECT_FALSE(first(4).stop);
  // 0.79999 is the lowest loss (best weights) but not by 1e-4 relative: epoch 2 was the
  // last improvement, and 5 − 2 = 3 epochs without one fire the stop.
  EXPECT_EQ(first(5).best_epoch, 5u);
  EXPECT_DOUBLE_EQ(first(5).best_val, 0.79999);
  EXPECT_TRUE(first(5).stop);
  // Two more cuts (epochs 6 and 8), the last held at min_lr.
  const net::TrainSchedule all = first(8);
  EXPECT_FLOAT_EQ(all.learning_rate, 2e-4f);
  EXPECT_EQ(all.reductions, 3u);
  // The constant schedule keeps the rate; no patience, no stop; a NaN epoch is never best.
  c.schedule = "constant";
  c.patience = 0;
  EXPECT_FLOAT_EQ(first(8).learning_rate, 1e-3f);
  EXPECT_FALSE(first(8).stop);
  h[0].val_loss = NAN;
  EXPECT_EQ(first(1).best_epoch, 0u);
  EXPECT_EQ(first(2).best_epoch, 2u);
}

// With --patience the run stops by itself, and MODEL holds the best epoch's weights: those
// of a fresh run of exactly that many epochs (training is deterministic: see the resume
// test), not the last epoch's.
TEST(Training, AnEarlyStopKeepsTheBestEpochsWeights) {
  const fs::path d = tiny_dataset("early", 96, 16);
  net::TrainConfig c = tiny_config(60);
  c.learning_rate = 1e-2f;
  c.patience = 2;
  c.schedule = "plateau";
  c.lr_patience = 0;
  const net::TrainReport r = net::run_train(c, d, d / "early.safetensors", false, kQuiet, kNoProgress);
  ASSERT_TRUE(r.schedule.stop) << r.epochs.size() << " epochs";
  ASSERT_LT(r.epochs.size(), 60u);
  const uint32_t best = r.schedule.best_epoch;
  ASSERT_GT(best, 0u);
  ASSERT_LT(best, r.epochs.back().epoch);  // the stop came after the best: the test can tell them apart
  for (const net::EpochReport& e : r.epochs) EXPECT_GE(e.val_loss, r.epochs[best - 1].val_loss);
  EXPECT_GE(r.schedule.reductions, 1u);
  std::printf("early stop after %zu epochs, best epoch %u, %u rate cuts\n", r.epochs.size(), best,
              r.schedule.reductions);
  const net::Network m = net::read_model(d / "early.safetensors");
  EXPECT_EQ(m.info.at("best_epoch"), std::to_string(best));
  EXPECT_EQ(m.info.at("epochs"), std::to_string(r.epochs.size()));
  EXPECT_EQ(m.info.at("stopped_early"), "1");
  // The same schedule stopped at the best epoch: the same weights.
  net::TrainConfig upto = c;
  upto.epochs = best;
  upto.patience = 0;  // the key differs, so no checkpoint is shared: a fresh run
  const fs::path other = d / "upto";
  fs::create_directories(other);
  net::run_train(upto, d, other / "b.safetensors", false, kQuiet, kNoProgress);
  const net::Network b = net::read_model(other / "b.safetensors");
  for (size_t l = 0; l < m.layers.size(); ++l) {
    EXPECT_LT(kernels::conv_relative_error(m.layers[l].weight, b.layers[l].weight), 1e-6) << "layer " << l;
  }
  fs::remove_all(d);
}

// A damaged checkpoint (its epoch written as a float too large for a count) is refused as
// input, naming the file and the field, before anything is converted.
TEST(Training, ADamagedCheckpointIsRefused) {
  const fs::path d = tiny_dataset("damaged", 96, 16);
  net::run_train(tiny_config(1), d, d / "m.safetensors", false, kQuiet, kNoProgress);
  const fs::path state = d / "m.safetensors.ckpt" / "state.json";
  ASSERT_TRUE(fs::exists(state));
  std::string text;
  {
    std::ifstream in(state);
    text.assign(std::istreambuf_iterator<char>(in), {});
  }
  const size_t at = text.find("\"epoch\":");
  ASSERT_NE(at, std::string::npos) << text;
  const size_t end = text.find_first_of(",}", at);
  text.replace(at, end - at, "\"epoch\":1e+105");
  std::ofstream(state) << text;
  std::string message;
  try {
    net::run_train(tiny_config(2), d, d / "m.safetensors", true, kQuiet, kNoProgress);
  } catch (const Error& e) {
    message = e.what();
    EXPECT_EQ(e.kind(), ErrorKind::kInput) << message;
  }
  EXPECT_NE(message.find("state.json"), std::string::npos) << message;
  EXPECT_NE(message.find("\"epoch\" is out of range"), std::string::npos) << message;
  fs::remove_all(d);
}

#endif

}  // namespace
}  // namespace kdsm
