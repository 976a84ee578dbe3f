// The decoder network's shapes, initialisation and batch-norm folding (network.h).
#include "net/network.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <random>

#include "base/error.h"
#include "io/json_number.h"
#include "io/json_write.h"

namespace kdsm::net {
namespace {

[[noreturn]] void fail(const std::string& message) { throw Error("net", ErrorKind::kInput, message); }

// n with resolution = start·2^n, or 0 when it is not of that form.
uint32_t doublings(uint32_t resolution, uint32_t start) {
  uint32_t n = 0, r = start;
  while (r < resolution) {
    r *= 2;
    ++n;
  }
  return r == resolution ? n : 0;
}

}  // namespace

NetSpec NetSpec::preset(std::string_view name, uint32_t resolution) {
  const bool jin = name == "jin" || name == "jin-small";
  const uint32_t start = jin ? 8 : 4, n = doublings(resolution, start);
  uint32_t first = 0, floor = 0;
  if (name == "small" || name == "jin-small") {
    first = 128;
    floor = 8;
  } else if (name == "paper" || name == "jin") {
    first = 512;
    floor = 16;
  } else {
    throw Error("cli", ErrorKind::kUsage,
                "--preset " + std::string(name) + ": expected small, paper, jin-small or jin");
  }
  if (n == 0) {
    throw Error("cli", ErrorKind::kUsage,
                "image size " + std::to_string(resolution) + ": the " + std::string(name) + " network needs " +
                    std::to_string(start) + "·2^n pixels (" + std::to_string(2 * start) + ", " +
                    std::to_string(4 * start) + ", …, 128, 256)");
  }
  NetSpec spec;
  spec.resolution = resolution;
  spec.start = start;
  spec.final_kernel = jin ? 3 : 0;
  const uint32_t hidden = n + (jin ? 1 : 0);
  for (uint32_t i = 0, w = first; i < hidden; ++i, w = std::max(floor, w / 2)) spec.widths.push_back(w);
  return spec;
}

size_t NetSpec::num_layers() const { return widths.size() + 1; }

LayerShape NetSpec::layer(size_t i) const {
  LayerShape l;
  const bool last = i + 1 == num_layers();
  l.in_channels = i == 0 ? inputs : widths[i - 1];
  l.out_channels = last ? out_channels : widths[i];
  l.batch_norm = !last;
  if (i == 0) {
    l.kernel = start;  // 1×1 → S×S
  } else if (last && final_kernel != 0) {
    l.in_size = resolution;
    l.kernel = final_kernel;
    l.padding = (final_kernel - 1) / 2;
    return l;
  } else {
    l.in_size = start << (i - 1);
    l.stride = 2;
    l.padding = 1;
  }
  return l;
}

void NetSpec::validate() const {
  if (start != 4 && start != 8) fail("the first layer's size " + std::to_string(start) + " is not 4 or 8");
  if (final_kernel != 0 && (final_kernel % 2 == 0 || final_kernel > 7)) {
    fail("the final layer's kernel " + std::to_string(final_kernel) + " is not 0 or odd up to 7");
  }
  const uint32_t n = doublings(resolution, start);
  const size_t hidden = n + (final_kernel != 0 ? 1 : 0);
  if (inputs == 0 || out_channels == 0) fail("the network has no inputs or outputs");
  if (n == 0 || widths.size() != hidden) {
    fail("a " + std::to_string(resolution) + "² output needs " + std::to_string(hidden) + " hidden widths, the spec has " +
         std::to_string(widths.size()));
  }
  for (uint32_t w : widths) {
    if (w == 0 || w > 65536) fail("hidden width " + std::to_string(w) + " is out of range");
  }
  if (!(bn_eps > 0) || !std::isfinite(bn_eps)) fail("batch norm epsilon must be positive");
}

std::string NetSpec::json() const {
  nlohmann::json j;
  j["inputs"] = inputs;
  j["resolution"] = resolution;
  j["out_channels"] = out_channels;
  j["widths"] = widths;
  j["kernel"] = 4;
  if (start != 4) j["start"] = start;
  if (final_kernel != 0) j["final_kernel"] = final_kernel;
  j["bn_eps"] = bn_eps;
  return io::json_text(j);
}

NetSpec NetSpec::parse(const std::string& text, const std::string& where) {
  NetSpec spec;
  try {
    const nlohmann::json j = nlohmann::json::parse(text);
    constexpr uint64_t kMax = UINT32_MAX;
    auto count = [&](const char* name) {
      const std::optional<uint64_t> v = io::json_unsigned(j.at(name), kMax);
      if (!v) fail(where + ": the architecture's \"" + name + "\" is " + j.at(name).dump() + ", not a count");
      return uint32_t(*v);
    };
    spec.inputs = count("inputs");
    spec.resolution = count("resolution");
    spec.out_channels = count("out_channels");
    const std::optional<std::vector<uint64_t>> widths = io::json_unsigned_array(j.at("widths"), kMax);
    if (!widths) fail(where + ": the architecture's \"widths\" are " + j.at("widths").dump() + ", not counts");
    spec.widths.assign(widths->begin(), widths->end());
    const std::optional<float> eps = io::json_float(j.at("bn_eps"));
    if (!eps) fail(where + ": the architecture's \"bn_eps\" is " + j.at("bn_eps").dump() + ", not a float");
    spec.bn_eps = *eps;
    if (count("kernel") != 4) fail(where + ": kernel " + j.at("kernel").dump() + " (kdsm builds 4)");
    if (j.contains("start")) spec.start = count("start");
    if (j.contains("final_kernel")) spec.final_kernel = count("final_kernel");
  } catch (const nlohmann::json::exception& e) {
    fail(where + ": the architecture is not valid: " + e.what());
  }
  try {
    spec.validate();
  } catch (const Error& e) {
    fail(where + ": " + e.message());
  }
  return spec;
}

Network make_network(const NetSpec& spec) {
  spec.validate();
  Network net;
  net.spec = spec;
  for (size_t i = 0; i < spec.num_layers(); ++i) {
    LayerWeights l;
    static_cast<LayerShape&>(l) = spec.layer(i);
    l.weight.assign(size_t(l.in_channels) * l.out_channels * l.kernel * l.kernel, 0.0f);
    l.bias.assign(l.out_channels, 0.0f);
    if (l.batch_norm) {
      l.bn_weight.assign(l.out_channels, 1.0f);
      l.bn_bias.assign(l.out_channels, 0.0f);
      l.bn_mean.assign(l.out_channels, 0.0f);
      l.bn_var.assign(l.out_channels, 1.0f);
    }
    net.layers.push_back(std::move(l));
  }
  net.norm_mean.assign(spec.out_channels, 0.0f);
  net.norm_std.assign(spec.out_channels, 1.0f);
  return net;
}

Network random_network(const NetSpec& spec, uint64_t seed) {
  Network net = make_network(spec);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> unit(-1.0f, 1.0f), near_one(0.5f, 1.5f);
  for (LayerWeights& l : net.layers) {
    const float scale = 1.0f / std::sqrt(float(l.in_channels) * float(l.kernel * l.kernel));
    for (float& w : l.weight) w = scale * unit(rng);
    for (float& b : l.bias) b = scale * unit(rng);
    for (float& g : l.bn_weight) g = near_one(rng);
    for (float& b : l.bn_bias) b = 0.1f * unit(rng);
    for (float& m : l.bn_mean) m = 0.1f * unit(rng);
    for (float& v : l.bn_var) v = near_one(rng);
  }
  for (float& m : net.norm_mean) m = 0.01f * unit(rng);
  for (float& s : net.norm_std) s = 0.02f * near_one(rng);
  return net;
}

size_t num_parameters(const Network& network) {
  size_t n = 0;
  for (const LayerWeights& l : network.layers) n += l.weight.size() + l.bias.size() + l.bn_weight.size() + l.bn_bias.size();
  return n;
}

kernels::ConvTransposeNet fold_network(const Network& network) {
  kernels::ConvTransposeNet out;
  for (size_t i = 0; i < network.layers.size(); ++i) {
    const LayerWeights& l = network.layers[i];
    const bool last = i + 1 == network.layers.size();
    kernels::ConvTransposeLayer c;
    c.in_channels = l.in_channels;
    c.out_channels = l.out_channels;
    c.in_size = l.in_size;
    c.kernel = l.kernel;
    c.stride = l.stride;
    c.padding = l.padding;
    c.relu = !last;
    // y = s·(conv + b) + t per output channel: s = γ/√(σ² + ε), t = β − s·μ for batch norm;
    // s = std, t = mean for the output normalisation.
    std::vector<double> s(l.out_channels, 1.0), t(l.out_channels, 0.0);
    for (uint32_t co = 0; co < l.out_channels; ++co) {
      if (l.has_batch_norm()) {
        s[co] = double(l.bn_weight[co]) / std::sqrt(double(l.bn_var[co]) + double(network.spec.bn_eps));
        t[co] = double(l.bn_bias[co]) - s[co] * double(l.bn_mean[co]);
      } else if (last) {
        s[co] = network.norm_std[co];
        t[co] = network.norm_mean[co];
      }
    }
    const uint32_t taps = l.kernel * l.kernel;
    c.weights.resize(l.weight.size());
    for (uint32_t ci = 0; ci < l.in_channels; ++ci) {
      for (uint32_t co = 0; co < l.out_channels; ++co) {
        for (uint32_t tap = 0; tap < taps; ++tap) {
          c.weights[(size_t(ci) * taps + tap) * l.out_channels + co] =
              float(s[co] * double(l.weight[(size_t(ci) * l.out_channels + co) * taps + tap]));
        }
      }
    }
    c.bias.resize(l.out_channels);
    for (uint32_t co = 0; co < l.out_channels; ++co) c.bias[co] = float(s[co] * double(l.bias[co]) + t[co]);
    out.layers.push_back(std::move(c));
  }
  return out;
}

}  // namespace kdsm::net
