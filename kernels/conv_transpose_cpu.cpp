// CPU backend of the forward pass (conv_transpose.h), the oracle the Vulkan shader is
// checked against. Per layer: C = X · W, one GEMM (Eigen, threaded) of the layer's inputs
// (batch·S² pixels × Cin, channels-last) by every tap's weights (Cin × k²·Cout), so row p
// of C holds input pixel p's contribution to each of its k² output pixels; then every output
// pixel gathers its taps' rows (ky, kx ascending), adds the bias and applies ReLU. The
// batch goes through in slices that keep C under 64 MiB.
#include <omp.h>

#include <Eigen/Core>
#include <algorithm>
#include <chrono>

#include "kernels/conv_transpose.h"

namespace kdsm::kernels {
namespace {

using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// One layer on `batch` examples: x channels-last, y channels-last or (last layer)
// channel-major.
void layer_forward(const ConvTransposeLayer& l, const float* x, size_t batch, float* y, bool channel_major,
                   std::vector<float>& col) {
  const size_t s = l.in_size, o = l.out_size(), k = l.kernel, cin = l.in_channels, cout = l.out_channels;
  const size_t n = k * k * cout;
  const size_t rows = batch * s * s;
  col.resize(rows * n);
  Eigen::Map<const RowMatrix> xm(x, Eigen::Index(rows), Eigen::Index(cin));
  Eigen::Map<const RowMatrix> wm(l.weights.data(), Eigen::Index(cin), Eigen::Index(n));
  Eigen::Map<RowMatrix> cm(col.data(), Eigen::Index(rows), Eigen::Index(n));
  cm.noalias() = xm * wm;
  const auto pad = int64_t(l.padding), stride = int64_t(l.stride);
#pragma omp parallel for schedule(static)
  for (int64_t row = 0; row < int64_t(batch * o); ++row) {
    const size_t b = size_t(row) / o, oy = size_t(row) % o;
    std::vector<float> acc(cout);
    for (size_t ox = 0; ox < o; ++ox) {
      std::copy(l.bias.begin(), l.bias.end(), acc.begin());
      for (size_t ky = 0; ky < k; ++ky) {
        const int64_t ty = int64_t(oy) + pad - int64_t(ky);
        if (ty < 0 || ty % stride != 0 || ty / stride >= int64_t(s)) continue;
        for (size_t kx = 0; kx < k; ++kx) {
          const int64_t tx = int64_t(ox) + pad - int64_t(kx);
          if (tx < 0 || tx % stride != 0 || tx / stride >= int64_t(s)) continue;
          const size_t pixel = (b * s + size_t(ty / stride)) * s + size_t(tx / stride);
          const float* c = &col[pixel * n + (ky * k + kx) * cout];
          for (size_t co = 0; co < cout; ++co) acc[co] += c[co];
        }
      }
      if (l.relu) {
        for (float& v : acc) v = std::max(v, 0.0f);
      }
      if (channel_major) {
        for (size_t co = 0; co < cout; ++co) y[((b * cout + co) * o + oy) * o + ox] = acc[co];
      } else {
        std::copy(acc.begin(), acc.end(), &y[((b * o + oy) * o + ox) * cout]);
      }
    }
  }
}

class ConvTransposeCpu final : public ConvTransposeKernel {
 public:
  std::string_view backend_name() const override { return "cpu"; }

 private:
  void do_set_network(const ConvTransposeNet&) override {}

  void do_run(std::span<const float> inputs, size_t batch, std::span<float> out) override {
    const auto t0 = std::chrono::steady_clock::now();
    // Examples per slice: the largest column buffer of a layer under 64 MiB (≥ 1 example).
    size_t col_per_example = 1;
    for (const ConvTransposeLayer& l : net_.layers) {
      col_per_example = std::max<size_t>(col_per_example, size_t(l.in_size) * l.in_size * l.kernel * l.kernel * l.out_channels);
    }
    const size_t slice = std::max<size_t>(1, (size_t(16) << 20) / col_per_example);
    std::vector<float> a, b, col;
    const size_t in_n = net_.input_size(), out_n = net_.output_size();
    for (size_t first = 0; first < batch; first += slice) {
      const size_t m = std::min(slice, batch - first);
      a.assign(inputs.begin() + std::ptrdiff_t(first * in_n), inputs.begin() + std::ptrdiff_t((first + m) * in_n));
      for (size_t i = 0; i < net_.layers.size(); ++i) {
        const ConvTransposeLayer& l = net_.layers[i];
        const bool last = i + 1 == net_.layers.size();
        float* y = last ? &out[first * out_n] : (b.resize(m * l.out_values()), b.data());
        layer_forward(l, a.data(), m, y, last, col);
        if (!last) std::swap(a, b);
      }
    }
    last_device_ms_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  }
};

}  // namespace

std::unique_ptr<ConvTransposeKernel> make_conv_transpose_cpu() { return std::make_unique<ConvTransposeCpu>(); }

}  // namespace kdsm::kernels
