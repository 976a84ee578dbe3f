#version 450
// The inverted tets of a deformed KDSM (kernels::count_inverted_tets, point_in_tet.h): the
// tets whose det[b − a, c − a, d − a] is not positive (NaN included), the differences and
// the determinant in double by the CPU's order of operations, every expression `precise`
// so nothing is fused (the CPU is compiled without contraction): the same count.
//
// binding 0  tets      uvec4[#T]      corner vertex indices
// binding 1  vertices  float[#V·3]    deformed positions, metres
// binding 2  counts    uint [slots]   one counter per pose, incremented here
//
// Dispatch: x covers tet_count tets from tet_begin, one per invocation; one atomic add per
// subgroup.

#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint kSubgroupSize = 8;  // unused here; set by the runtime

layout(std430, binding = 0) readonly buffer Tets { uvec4 tets[]; };
layout(std430, binding = 1) readonly buffer Vertices { float vertices[]; };
layout(std430, binding = 2) buffer Counts { uint counts[]; };

layout(push_constant) uniform TetInvertedParams {
  uint tet_begin;
  uint tet_count;
  uint slot;
  uint pad;
} p;

void main() {
  uint inverted = 0;
  if (gl_GlobalInvocationID.x < p.tet_count) {
    const uvec4 c = tets[p.tet_begin + gl_GlobalInvocationID.x];
    precise dvec3 e[3];
    for (int k = 0; k < 3; ++k) {
      for (int a = 0; a < 3; ++a) {
        e[k][a] = double(vertices[3 * c[k + 1] + a]) - double(vertices[3 * c[0] + a]);
      }
    }
    precise double m0 = e[1][1] * e[2][2] - e[1][2] * e[2][1];
    precise double m1 = e[1][0] * e[2][2] - e[1][2] * e[2][0];
    precise double m2 = e[1][0] * e[2][1] - e[1][1] * e[2][0];
    precise double det = e[0][0] * m0 - e[0][1] * m1 + e[0][2] * m2;
    inverted = det > 0.0lf ? 0u : 1u;
  }
  const uint total = subgroupAdd(inverted);
  if (subgroupElect() && total > 0) atomicAdd(counts[p.slot], total);
}
