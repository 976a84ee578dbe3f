#version 450
// Refit of the point-in-tet BVH (kernels/point_in_tet.h, DESIGN.md §5) for one level of the
// tree; the host dispatches the levels deepest first, with a barrier between levels.
// Mirrors kdsm::kernels::PointInTetRefitParams and refit_tet_bvh (point_in_tet.cpp): a
// leaf's box bounds its tets' deformed corners, then min −= margin, max += margin; an
// internal node's box is the union of its children first and first + 1. min and max are
// written as std::min / std::max compute them, (b < a) ? b : a and (a < b) ? b : a, so the
// boxes are the CPU's bit for bit.
//
// binding 0  tets       uvec4[#T]      corner vertex indices
// binding 1  leaf_tets  uint [#T]      tet indices in leaf order
// binding 2  nodes      uvec2[#N]      (first, count) per node, TetBvh layout
// binding 3  vertices   float[#V·3]    deformed positions, metres
// binding 4  boxes      float[#N·6]    min xyz, max xyz per node (written here)
//
// Compiled again with KDSM_COUNT_INVERTED (point_in_tet_refit_count, for devices with
// doubles in shaders): a leaf also counts its inverted tets (kernels::count_inverted_tets:
// det[b − a, c − a, d − a] not positive, NaN included, the differences and the determinant
// in double by the CPU's order of operations, each `precise` so nothing is fused; the CPU is
// compiled without contraction) from the corners it reads for its box, and adds them to
// binding 5  counts     uint [slots]   one counter per pose; this refit's is counts[slot]
//
// Dispatch: x covers node_count nodes from node_begin, one per invocation.

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint kSubgroupSize = 8;  // unused here; set by the runtime

layout(std430, binding = 0) readonly buffer Tets { uvec4 tets[]; };
layout(std430, binding = 1) readonly buffer LeafTets { uint leaf_tets[]; };
layout(std430, binding = 2) readonly buffer Nodes { uvec2 nodes[]; };
layout(std430, binding = 3) readonly buffer Vertices { float vertices[]; };
layout(std430, binding = 4) buffer Boxes { float boxes[]; };
#ifdef KDSM_COUNT_INVERTED
layout(std430, binding = 5) buffer Counts { uint counts[]; };
#endif

layout(push_constant) uniform PointInTetRefitParams {
  uint node_begin;
  uint node_count;
  float margin;
  uint slot;  // the counter of KDSM_COUNT_INVERTED
} p;

float min_as_cpu(float a, float b) { return b < a ? b : a; }
float max_as_cpu(float a, float b) { return a < b ? b : a; }

void main() {
  if (gl_GlobalInvocationID.x >= p.node_count) return;
  const uint n = p.node_begin + gl_GlobalInvocationID.x;
  const uvec2 node = nodes[n];
  vec3 lo = vec3(uintBitsToFloat(0x7f800000u));  // +inf
  vec3 hi = vec3(uintBitsToFloat(0xff800000u));  // -inf
  if (node.y > 0) {
#ifdef KDSM_COUNT_INVERTED
    uint inverted = 0;
#endif
    for (uint i = node.x; i < node.x + node.y; ++i) {
      const uvec4 c = tets[leaf_tets[i]];
      float x[4][3];
      for (int k = 0; k < 4; ++k) {
        const uint v = 3 * c[k];
        for (int a = 0; a < 3; ++a) {
          x[k][a] = vertices[v + a];
          lo[a] = min_as_cpu(lo[a], x[k][a]);
          hi[a] = max_as_cpu(hi[a], x[k][a]);
        }
      }
#ifdef KDSM_COUNT_INVERTED
      precise double e[3][3];
      for (int k = 0; k < 3; ++k) {
        for (int a = 0; a < 3; ++a) e[k][a] = double(x[k + 1][a]) - double(x[0][a]);
      }
      precise double m0 = e[1][1] * e[2][2] - e[1][2] * e[2][1];
      precise double m1 = e[1][0] * e[2][2] - e[1][2] * e[2][0];
      precise double m2 = e[1][0] * e[2][1] - e[1][1] * e[2][0];
      precise double det = e[0][0] * m0 - e[0][1] * m1 + e[0][2] * m2;
      inverted += det > 0.0lf ? 0u : 1u;
#endif
    }
#ifdef KDSM_COUNT_INVERTED
    if (inverted > 0) atomicAdd(counts[p.slot], inverted);
#endif
    precise vec3 lo_m = lo - vec3(p.margin);
    precise vec3 hi_m = hi + vec3(p.margin);
    lo = lo_m;
    hi = hi_m;
  } else {
    const uint l = 6 * node.x, r = l + 6;
    for (int a = 0; a < 3; ++a) {
      lo[a] = min_as_cpu(boxes[l + a], boxes[r + a]);
      hi[a] = max_as_cpu(boxes[l + 3 + a], boxes[r + 3 + a]);
    }
  }
  for (int a = 0; a < 3; ++a) {
    boxes[6 * n + a] = lo[a];
    boxes[6 * n + 3 + a] = hi[a];
  }
}
