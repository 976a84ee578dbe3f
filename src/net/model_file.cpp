// safetensors writer and checked reader for the network (model_file.h).
#include "net/model_file.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstring>
#include <fstream>
#include <set>

#include "base/error.h"
#include "io/atomic_file.h"
#include "io/json_number.h"
#include "io/json_write.h"

namespace kdsm::net {
namespace {

namespace fs = std::filesystem;
constexpr char kFormat[] = "kdsm-net-1";
constexpr uint64_t kMaxHeader = 100u << 20;  // safetensors' own limit

struct Tensor {
  std::string name;
  std::vector<size_t> shape;
};

// The tensors a spec's network holds, in file order, with their shapes: known before
// anything is allocated, so a header is checked against them first.
std::vector<Tensor> tensors_of(const NetSpec& spec) {
  std::vector<Tensor> out;
  for (size_t i = 0; i < spec.num_layers(); ++i) {
    const LayerShape l = spec.layer(i);
    const std::string p = "layers." + std::to_string(i) + ".";
    out.push_back({p + "conv.weight", {l.in_channels, l.out_channels, l.kernel, l.kernel}});
    out.push_back({p + "conv.bias", {l.out_channels}});
    if (l.batch_norm) {
      for (const char* b : {"bn.weight", "bn.bias", "bn.running_mean", "bn.running_var"}) {
        out.push_back({p + b, {l.out_channels}});
      }
    }
  }
  out.push_back({"norm.mean", {spec.out_channels}});
  out.push_back({"norm.std", {spec.out_channels}});
  return out;
}

// The network's arrays in the order of tensors_of(net.spec).
std::vector<std::vector<float>*> arrays_of(Network& net) {
  std::vector<std::vector<float>*> out;
  for (LayerWeights& l : net.layers) {
    out.push_back(&l.weight);
    out.push_back(&l.bias);
    if (l.has_batch_norm()) out.insert(out.end(), {&l.bn_weight, &l.bn_bias, &l.bn_mean, &l.bn_var});
  }
  out.push_back(&net.norm_mean);
  out.push_back(&net.norm_std);
  return out;
}

std::string dims(const std::vector<size_t>& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + "]";
}

}  // namespace

void write_model(const fs::path& path, const Network& network) {
  Network net = network;  // arrays_of() takes pointers into it
  const std::vector<Tensor> list = tensors_of(net.spec);
  const std::vector<std::vector<float>*> data = arrays_of(net);
  nlohmann::json header;
  nlohmann::json meta = nlohmann::json::object();
  meta["format"] = kFormat;
  meta["spec"] = net.spec.json();
  for (const auto& [k, v] : net.info) {
    if (k != "format" && k != "spec") meta[k] = v;
  }
  header["__metadata__"] = meta;
  uint64_t offset = 0;
  for (size_t i = 0; i < list.size(); ++i) {
    const Tensor& e = list[i];
    const uint64_t bytes = data[i]->size() * 4;
    header[e.name] = {{"dtype", "F32"}, {"shape", e.shape}, {"data_offsets", {offset, offset + bytes}}};
    offset += bytes;
  }
  std::string text = io::json_text(header);
  text.append((8 - text.size() % 8) % 8, ' ');  // the data 8-byte aligned, as safetensors pads
  io::write_atomically(path, [&](std::ostream& o) {
    const uint64_t n = text.size();
    uint8_t le[8];
    for (int i = 0; i < 8; ++i) le[i] = uint8_t(n >> (8 * i));
    o.write(reinterpret_cast<const char*>(le), 8);
    o.write(text.data(), std::streamsize(text.size()));
    for (const std::vector<float>* v : data) o.write(reinterpret_cast<const char*>(v->data()), std::streamsize(v->size() * 4));
  });
}

Network read_model(const fs::path& path) {
  const std::string where = path.string();
  auto fail = [&](const std::string& what) -> void { throw Error("model", ErrorKind::kInput, where + ": " + what); };
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("model", ErrorKind::kIo, where + ": cannot open (" + std::strerror(errno) + ")");
  std::error_code ec;
  const uint64_t file_size = fs::file_size(path, ec);
  if (ec) throw Error("model", ErrorKind::kIo, where + ": " + ec.message());
  uint8_t le[8] = {};
  if (file_size < 8 || !in.read(reinterpret_cast<char*>(le), 8)) fail("too short for a safetensors file");
  uint64_t n = 0;
  for (int i = 0; i < 8; ++i) n |= uint64_t(le[i]) << (8 * i);
  if (n < 2 || n > kMaxHeader || n > file_size - 8) {
    fail("header length " + std::to_string(n) + " does not fit the file (" + std::to_string(file_size) +
         " bytes): not a safetensors file, or truncated");
  }
  std::string text(n, '\0');
  if (!in.read(text.data(), std::streamsize(n))) fail("truncated header");
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    fail(std::string("the header is not JSON: ") + e.what());
  }
  if (!header.is_object() || !header.contains("__metadata__") || !header["__metadata__"].is_object()) {
    fail("no __metadata__ in the header: not a kdsm model");
  }
  const nlohmann::json& meta = header["__metadata__"];
  if (!meta.contains("format") || meta["format"] != kFormat) {
    fail("format " + (meta.contains("format") ? meta["format"].dump() : std::string("missing")) + ", expected \"" +
         kFormat + "\"");
  }
  if (!meta.contains("spec") || !meta["spec"].is_string()) fail("no architecture (\"spec\") in the metadata");
  const NetSpec spec = NetSpec::parse(meta["spec"].get<std::string>(), where);
  const uint64_t data_bytes = file_size - 8 - n;
  // Every tensor's shape and place are checked before the network is allocated: the
  // tensors then fit the file without overlapping, so the allocation is at most its size.
  const std::vector<Tensor> list = tensors_of(spec);
  std::set<std::string> expected;
  std::vector<std::pair<uint64_t, uint64_t>> ranges;
  for (const Tensor& e : list) {
    expected.insert(e.name);
    if (!header.contains(e.name)) fail("tensor " + e.name + " is missing (the architecture needs it)");
    const nlohmann::json& t = header[e.name];
    try {
      if (t.at("dtype") != "F32") fail(e.name + " has dtype " + t.at("dtype").dump() + ", expected F32");
      const std::optional<std::vector<uint64_t>> dims_read = io::json_unsigned_array(t.at("shape"), UINT32_MAX);
      if (!dims_read) fail(e.name + " has shape " + t.at("shape").dump() + ", not a list of sizes");
      const std::vector<size_t> shape(dims_read->begin(), dims_read->end());
      if (shape != e.shape) {
        fail(e.name + " has shape " + dims(shape) + ", the architecture in the header needs " + dims(e.shape));
      }
      const std::vector<uint64_t> off =
          io::json_unsigned_array(t.at("data_offsets"), UINT64_MAX).value_or(std::vector<uint64_t>{});
      size_t count = 1;
      for (size_t d : shape) count *= d;
      if (off.size() != 2 || off[0] > off[1] || off[1] > data_bytes || off[1] - off[0] != count * 4) {
        fail(e.name + ": data_offsets " + t.at("data_offsets").dump() + " do not hold " + std::to_string(count) +
             " floats inside the file's " + std::to_string(data_bytes) + " data bytes");
      }
      ranges.emplace_back(off[0], off[1]);
    } catch (const nlohmann::json::exception& ex) {
      fail(e.name + ": malformed entry: " + ex.what());
    }
  }
  for (const auto& [k, v] : header.items()) {
    if (k != "__metadata__" && !expected.count(k)) fail("unexpected tensor " + k + " for this architecture");
  }
  std::vector<std::pair<uint64_t, uint64_t>> sorted = ranges;
  std::sort(sorted.begin(), sorted.end());
  for (size_t i = 1; i < sorted.size(); ++i) {
    if (sorted[i].first < sorted[i - 1].second) fail("two tensors overlap in the data");
  }
  Network net = make_network(spec);
  for (const auto& [k, v] : meta.items()) {
    if (k != "format" && k != "spec" && v.is_string()) net.info[k] = v.get<std::string>();
  }
  const std::vector<std::vector<float>*> arrays = arrays_of(net);
  for (size_t i = 0; i < list.size(); ++i) {
    std::vector<float>& v = *arrays[i];
    in.seekg(std::streamoff(8 + n + ranges[i].first));
    if (!in.read(reinterpret_cast<char*>(v.data()), std::streamsize(v.size() * 4))) fail("truncated data in " + list[i].name);
    for (float x : v) {
      if (!std::isfinite(x)) fail(list[i].name + " holds a value that is not finite");
    }
  }
  for (float s : net.norm_std) {
    if (!(s > 0)) fail("norm.std holds a value that is not positive");
  }
  return net;
}

}  // namespace kdsm::net
