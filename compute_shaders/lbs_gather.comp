#version 450
// Rows of a kept LBS output to the host (LbsKernel::read_rows, kernels/lbs.h): the host
// stages read a few corners of the skinned KDSM (the parents' tets), not all of it.
//
// binding 0  source  float[3·rows]   the last run's output, pose-major
// binding 1  rows    uint [count]    output vertex of each row asked for (b·I + i)
// binding 2  out     float[3·count]  the rows, packed
//
// Dispatch: x covers count rows, one per invocation.

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint kSubgroupSize = 8;  // unused here; set by the runtime

layout(std430, binding = 0) readonly buffer Source { float source[]; };
layout(std430, binding = 1) readonly buffer Rows { uint rows[]; };
layout(std430, binding = 2) writeonly buffer Out { float out_rows[]; };

layout(push_constant) uniform LbsGatherParams {
  uint row_begin;
  uint row_count;
} p;

void main() {
  if (gl_GlobalInvocationID.x >= p.row_count) return;
  const uint k = p.row_begin + gl_GlobalInvocationID.x;
  const uint r = 3 * rows[k];
  for (uint a = 0; a < 3; ++a) out_rows[3 * k + a] = source[r + a];
}
