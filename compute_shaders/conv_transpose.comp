#version 450
// One transpose-convolution layer of the network's forward pass (kernels/conv_transpose.h,
// DESIGN.md §9): batch norm folded into the weights and bias, ReLU fused. Invocation i
// computes 4 output channels (group g) of one output pixel (b, oy, ox):
//   acc = bias[g] + Σ over taps (ky, kx) with oy + padding − ky = iy·stride, 0 ≤ iy < S
//                   (and likewise for x) of Σ_ci x[b, iy, ix, ci] · w[ci, tap, g]
// then max(acc, 0) when relu ≠ 0. Consecutive invocations are the channel groups of one
// pixel, so a subgroup reads one input value and contiguous weights.
// Mirrors kdsm::kernels::ConvParams.
//
// binding 0  x     float[B·S·S·Cin]        the layer's input, channels-last
// binding 1  w     vec4 [Cin·k·k·G]        folded weights, G = ⌈Cout/4⌉ groups, zero-padded
// binding 2  bias  vec4 [G]                folded bias, zero-padded
// binding 3  y     float[B·O·O·Cout]       channels-last, or channel-major (b, c, row, col)
//                                          when channel_major ≠ 0 (the network's output)
//
// Dispatch: x covers invocation_count invocations from invocation_begin (the grid is
// B·O·O·G invocations; large grids take several dispatches).

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint kSubgroupSize = 8;  // unused here; set by the runtime

layout(std430, binding = 0) readonly buffer X { float x[]; };
layout(std430, binding = 1) readonly buffer W { vec4 w[]; };
layout(std430, binding = 2) readonly buffer Bias { vec4 bias[]; };
layout(std430, binding = 3) writeonly buffer Y { float y[]; };

layout(push_constant) uniform Params {
  uint in_channels;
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

void main() {
  if (gl_GlobalInvocationID.x >= p.invocation_count) return;
  const uint id = p.invocation_begin + gl_GlobalInvocationID.x;
  const uint g = id % p.channel_groups;
  const uint pixel = id / p.channel_groups;
  const uint ox = pixel % p.out_size;
  const uint oy = (pixel / p.out_size) % p.out_size;
  const uint b = pixel / (p.out_size * p.out_size);
  const uint taps = p.kernel_size * p.kernel_size;
  const int stride = int(p.stride);

  vec4 acc = bias[g];
  for (uint ky = 0; ky < p.kernel_size; ++ky) {
    const int ty = int(oy) + int(p.padding) - int(ky);
    if (ty >= 0 && ty % stride == 0 && ty / stride < int(p.in_size)) {
      const uint iy = uint(ty / stride);
      for (uint kx = 0; kx < p.kernel_size; ++kx) {
        const int tx = int(ox) + int(p.padding) - int(kx);
        if (tx >= 0 && tx % stride == 0 && tx / stride < int(p.in_size)) {
          const uint ix = uint(tx / stride);
          const uint xi = ((b * p.in_size + iy) * p.in_size + ix) * p.in_channels;
          uint wi = (ky * p.kernel_size + kx) * p.channel_groups + g;
          for (uint ci = 0; ci < p.in_channels; ++ci) {
            acc += x[xi + ci] * w[wi];
            wi += taps * p.channel_groups;
          }
        }
      }
    }
  }
  if (p.relu != 0) acc = max(acc, vec4(0.0));

  for (uint j = 0; j < 4; ++j) {
    const uint co = 4 * g + j;
    if (co < p.out_channels) {
      if (p.channel_major != 0) {
        y[((b * p.out_channels + co) * p.out_size + oy) * p.out_size + ox] = acc[j];
      } else {
        y[pixel * p.out_channels + co] = acc[j];
      }
    }
  }
}
