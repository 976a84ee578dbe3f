#version 450
// One weighted Jacobi sweep of the Poisson morph (kernels/poisson_jacobi.h, DESIGN.md §6),
// the CPU oracle's arithmetic in its order (kernels/poisson_jacobi_cpu.cpp, compiled with
// -ffp-contract=off): per free vertex i, sum = Σ_k w_k x_old[n_k] and w = Σ_k w_k in CSR
// order, then x_new[i] = (1 − ω)·x_old[i] + ω·(sum / w) (x_old[i] when w = 0), every
// expression `precise` so nothing fuses into a multiply-add. A sweep visits the free
// vertices alone, from a list (most of the hybrid's cloth is fixed: ~1.5 % of the sample's
// vertices are free), and reads only them and their neighbours: the values the run needs.
// The host sends those alone, and a scatter pass (pass = 1) writes them into an iterate
// before the first sweep (once into each). The other entries are never read. After the
// last sweep a gather pass (pass = 2: x_new[i] = x_old[free_list[i]] for i < vertex_count,
// into the iterate no longer needed) packs the free vertices' values for the read-back:
// the host holds the fixed ones already. The division is the one operation Vulkan lets
// round loosely (2.5 ulp): lavapipe rounds it correctly and the backends agree bit for
// bit; a GPU may differ in the last bits.
// Mirrors kdsm::kernels::PoissonJacobiSweepParams.
//
// On a check sweep (check ≠ 0) the sweep's largest |x_new − x_old| over free vertices and
// components is reduced into change_bits[0]: a subgroup max, then one atomicMax per subgroup
// on the float's bits as uint (changes are ≥ +0, where the bit order is the float order).
// change_bits[0] is zero before the sweep (uploaded so, then zeroed by each decision,
// compute_shaders/poisson_jacobi_decide.comp). A NaN change is skipped, as std::max skips it
// on the CPU. Once a decision has stopped the run, a sweep does nothing, so the latest
// iterate stays where the stopping sweep wrote it: dispatched indirectly it has no
// workgroups (the decision zeroed the count), and dispatched directly (a sweep over more
// vertices than one dispatch holds) every invocation returns at once (change_bits[1] ≠ 0).
//
// binding 0  offsets      uint [#V+1]   CSR: vertex i's entries [offsets[i], offsets[i+1])
// binding 1  neighbours   uint [#E]     neighbour vertex of each entry
// binding 2  weights      float[#E]     w ≥ 0 of each entry
// binding 3  free_list    uint [#F]     the free vertices, ascending
// binding 4  x_old        float[#V·3]   the iterate read
// binding 5  x_new        float[#V·3]   the iterate written
// binding 6  change_bits  uint [8]      [0] check sweeps: atomicMax of the change's bits;
//                                       [1] stopped (the decide pass's state, 1–7)
// binding 7  needed       uint [4·#N]   the scatter pass's vertices (#N of them, ascending),
//                                       then their values (3 float bits each)
//
// Dispatch: x covers vertex_count entries of the free list (a sweep, the gather) or of the
// needed list (the scatter, whose length #N is in `check`) from vertex_begin, one per
// invocation. Every invocation reaches the subgroup max
// (none returns early but all together, when stopped).

#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint kSubgroupSize = 8;  // unused here; set by the runtime

layout(std430, binding = 0) readonly buffer Offsets { uint offsets[]; };
layout(std430, binding = 1) readonly buffer Neighbours { uint neighbours[]; };
layout(std430, binding = 2) readonly buffer Weights { float weights[]; };
layout(std430, binding = 3) readonly buffer FreeList { uint free_list[]; };
layout(std430, binding = 4) readonly buffer XOld { float x_old[]; };
layout(std430, binding = 5) writeonly buffer XNew { float x_new[]; };
layout(std430, binding = 6) buffer ChangeBits { uint change_bits[]; };
layout(std430, binding = 7) readonly buffer Needed { uint needed[]; };

layout(push_constant) uniform PoissonJacobiSweepParams {
  uint vertex_begin;
  uint vertex_count;
  float omega;
  float keep;  // 1 − ω
  uint check;  // the scatter pass: the needed list's length
  uint pass;   // 0 a sweep, 1 the scatter, 2 the gather
} p;

vec3 old_value(uint v) { return vec3(x_old[3 * v], x_old[3 * v + 1], x_old[3 * v + 2]); }

void main() {
  if (p.pass == 1) {  // before the run
    if (gl_GlobalInvocationID.x < p.vertex_count) {
      const uint i = p.vertex_begin + gl_GlobalInvocationID.x, v = needed[i], at = p.check + 3 * i;
      x_new[3 * v] = uintBitsToFloat(needed[at]);
      x_new[3 * v + 1] = uintBitsToFloat(needed[at + 1]);
      x_new[3 * v + 2] = uintBitsToFloat(needed[at + 2]);
    }
    return;  // the same for every invocation of the dispatch
  }
  if (p.pass == 2) {  // after the run: runs whatever the stop flag says
    if (gl_GlobalInvocationID.x < p.vertex_count) {
      const uint i = p.vertex_begin + gl_GlobalInvocationID.x, v = free_list[i];
      x_new[3 * i] = x_old[3 * v];
      x_new[3 * i + 1] = x_old[3 * v + 1];
      x_new[3 * i + 2] = x_old[3 * v + 2];
    }
    return;  // the same for every invocation of the dispatch
  }
  if (change_bits[1] != 0) return;  // the same for every invocation of the run
  float change = 0.0;
  if (gl_GlobalInvocationID.x < p.vertex_count) {
    const uint v = free_list[p.vertex_begin + gl_GlobalInvocationID.x];
    const vec3 old = old_value(v);
    vec3 value = old;
    precise vec3 sum = vec3(0.0);
    precise float w = 0.0;
    // Ends by its condition only (Mesa 22.3 lavapipe miscompiles break/continue in loops;
    // compute_shaders/point_in_tet_query.comp).
    const uint end = offsets[v + 1];
    for (uint k = offsets[v]; k < end; ++k) {
      const float wk = weights[k];
      sum += wk * old_value(neighbours[k]);
      w += wk;
    }
    if (w > 0.0) {
      precise vec3 mixed = p.keep * old + p.omega * (sum / w);
      value = mixed;
    }
    precise vec3 d = abs(value - old);
    // change = std::max(change, d[c]) for c = 0, 1, 2: a NaN never replaces it.
    for (int c = 0; c < 3; ++c) change = change < d[c] ? d[c] : change;
    x_new[3 * v] = value.x;
    x_new[3 * v + 1] = value.y;
    x_new[3 * v + 2] = value.z;
  }
  if (p.check != 0) {
    const float largest = subgroupMax(change);
    if (subgroupElect()) atomicMax(change_bits[0], floatBitsToUint(largest));
  }
}
