#pragma once
// The model file: safetensors (https://huggingface.co/docs/safetensors), the ecosystem's
// weight format, readable in Python by `safetensors.numpy.load_file` or by hand (an
// 8-byte little-endian header length, a JSON header, the raw little-endian data).
//
// Tensors (float32, PyTorch names and layouts), for each layer i:
//   layers.i.conv.weight   Cin × Cout × 4 × 4      layers.i.conv.bias   Cout
//   layers.i.bn.weight, layers.i.bn.bias, layers.i.bn.running_mean, layers.i.bn.running_var
//                          Cout (hidden layers only)
//   norm.mean, norm.std    6: image channel c = output_c · std_c + mean_c
// Header __metadata__ (strings): "format" = "kdsm-net-1", "spec" = NetSpec::json() (the
// architecture), and Network::info (target, dataset, epochs, losses, …).
#include <filesystem>

#include "net/network.h"

namespace kdsm::net {

// Writes atomically. Throws kdsm::Error (kIo) naming the file.
void write_model(const std::filesystem::path& path, const Network& network);

// Reads and checks a model file: the header's size and JSON, the format, every tensor's
// dtype, shape (against the architecture in the header) and byte range (inside the file,
// not overlapping), finite values. Throws kdsm::Error (stage "model", kInput or kIo)
// naming the file and the first problem; reads no data before the header checks out.
Network read_model(const std::filesystem::path& path);

}  // namespace kdsm::net
