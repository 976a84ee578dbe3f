#version 450
// One transpose-convolution layer of the network's forward pass (kernels/conv_transpose.h,
// DESIGN.md §9): batch norm folded into the weights and bias, ReLU fused. Invocation i
// computes 4 output channels (group g) of kPixels output pixels of one row that are
// `stride` apart, (b, oy, ox0 + k·stride) for k < kPixels: they have the same taps, so each
// weight load serves kPixels pixels (lavapipe loads storage buffers lane by lane, and the
// weight loads dominated). For every pixel
//   acc = bias[g] + Σ over taps (ky, kx) with oy + padding − ky = iy·stride, 0 ≤ iy < S
//                   (and likewise for x) of Σ_ci x[b, iy, ix, ci] · w[ci, tap, g]
// then max(acc, 0) when relu ≠ 0. Consecutive invocations are the channel groups of one
// pixel set, so a subgroup reads the same inputs and contiguous weights.
// Mirrors kdsm::kernels::ConvTransposeParams (and kConvPixels in conv_transpose_vk.h).
//
// Activations are channels-last with the channels padded to whole vec4 groups (zeros), so
// an input is read 4 channels per load: Gin = ⌈Cin/4⌉, G = ⌈Cout/4⌉.
//
// binding 0  x     vec4 [B·S·S·Gin]        the layer's input, channels-last, padded
// binding 1  w     vec4 [4·Gin·k·k·G]      folded weights (ci, tap, g), zero-padded
// binding 2  bias  vec4 [G]                folded bias, zero-padded
// binding 3  y     float[B·Cout·O·O]       the network's output, channel-major (b, c, row,
//                                          col), when channel_major ≠ 0
// binding 4  y4    vec4 [B·O·O·G]          a hidden layer's output, channels-last, padded,
//                                          when channel_major = 0 (3 and 4 may alias)
//
// Dispatch: x covers invocation_count invocations from invocation_begin; the grid is
// B·O·slots·G invocations, slots = ⌈O / (kPixels·stride)⌉·stride per row (large grids
// take several dispatches).

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint kSubgroupSize = 8;  // unused here; set by the runtime

layout(std430, binding = 0) readonly buffer X { vec4 x[]; };
layout(std430, binding = 1) readonly buffer W { vec4 w[]; };
layout(std430, binding = 2) readonly buffer Bias { vec4 bias[]; };
layout(std430, binding = 3) writeonly buffer Y { float y[]; };
layout(std430, binding = 4) writeonly buffer Y4 { vec4 y4[]; };

layout(push_constant) uniform Params {
  uint in_groups;
  uint out_channels;
  uint in_size;
  uint out_size;
  uint kernel_size;
  uint stride;
  uint padding;
  uint relu;
  uint channel_groups;
  uint channel_major;
  uint invocation_begin;
  uint invocation_count;
} p;

const uint kPixels = 4;

void main() {
  if (gl_GlobalInvocationID.x >= p.invocation_count) return;
  const uint id = p.invocation_begin + gl_GlobalInvocationID.x;
  const uint g = id % p.channel_groups;
  const uint set = id / p.channel_groups;
  const uint slots = (p.out_size + kPixels * p.stride - 1) / (kPixels * p.stride) * p.stride;
  const uint q = set % slots;
  const uint oy = (set / slots) % p.out_size;
  const uint b = set / (slots * p.out_size);
  const uint ox0 = q / p.stride * (kPixels * p.stride) + q % p.stride;
  const uint taps = p.kernel_size * p.kernel_size;
  const int stride = int(p.stride);

  vec4 acc[kPixels];
  for (uint k = 0; k < kPixels; ++k) acc[k] = bias[g];
  for (uint ky = 0; ky < p.kernel_size; ++ky) {
    const int ty = int(oy) + int(p.padding) - int(ky);
    if (ty >= 0 && ty % stride == 0 && ty / stride < int(p.in_size)) {
      const uint iy = uint(ty / stride);
      for (uint kx = 0; kx < p.kernel_size; ++kx) {
        // Pixel k reads input column (ox0 + k·stride + padding − kx) / stride when that is a
        // whole number in range: the same divisibility for every k.
        const int tx0 = int(ox0) + int(p.padding) - int(kx);
        if ((tx0 + int(p.kernel_size) * stride) % stride == 0) {
          float use[kPixels];
          uint xi[kPixels];
          for (uint k = 0; k < kPixels; ++k) {
            const int tx = tx0 + int(k) * stride;
            const bool inside = tx >= 0 && tx / stride < int(p.in_size) && ox0 + k * p.stride < p.out_size;
            use[k] = inside ? 1.0 : 0.0;
            xi[k] = inside ? ((b * p.in_size + iy) * p.in_size + uint(tx / stride)) * p.in_groups : 0u;
          }
          const uint step = taps * p.channel_groups;  // from one input channel's weights to the next
          uint wi = (ky * p.kernel_size + kx) * p.channel_groups + g;
          for (uint c4 = 0; c4 < p.in_groups; ++c4) {
            const vec4 w0 = w[wi], w1 = w[wi + step], w2 = w[wi + 2 * step], w3 = w[wi + 3 * step];
            for (uint k = 0; k < kPixels; ++k) {
              const vec4 v = use[k] * x[xi[k] + c4];
              acc[k] += v.x * w0 + v.y * w1 + v.z * w2 + v.w * w3;
            }
            wi += 4 * step;
          }
        }
      }
    }
  }

  for (uint k = 0; k < kPixels; ++k) {
    const uint ox = ox0 + k * p.stride;
    if (ox < p.out_size) {
      const vec4 v = p.relu != 0 ? max(acc[k], vec4(0.0)) : acc[k];
      const uint pixel = (b * p.out_size + oy) * p.out_size + ox;
      if (p.channel_major != 0) {
        for (uint j = 0; j < 4; ++j) {
          const uint co = 4 * g + j;
          if (co < p.out_channels) y[((b * p.out_channels + co) * p.out_size + oy) * p.out_size + ox] = v[j];
        }
      } else {
        y4[pixel * p.channel_groups + g] = v;
      }
    }
  }
}
