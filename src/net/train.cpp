// libtorch training and forward pass (train.h). torch/torch.h stays in this file.
#include "net/train.h"

#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <atomic>
#include <cmath>
#include <chrono>
#include <csignal>
#include <fstream>
#include <random>
#include <thread>

#include "base/error.h"
#include "io/atomic_file.h"
#include "io/json_number.h"
#include "io/json_write.h"
#include "io/mesh_io.h"
#include "io/plot.h"
#include "net/model_file.h"
#include "net/training_data.h"

namespace kdsm::net {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

std::atomic<bool> g_stop{false};
void on_sigint(int) { g_stop = true; }

[[noreturn]] void fail(ErrorKind kind, const std::string& what) { throw Error("train", kind, what); }

// The decoder as a torch module: conv0 … convN, bn0 … bnN−1 (network.h's layers).
struct DecoderImpl : torch::nn::Module {
  explicit DecoderImpl(const NetSpec& spec) {
    const Network shape = make_network(spec);
    for (size_t i = 0; i < shape.layers.size(); ++i) {
      const LayerWeights& l = shape.layers[i];
      conv.push_back(register_module(
          "conv" + std::to_string(i),
          torch::nn::ConvTranspose2d(torch::nn::ConvTranspose2dOptions(l.in_channels, l.out_channels, l.kernel)
                                         .stride(l.stride)
                                         .padding(l.padding))));
      if (l.has_batch_norm()) {
        bn.push_back(register_module("bn" + std::to_string(i),
                                     torch::nn::BatchNorm2d(torch::nn::BatchNorm2dOptions(l.out_channels).eps(spec.bn_eps))));
      }
    }
  }
  torch::Tensor forward(torch::Tensor x) {
    x = x.view({x.size(0), x.size(1), 1, 1});
    for (size_t i = 0; i < conv.size(); ++i) {
      x = conv[i](x);
      if (i < bn.size()) x = torch::relu(bn[i](x));
    }
    return x;
  }
  std::vector<torch::nn::ConvTranspose2d> conv;
  std::vector<torch::nn::BatchNorm2d> bn;
};
TORCH_MODULE(Decoder);

torch::Tensor tensor_of(const std::vector<float>& v) {
  return torch::from_blob(const_cast<float*>(v.data()), {int64_t(v.size())}, torch::kFloat32).clone();
}

std::vector<float> vector_of(const torch::Tensor& t) {
  const torch::Tensor c = t.detach().contiguous().to(torch::kFloat32).view({-1});
  return std::vector<float>(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
}

void to_torch(const Network& net, Decoder& model) {
  torch::NoGradGuard no_grad;
  for (size_t i = 0; i < net.layers.size(); ++i) {
    const LayerWeights& l = net.layers[i];
    model->conv[i]->weight.copy_(tensor_of(l.weight).view_as(model->conv[i]->weight));
    model->conv[i]->bias.copy_(tensor_of(l.bias));
    if (l.has_batch_norm()) {
      model->bn[i]->weight.copy_(tensor_of(l.bn_weight));
      model->bn[i]->bias.copy_(tensor_of(l.bn_bias));
      model->bn[i]->running_mean.copy_(tensor_of(l.bn_mean));
      model->bn[i]->running_var.copy_(tensor_of(l.bn_var));
    }
  }
}

void from_torch(Decoder& model, Network& net) {
  for (size_t i = 0; i < net.layers.size(); ++i) {
    LayerWeights& l = net.layers[i];
    l.weight = vector_of(model->conv[i]->weight);
    l.bias = vector_of(model->conv[i]->bias);
    if (l.has_batch_norm()) {
      l.bn_weight = vector_of(model->bn[i]->weight);
      l.bn_bias = vector_of(model->bn[i]->bias);
      l.bn_mean = vector_of(model->bn[i]->running_mean);
      l.bn_var = vector_of(model->bn[i]->running_var);
    }
  }
}

// Per-channel mean and standard deviation of the covered pixels of the training rows.
void normalisation(const TrainingData& data, const std::vector<size_t>& rows, std::vector<float>& mean,
                   std::vector<float>& stdev) {
  const size_t r2 = size_t(data.resolution()) * data.resolution();
  std::vector<double> sum(6, 0.0), sq(6, 0.0), n(6, 0.0);
  std::vector<float> images;
  for (size_t first = 0; first < rows.size(); first += 64) {
    const size_t m = std::min<size_t>(64, rows.size() - first);
    data.read(std::span(rows).subspan(first, m), nullptr, &images);
    for (size_t k = 0; k < m; ++k) {
      for (size_t c = 0; c < 6; ++c) {
        const float* img = &images[(k * 6 + c) * r2];
        const float* mask = &data.mask()[(c / 3) * r2];
        for (size_t p = 0; p < r2; ++p) {
          if (mask[p] > 0.5f) {
            sum[c] += img[p];
            sq[c] += double(img[p]) * img[p];
            n[c] += 1;
          }
        }
      }
    }
  }
  mean.assign(6, 0.0f);
  stdev.assign(6, 1.0f);
  for (size_t c = 0; c < 6; ++c) {
    if (n[c] == 0) continue;
    const double m = sum[c] / n[c];
    mean[c] = float(m);
    stdev[c] = float(std::max(1e-6, std::sqrt(std::max(0.0, sq[c] / n[c] - m * m))));
  }
}

std::string key_of(const TrainConfig& c, const TrainingData& data) {
  std::string key = "preset=" + c.preset + " target=" + c.target + " batch=" + std::to_string(c.batch) +
                    " lr=" + std::to_string(c.learning_rate) + " seed=" + std::to_string(c.seed) +
                    " max_train=" + std::to_string(c.max_train) + " rows=" + std::to_string(data.rows()) +
                    " resolution=" + std::to_string(data.resolution());
  // Only when set, so that a checkpoint of a run without them still resumes.
  if (c.patience > 0) key += " patience=" + std::to_string(c.patience);
  if (c.schedule != "constant") {
    key += " schedule=" + c.schedule + " lr_patience=" + std::to_string(c.lr_patience) +
           " lr_factor=" + std::to_string(c.lr_factor) + " min_lr=" + std::to_string(c.min_lr);
  }
  return key;
}

void set_learning_rate(torch::optim::Adam& optim, float rate) {
  for (torch::optim::OptimizerParamGroup& g : optim.param_groups()) {
    static_cast<torch::optim::AdamOptions&>(g.options()).lr(rate);
  }
}

struct Checkpoint {
  std::string key;
  uint32_t epoch = 0;        // epochs finished
  size_t next_batch = 0;     // of epoch + 1, when interrupted inside it
  double partial_loss = 0;   // sum of that epoch's batch losses so far
  std::vector<float> mean, stdev;
  std::vector<EpochReport> history;
};

nlohmann::json to_json(const Checkpoint& c) {
  nlohmann::json j;
  j["key"] = c.key;
  j["epoch"] = c.epoch;
  j["next_batch"] = c.next_batch;
  j["partial_loss"] = c.partial_loss;
  j["norm_mean"] = c.mean;
  j["norm_std"] = c.stdev;
  j["history"] = nlohmann::json::array();
  for (const EpochReport& e : c.history) {
    j["history"].push_back({{"epoch", e.epoch}, {"train_loss", e.train_loss}, {"val_loss", e.val_loss},
                            {"val_rms_cm", e.val_rms_cm}, {"seconds", e.seconds}});
  }
  return j;
}

// The checkpoint's state.json back (where: its path, for messages). Numbers are checked
// before they are converted (io/json_number.h): a damaged file is an input error.
Checkpoint checkpoint_of(const nlohmann::json& j, const std::string& where) {
  auto bad = [&](const char* name) { fail(ErrorKind::kInput, where + ": \"" + std::string(name) + "\" is out of range"); };
  auto count = [&](const nlohmann::json& o, const char* name, uint64_t max) {
    const std::optional<uint64_t> v = io::json_unsigned(o.at(name), max);
    if (!v) bad(name);
    return *v;
  };
  auto number = [&](const nlohmann::json& o, const char* name) {
    const nlohmann::json& x = o.at(name);
    if (!x.is_number() || !std::isfinite(x.get<double>())) bad(name);  // a number's get<double>() is defined
    return x.get<double>();
  };
  auto floats = [&](const char* name) {
    std::vector<float> out;
    if (!j.at(name).is_array()) bad(name);
    for (const nlohmann::json& x : j.at(name)) {
      const std::optional<float> v = io::json_float(x);
      if (!v) bad(name);
      out.push_back(*v);
    }
    return out;
  };
  Checkpoint c;
  c.key = j.at("key").get<std::string>();
  c.epoch = uint32_t(count(j, "epoch", UINT32_MAX));
  c.next_batch = size_t(count(j, "next_batch", SIZE_MAX));
  c.partial_loss = number(j, "partial_loss");
  c.mean = floats("norm_mean");
  c.stdev = floats("norm_std");
  for (const nlohmann::json& e : j.at("history")) {
    c.history.push_back({uint32_t(count(e, "epoch", UINT32_MAX)), number(e, "train_loss"), number(e, "val_loss"),
                         number(e, "val_rms_cm"), number(e, "seconds")});
  }
  return c;
}

// The checkpoint directory holds model.pt, optim.pt and state.json; a new one is written
// beside it and swapped in by renames, so a kill leaves the old one or the new one whole.
void save_checkpoint(const fs::path& dir, Decoder& model, torch::optim::Adam& optim, const Checkpoint& c) {
  const fs::path tmp = dir.string() + ".new", old = dir.string() + ".old";
  std::error_code ec;
  fs::remove_all(tmp, ec);
  fs::create_directories(tmp, ec);
  if (ec) fail(ErrorKind::kIo, "cannot create " + tmp.string() + ": " + ec.message());
  try {
    torch::save(model, (tmp / "model.pt").string());
    torch::save(optim, (tmp / "optim.pt").string());
  } catch (const c10::Error& e) {
    fail(ErrorKind::kIo, "cannot write the checkpoint " + tmp.string() + ": " + e.what_without_backtrace());
  }
  io::write_atomically(tmp / "state.json", [&](std::ostream& o) { o << io::json_text(to_json(c), 1) << "\n"; });
  fs::remove_all(old, ec);
  if (fs::exists(dir)) fs::rename(dir, old);
  fs::rename(tmp, dir);
  fs::remove_all(old, ec);
}

torch::Tensor batch_tensor(std::vector<float>& v, std::vector<int64_t> shape) {
  return torch::from_blob(v.data(), shape, torch::kFloat32);
}

// Loss over covered pixels: Σ mask·(pred − y)² / (Σ mask · batch).
torch::Tensor masked_loss(const torch::Tensor& pred, const torch::Tensor& y, const torch::Tensor& mask6, double covered) {
  return ((pred - y).pow(2) * mask6).sum() / (covered * double(pred.size(0)));
}

void plot_losses(const fs::path& path, const std::vector<EpochReport>& history, const std::string& title) {
  io::PlotSeries train{"train", {}, {}, {31, 119, 180}}, val{"validation", {}, {}, {214, 39, 40}};
  for (const EpochReport& e : history) {
    train.x.push_back(e.epoch);
    train.y.push_back(e.train_loss);
    val.x.push_back(e.epoch);
    val.y.push_back(e.val_loss);
  }
  io::PlotOptions o;
  o.title = title;
  o.x_label = "epoch";
  o.y_label = "loss (normalised, log)";
  o.log_y = true;
  io::write_line_plot(path, {train, val}, o);
}

}  // namespace

int torch_threads(int threads) {
  const int n = threads > 0 ? threads : int(std::max(1u, std::thread::hardware_concurrency()));
  if (torch::get_num_threads() != n) torch::set_num_threads(n);
  return n;
}

struct TorchForward::Impl {
  explicit Impl(const Network& n) : model(n.spec) {
    to_torch(n, model);
    model->eval();
    mean = tensor_of(n.norm_mean).view({1, -1, 1, 1});
    stdev = tensor_of(n.norm_std).view({1, -1, 1, 1});
    inputs = int64_t(n.spec.inputs);
  }
  Decoder model;
  torch::Tensor mean, stdev;
  int64_t inputs = 90;
};

TorchForward::TorchForward(const Network& network, int threads) {
  torch_threads(threads);
  impl_ = std::make_unique<Impl>(network);
}

TorchForward::~TorchForward() = default;

std::vector<float> TorchForward::run(std::span<const float> inputs, size_t batch) {
  torch::NoGradGuard no_grad;
  std::vector<float> x(inputs.begin(), inputs.end());
  const torch::Tensor out = impl_->model->forward(batch_tensor(x, {int64_t(batch), impl_->inputs}));
  return vector_of(out * impl_->stdev + impl_->mean);
}

std::vector<float> torch_forward(const Network& network, std::span<const float> inputs, size_t batch, int threads) {
  return TorchForward(network, threads).run(inputs, batch);
}

double time_train_steps(const NetSpec& spec, uint32_t batch, int steps, int threads) {
  torch_threads(threads);
  torch::manual_seed(1);
  Decoder model(spec);
  torch::optim::Adam optim(model->parameters(), torch::optim::AdamOptions(1e-3));
  const int64_t R = spec.resolution;
  const torch::Tensor x = torch::rand({int64_t(batch), int64_t(spec.inputs)}) * 2 - 1;
  const torch::Tensor y = torch::randn({int64_t(batch), int64_t(spec.out_channels), R, R});
  const torch::Tensor mask = (torch::rand({1, int64_t(spec.out_channels), R, R}) > 0.5).to(torch::kFloat32);
  const double covered = mask.sum().item<double>();
  Clock::time_point t0;
  for (int s = 0; s <= steps; ++s) {
    if (s == 1) t0 = Clock::now();
    optim.zero_grad();
    const torch::Tensor loss = masked_loss(model->forward(x), y, mask, covered);
    loss.backward();
    optim.step();
  }
  return std::chrono::duration<double>(Clock::now() - t0).count() / std::max(1, steps);
}

TrainSchedule replay_schedule(const TrainConfig& c, const std::vector<EpochReport>& history) {
  TrainSchedule s;
  s.learning_rate = c.learning_rate;
  double plateau_best = INFINITY;  // the last value that counted as an improvement
  uint32_t bad = 0, improved = 0;  // epochs since; the epoch of that improvement
  for (const EpochReport& e : history) {
    if (std::isfinite(e.val_loss) && (s.best_epoch == 0 || e.val_loss < s.best_val)) {
      s.best_epoch = e.epoch;
      s.best_val = e.val_loss;
    }
    if (e.val_loss < plateau_best * (1.0 - 1e-4)) {
      plateau_best = e.val_loss;
      improved = e.epoch;
      bad = 0;
    } else {
      ++bad;
    }
    if (c.schedule == "plateau" && bad > c.lr_patience) {
      const float cut = std::max(c.min_lr, s.learning_rate * c.lr_factor);
      if (cut < s.learning_rate) {
        s.learning_rate = cut;
        ++s.reductions;
      }
      bad = 0;
    }
  }
  s.stop = c.patience > 0 && !history.empty() && history.back().epoch - improved >= c.patience;
  return s;
}

TrainReport run_train(const TrainConfig& config, const fs::path& data_dir, const fs::path& model_path, bool resume,
                      const std::function<void(const std::string&)>& say,
                      const std::function<void(size_t, size_t)>& progress) {
  if (config.epochs == 0 || config.batch < 2) fail(ErrorKind::kUsage, "--epochs must be ≥ 1 and --batch ≥ 2");
  if (!(config.learning_rate > 0)) fail(ErrorKind::kUsage, "--lr must be positive");
  if (config.schedule != "constant" && config.schedule != "plateau") {
    fail(ErrorKind::kUsage, "--lr-schedule " + config.schedule + ": expected constant or plateau");
  }
  if (!(config.lr_factor > 0 && config.lr_factor < 1)) fail(ErrorKind::kUsage, "--lr-factor must lie in (0, 1)");
  if (!(config.min_lr >= 0)) fail(ErrorKind::kUsage, "--min-lr must be ≥ 0");
  const TrainingData data(data_dir, config.target);
  std::vector<size_t> train_rows = data.train();
  if (config.max_train > 0 && train_rows.size() > config.max_train) train_rows.resize(config.max_train);
  if (train_rows.size() < config.batch) {
    fail(ErrorKind::kInput, data_dir.string() + ": " + std::to_string(train_rows.size()) +
                                " training rows, fewer than one batch of " + std::to_string(config.batch));
  }
  if (data.val().empty()) fail(ErrorKind::kInput, data_dir.string() + ": the split has no validation rows");
  torch_threads(config.threads);
  const NetSpec spec = NetSpec::preset(config.preset, data.resolution());
  // The cloth the images belong to, so inference can refuse another one.
  size_t cloth_vertices = 0;
  if (fs::exists(data_dir / "cloth.ply")) cloth_vertices = io::read_mesh(data_dir / "cloth.ply").vertices.size() / 3;
  const fs::path ckpt = model_path.string() + ".ckpt";
  const fs::path curve = model_path.string() + ".loss.png";

  torch::manual_seed(config.seed);
  Decoder model(spec);
  torch::optim::Adam optim(model->parameters(), torch::optim::AdamOptions(config.learning_rate));
  Checkpoint state;
  state.key = key_of(config, data);
  if (resume && fs::exists(ckpt / "state.json")) {
    std::ifstream in(ckpt / "state.json");
    try {
      Checkpoint saved = checkpoint_of(nlohmann::json::parse(in), (ckpt / "state.json").string());
      if (saved.key != state.key) {
        fail(ErrorKind::kUsage, ckpt.string() + " was trained with " + saved.key + "; this run asks " + state.key);
      }
      state = saved;
      torch::load(model, (ckpt / "model.pt").string());
      torch::load(optim, (ckpt / "optim.pt").string());
    } catch (const nlohmann::json::exception& e) {
      fail(ErrorKind::kInput, (ckpt / "state.json").string() + ": " + e.what());
    } catch (const c10::Error& e) {
      fail(ErrorKind::kInput, ckpt.string() + ": cannot load: " + e.what_without_backtrace());
    }
    say("resuming after epoch " + std::to_string(state.epoch) +
        (state.next_batch ? " and batch " + std::to_string(state.next_batch) : std::string()));
  } else {
    if (resume) say("no checkpoint at " + ckpt.string() + ": starting afresh");
    normalisation(data, train_rows, state.mean, state.stdev);
  }

  Network net = make_network(spec);
  net.norm_mean = state.mean;
  net.norm_std = state.stdev;
  // The rate, the best epoch and the early stop, replayed from the history (a resumed run
  // continues where it stood). MODEL holds the best epoch's weights: kept here in memory,
  // read back from MODEL on a resume.
  TrainSchedule sched = replay_schedule(config, state.history);
  set_learning_rate(optim, sched.learning_rate);
  Network best = net;
  if (sched.best_epoch > 0 && fs::exists(model_path)) {
    best = read_model(model_path);
    best.norm_mean = state.mean;
    best.norm_std = state.stdev;
  }
  TrainReport report;
  report.parameters = num_parameters(net);
  say(std::to_string(train_rows.size()) + " training rows, " + std::to_string(data.val().size()) + " validation, " +
      config.preset + " network (" + std::to_string(report.parameters) + " parameters, " +
      std::to_string(data.resolution()) + "² images), target " + config.target + ", " +
      std::to_string(torch::get_num_threads()) + " threads");

  const int64_t R = data.resolution();
  std::vector<float> mask6(size_t(6 * R * R));
  for (int64_t c = 0; c < 6; ++c) std::copy_n(&data.mask()[size_t((c / 3) * R * R)], R * R, &mask6[size_t(c * R * R)]);
  const torch::Tensor mask = batch_tensor(mask6, {1, 6, R, R});
  const double covered = mask.sum().item<double>();
  const torch::Tensor mean = tensor_of(state.mean).view({1, 6, 1, 1}), stdev = tensor_of(state.stdev).view({1, 6, 1, 1});

  const size_t batches = train_rows.size() / config.batch;  // the remainder is left out of each epoch
  auto old_handler = std::signal(SIGINT, on_sigint);
  g_stop = false;
  std::vector<float> x, y;
  for (uint32_t epoch = state.epoch + 1; epoch <= config.epochs && !report.interrupted && !sched.stop; ++epoch) {
    const auto t0 = Clock::now();
    std::vector<size_t> order = train_rows;
    std::mt19937_64 rng(config.seed * 1000003ULL + epoch);
    for (size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[size_t(rng() % i)]);
    model->train();
    double loss_sum = state.next_batch ? state.partial_loss : 0.0;
    for (size_t b = state.next_batch; b < batches; ++b) {
      data.read(std::span(order).subspan(b * config.batch, config.batch), &x, &y);
      const int64_t B = config.batch;
      const torch::Tensor xt = batch_tensor(x, {B, 90});
      const torch::Tensor yt = (batch_tensor(y, {B, 6, R, R}) - mean) / stdev;
      optim.zero_grad();
      const torch::Tensor loss = masked_loss(model->forward(xt), yt, mask, covered);
      loss.backward();
      optim.step();
      loss_sum += loss.item<double>();
      progress((epoch - 1) * batches + b + 1, config.epochs * batches);
      if (g_stop && b + 1 < batches) {
        state.next_batch = b + 1;
        state.partial_loss = loss_sum;
        state.epoch = epoch - 1;
        save_checkpoint(ckpt, model, optim, state);
        report.interrupted = true;
        break;
      }
    }
    if (report.interrupted) break;
    state.next_batch = 0;
    state.partial_loss = 0;

    // Validation, eval mode.
    model->eval();
    double val_sum = 0, val_cm2 = 0;
    {
      torch::NoGradGuard no_grad;
      const std::vector<size_t>& val = data.val();
      for (size_t first = 0; first < val.size(); first += config.batch) {
        const size_t m = std::min<size_t>(config.batch, val.size() - first);
        data.read(std::span(val).subspan(first, m), &x, &y);
        const torch::Tensor yt = (batch_tensor(y, {int64_t(m), 6, R, R}) - mean) / stdev;
        const torch::Tensor pred = model->forward(batch_tensor(x, {int64_t(m), 90}));
        val_sum += ((pred - yt).pow(2) * mask).sum().item<double>();
        val_cm2 += (((pred - yt) * stdev * 100.0).pow(2) * mask).sum().item<double>();
      }
      val_sum /= covered * double(val.size());
      val_cm2 /= covered * double(val.size());
    }
    EpochReport e{epoch, loss_sum / double(batches), val_sum, std::sqrt(val_cm2),
                  std::chrono::duration<double>(Clock::now() - t0).count()};
    state.history.push_back(e);
    state.epoch = epoch;
    const float rate = sched.learning_rate;  // this epoch's
    sched = replay_schedule(config, state.history);
    set_learning_rate(optim, sched.learning_rate);
    save_checkpoint(ckpt, model, optim, state);
    if (sched.best_epoch == epoch) {
      from_torch(model, net);
      best = net;
    }
    const EpochReport& kept = state.history[sched.best_epoch > 0 ? sched.best_epoch - 1 : epoch - 1];
    best.info = {{"target", config.target},
                {"dataset", fs::absolute(data_dir).lexically_normal().string()},
                {"preset", config.preset},
                {"epochs", std::to_string(epoch)},
                {"batch", std::to_string(config.batch)},
                {"learning_rate", std::to_string(config.learning_rate)},
                {"seed", std::to_string(config.seed)},
                {"train_rows", std::to_string(train_rows.size())},
                {"val_loss", std::to_string(kept.val_loss)},
                {"val_rms_cm", std::to_string(kept.val_rms_cm)},
                {"best_epoch", std::to_string(kept.epoch)},
                {"final_learning_rate", std::to_string(sched.learning_rate)}};
    if (config.patience > 0) best.info["patience"] = std::to_string(config.patience);
    if (config.schedule != "constant") best.info["schedule"] = config.schedule;
    if (sched.stop) best.info["stopped_early"] = "1";
    if (cloth_vertices > 0) best.info["cloth_vertices"] = std::to_string(cloth_vertices);
    write_model(model_path, best);
    plot_losses(curve, state.history, "kdsm train: " + config.target + ", " + config.preset);
    char line[240];
    std::snprintf(line, sizeof line, "epoch %u/%u: train loss %.5f, validation loss %.5f (RMS %.3f cm), lr %.3g, %.1f s%s",
                  epoch, config.epochs, e.train_loss, e.val_loss, e.val_rms_cm, double(rate), e.seconds,
                  sched.best_epoch == epoch ? " (best)" : "");
    say(line);
    if (sched.stop) {
      std::snprintf(line, sizeof line,
                    "early stop: no improvement for %u epochs; MODEL holds epoch %u (validation loss %.5f, RMS %.3f cm)",
                    config.patience, kept.epoch, kept.val_loss, kept.val_rms_cm);
      say(line);
    }
    if (g_stop) report.interrupted = epoch < config.epochs;
  }
  std::signal(SIGINT, old_handler);
  report.epochs = state.history;
  report.schedule = sched;
  return report;
}

}  // namespace kdsm::net
