#version 450
// Exclusive prefix sum of the point-in-tet candidate counts into CSR offsets
// (kernels/point_in_tet_vk.cpp), on the device so count, scan and fill go in one submit.
// Mirrors kdsm::kernels::PointInTetScanParams. Three phases, one dispatch each with a
// barrier between them; a block is kItems · workgroup size consecutive counts:
//   0  block_sums[b] = Σ counts of block b                  (num_blocks workgroups)
//   1  block_sums ← exclusive prefix sum of block_sums, offsets[n] = total   (1 workgroup)
//   2  offsets[i] = block_sums[b] + Σ counts before i within block b   (num_blocks groups)
// Sums are exact (uint); the host checks the total fits.
//
// binding 0  counts      uint[n]            per-point candidate counts
// binding 1  block_sums  uint[num_blocks]   scratch
// binding 2  offsets     uint[n + 1]        written by phases 1 and 2

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint kSubgroupSize = 8;  // unused here; set by the runtime
layout(constant_id = 2) const uint kItems = 8;         // counts per invocation

layout(std430, binding = 0) readonly buffer Counts { uint counts[]; };
layout(std430, binding = 1) buffer BlockSums { uint block_sums[]; };
layout(std430, binding = 2) buffer Offsets { uint offsets[]; };

layout(push_constant) uniform PointInTetScanParams {
  uint phase;
  uint n;
  uint num_blocks;
  uint pad;
} p;

shared uint partial[gl_WorkGroupSize.x];

// Exclusive prefix of v over the workgroup (Hillis–Steele); `total` = the sum of all v.
uint workgroup_exclusive(uint v, out uint total) {
  const uint lid = gl_LocalInvocationID.x;
  partial[lid] = v;
  memoryBarrierShared();
  barrier();
  for (uint d = 1; d < gl_WorkGroupSize.x; d <<= 1) {
    const uint add = lid >= d ? partial[lid - d] : 0u;
    memoryBarrierShared();
    barrier();
    partial[lid] += add;
    memoryBarrierShared();
    barrier();
  }
  total = partial[gl_WorkGroupSize.x - 1];
  const uint exclusive = partial[lid] - v;
  memoryBarrierShared();
  barrier();  // `partial` is reused by the next call
  return exclusive;
}

void main() {
  const uint lid = gl_LocalInvocationID.x;
  const uint block = kItems * gl_WorkGroupSize.x;
  if (p.phase == 1) {
    uint carry = 0;
    for (uint tile = 0; tile < p.num_blocks; tile += block) {
      const uint first = tile + lid * kItems;
      uint sum = 0;
      for (uint i = 0; i < kItems; ++i) {
        if (first + i < p.num_blocks) sum += block_sums[first + i];
      }
      uint total;
      uint running = carry + workgroup_exclusive(sum, total);
      for (uint i = 0; i < kItems; ++i) {
        if (first + i < p.num_blocks) {
          const uint v = block_sums[first + i];
          block_sums[first + i] = running;
          running += v;
        }
      }
      carry += total;
    }
    if (lid == 0) offsets[p.n] = carry;
    return;
  }
  const uint first = gl_WorkGroupID.x * block + lid * kItems;
  uint sum = 0;
  for (uint i = 0; i < kItems; ++i) {
    if (first + i < p.n) sum += counts[first + i];
  }
  uint total;
  const uint exclusive = workgroup_exclusive(sum, total);
  if (p.phase == 0) {
    if (lid == 0) block_sums[gl_WorkGroupID.x] = total;
    return;
  }
  uint running = block_sums[gl_WorkGroupID.x] + exclusive;
  for (uint i = 0; i < kItems; ++i) {
    if (first + i < p.n) {
      offsets[first + i] = running;
      running += counts[first + i];
    }
  }
}
