#version 450
// Method 2's frames, offsets and u^m for a batch of poses (kernels/uvn.h): one invocation
// per anchor and pose. In double, each operation in embed/method2.cpp's order and `precise`,
// so nothing is fused and the CPU's bits come out.
//
// binding 0   body        float [B·V·3]   the posed body vertices, pose-major
// binding 1   triangles   uint  [F·3]
// binding 2   face_start  uint  [V+1]     each vertex's triangles: faces[face_start[v] ..]
// binding 3   faces       uint  []        ascending (the CPU's summation order)
// binding 4   anchor_tri  uint  [P]
// binding 5   bary        float [P·3]
// binding 6   rule        double[P·3]     {α, β, det}: U = (α e1 + β e2) / det; det 0: e1
// binding 7   rest        double[P·12]    a⁰, U⁰, V⁰, N⁰
// binding 8   points      float [B·P·3]   the ground truth
// binding 9   offsets     float [B·P·3]   o (written when p.write_offsets)
// binding 10  um          float [B·P·3]   u^m
//
// Dispatch: x covers P anchors, y the B poses.

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint kSubgroupSize = 8;  // unused here; set by the runtime

layout(std430, binding = 0) readonly buffer Body { float body[]; };
layout(std430, binding = 1) readonly buffer Triangles { uint tris[]; };
layout(std430, binding = 2) readonly buffer FaceStart { uint face_start[]; };
layout(std430, binding = 3) readonly buffer Faces { uint faces[]; };
layout(std430, binding = 4) readonly buffer AnchorTri { uint anchor_tri[]; };
layout(std430, binding = 5) readonly buffer Bary { float bary[]; };
layout(std430, binding = 6) readonly buffer Rule { double rule[]; };
layout(std430, binding = 7) readonly buffer Rest { double rest[]; };
layout(std430, binding = 8) readonly buffer Points { float points[]; };
layout(std430, binding = 9) writeonly buffer Offsets { float offsets[]; };
layout(std430, binding = 10) writeonly buffer Um { float um[]; };

layout(push_constant) uniform UvnParams {
  uint num_vertices;
  uint num_anchors;
  uint num_poses;
  uint write_offsets;
} p;

dvec3 vertex_at(uint base, uint v) {
  const uint i = base + 3 * v;
  return dvec3(double(body[i]), double(body[i + 1]), double(body[i + 2]));
}

dvec3 cross_of(dvec3 a, dvec3 b) {
  precise double x = a.y * b.z - a.z * b.y;
  precise double y = a.z * b.x - a.x * b.z;
  precise double z = a.x * b.y - a.y * b.x;
  return dvec3(x, y, z);
}

double dot_of(dvec3 a, dvec3 b) {
  precise double d = a.x * b.x + a.y * b.y + a.z * b.z;
  return d;
}

dvec3 normalized(dvec3 a) {
  precise double z = dot_of(a, a);
  if (z > 0.0) {
    precise double s = sqrt(z);
    precise dvec3 r = dvec3(a.x / s, a.y / s, a.z / s);
    return r;
  }
  return a;
}

dvec3 blend(dvec3 b, dvec3 x, dvec3 y, dvec3 z) {
  precise dvec3 r = b.x * x + b.y * y + b.z * z;
  return r;
}

// The area-weighted normal of vertex v (not normalised): its triangles in order.
dvec3 vertex_normal(uint base, uint v) {
  precise dvec3 n = dvec3(0.0);
  for (uint k = face_start[v]; k < face_start[v + 1]; ++k) {
    const uint f = faces[k];
    const dvec3 x0 = vertex_at(base, tris[3 * f]);
    precise dvec3 e1 = vertex_at(base, tris[3 * f + 1]) - x0;
    precise dvec3 e2 = vertex_at(base, tris[3 * f + 2]) - x0;
    n += cross_of(e1, e2);
  }
  return n;
}

dvec3 unit_orthogonal(dvec3 n) {
  const double much_smaller = 1e-12;  // Eigen's dummy_precision
  if (!(abs(n.x) <= abs(n.z) * much_smaller) || !(abs(n.y) <= abs(n.z) * much_smaller)) {
    precise double inv = 1.0 / sqrt(n.x * n.x + n.y * n.y);
    precise dvec3 r = dvec3(-n.y * inv, n.x * inv, 0.0);
    return r;
  }
  precise double inv = 1.0 / sqrt(n.y * n.y + n.z * n.z);
  precise dvec3 r = dvec3(0.0, -n.z * inv, n.y * inv);
  return r;
}

void main() {
  const uint a = gl_GlobalInvocationID.x, b = gl_GlobalInvocationID.y;
  if (a >= p.num_anchors || b >= p.num_poses) return;
  const uint base = b * p.num_vertices * 3;
  const uint f = anchor_tri[a];
  const uint t0 = tris[3 * f], t1 = tris[3 * f + 1], t2 = tris[3 * f + 2];
  const dvec3 w = dvec3(double(bary[3 * a]), double(bary[3 * a + 1]), double(bary[3 * a + 2]));
  const dvec3 x0 = vertex_at(base, t0), x1 = vertex_at(base, t1), x2 = vertex_at(base, t2);
  precise dvec3 point = blend(w, x0, x1, x2);
  precise dvec3 n = blend(w, normalized(vertex_normal(base, t0)), normalized(vertex_normal(base, t1)),
                          normalized(vertex_normal(base, t2)));
  precise dvec3 e1 = x1 - x0;
  precise dvec3 e2 = x2 - x0;
  if (!(dot_of(n, n) > 1e-24)) n = cross_of(e1, e2);
  n = normalized(n);
  const double alpha = rule[3 * a], beta = rule[3 * a + 1], det = rule[3 * a + 2];
  precise dvec3 u = e1;
  if (det != 0.0) u = (alpha * e1 + beta * e2) / det;
  precise double along = dot_of(u, n);
  u = u - along * n;
  if (!(dot_of(u, u) > 1e-24)) u = unit_orthogonal(n);
  u = normalized(u);
  const dvec3 v = cross_of(n, u);
  // o = [U V N]ᵀ (x − a)
  const uint q = 3 * (b * p.num_anchors + a);
  precise dvec3 y = dvec3(double(points[q]), double(points[q + 1]), double(points[q + 2])) - point;
  const vec3 o = vec3(float(dot_of(u, y)), float(dot_of(v, y)), float(dot_of(n, y)));
  if (p.write_offsets != 0) {
    offsets[q] = o.x;
    offsets[q + 1] = o.y;
    offsets[q + 2] = o.z;
  }
  // u^m = a⁰ + U⁰ o₀ + V⁰ o₁ + N⁰ o₂
  const uint r = 12 * a;
  for (uint c = 0; c < 3; ++c) {
    precise double m = rest[r + 3 + c] * double(o.x) + rest[r + 6 + c] * double(o.y) + rest[r + 9 + c] * double(o.z);
    precise double x = rest[r + c] + m;
    um[q + c] = float(x);
  }
}
