#version 450
// Batched linear blend skinning (DESIGN.md §4). Mirrors kdsm::kernels::LbsParams and the
// CPU oracle kernels/lbs_cpu.cpp: per (pose, vertex) M = Σ_i w_i T_{j_i}, out = M · (v, 1),
// accumulated in float in the same order, every expression `precise` so nothing is fused
// into a multiply-add: the same bits as the CPU (compiled with -ffp-contract=off).
//
// binding 0  rest        float[#V·3]           rest positions, metres
// binding 1  joints      uint [#V·K]           joint of each influence
// binding 2  weights     float[#V·K]           weight of each influence
// binding 3  indices     uint [#I]             output vertex -> rest vertex (use_indices)
// binding 4  transforms  vec4 [3·J·poses]      rows of each 3×4 T_j, pose-major, from
//                                              transform_offset
// binding 5  out         float[3·#I·poses]     pose-major from out_offset
//
// Dispatch: x covers the chunk's vertex_count output vertices, one per invocation; y
// covers its poses, poses_per_invocation per invocation, so the influences of a vertex are
// read once and reused across those poses.

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint kSubgroupSize = 8;  // unused here; set by the runtime
// K, fixed per pipeline so the influence loops unroll and the per-vertex arrays stay in
// registers (a loop bound from push constants made lavapipe index them lane by lane).
layout(constant_id = 2) const uint kInfluences = 4;

layout(std430, binding = 0) readonly buffer Rest { float rest[]; };
layout(std430, binding = 1) readonly buffer Joints { uint joints[]; };
layout(std430, binding = 2) readonly buffer Weights { float weights[]; };
layout(std430, binding = 3) readonly buffer Indices { uint indices[]; };
layout(std140, binding = 4) uniform Transforms { vec4 transforms[4096]; };
layout(std430, binding = 5) writeonly buffer Out { float out_positions[]; };

layout(push_constant) uniform LbsParams {
  uint num_out_vertices;
  uint influences;
  uint num_joints;
  uint use_indices;
  uint vertex_begin;
  uint vertex_count;
  uint pose_count;
  uint poses_per_invocation;
  uint transform_offset;
  uint out_offset;
} p;

void main() {
  const uint local_vertex = gl_GlobalInvocationID.x;
  if (local_vertex >= p.vertex_count) return;
  const uint out_vertex = p.vertex_begin + local_vertex;
  const uint v = p.use_indices != 0 ? indices[out_vertex] : out_vertex;

  uint joint[kInfluences];
  float weight[kInfluences];
  for (uint k = 0; k < kInfluences; ++k) {
    joint[k] = joints[v * kInfluences + k];
    weight[k] = weights[v * kInfluences + k];
  }
  const vec4 x = vec4(rest[3 * v], rest[3 * v + 1], rest[3 * v + 2], 1.0);

  const uint pose_begin = gl_GlobalInvocationID.y * p.poses_per_invocation;
  const uint pose_end = min(pose_begin + p.poses_per_invocation, p.pose_count);
  for (uint b = pose_begin; b < pose_end; ++b) {
    const uint t_base = p.transform_offset + b * p.num_joints * 3;
    precise vec4 m0 = vec4(0.0), m1 = vec4(0.0), m2 = vec4(0.0);
    for (uint k = 0; k < kInfluences; ++k) {
      const uint t = t_base + joint[k] * 3;
      m0 += weight[k] * transforms[t];
      m1 += weight[k] * transforms[t + 1];
      m2 += weight[k] * transforms[t + 2];
    }
    const uint o = p.out_offset + (b * p.num_out_vertices + local_vertex) * 3;
    precise float p0 = m0.x * x.x + m0.y * x.y + m0.z * x.z + m0.w;
    precise float p1 = m1.x * x.x + m1.y * x.y + m1.z * x.z + m1.w;
    precise float p2 = m2.x * x.x + m2.y * x.y + m2.z * x.z + m2.w;
    out_positions[o] = p0;
    out_positions[o + 1] = p1;
    out_positions[o + 2] = p2;
  }
}
