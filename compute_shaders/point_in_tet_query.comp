#version 450
// Point-in-tet query (kernels/point_in_tet.h, DESIGN.md §5): per point, a stack traversal of
// the refit BVH in the CPU's order (point_in_tet_cpu.cpp: the root pushed if its box holds
// the point; pop a node; an internal node pushes first + 1, then first, each only if its
// box holds the point), and for every
// tet of a reached leaf the barycentrics by point_in_tet_bary's formula and operation
// order, every expression `precise` so nothing is fused into a multiply-add and each
// operation rounds as on the CPU (compiled there with -ffp-contract=off). The division
// λ = w / Σw is the one operation Vulkan lets round loosely (2.5 ulp): lavapipe rounds it
// correctly and the backends agree bit for bit; a GPU may differ by an ulp or two, which
// moves only pairs at the tolerance's edge (DESIGN.md §5). A tet is a candidate when all
// four barycentrics are ≥ lowest (= −ε). Mirrors kdsm::kernels::PointInTetQueryParams.
//
// Two pipelines of this shader (constant_id 2, kFill):
//   count (0)  counts[p] = number of candidates of point p, and its first kNear
//              (constant_id 3) candidates as found, in the point's row of near_tets /
//              near_bary (p·kNear onward)
//   fill  (1)  the candidates written at the point's CSR range [offsets[p], offsets[p+1])
//              in ascending tet index (insertion sort: lists are short), tet index to
//              out_tets, barycentrics to out_bary. A point of at most kNear candidates
//              copies its row, which count found by the same test: one traversal a point,
//              not two; a longer list traverses again. A point whose range ends past
//              `capacity` writes nothing (the host grows the arrays and runs fill again);
//              one with no candidates does nothing.
//
// binding 0  tets       uvec4[#T]      corner vertex indices
// binding 1  leaf_tets  uint [#T]      tet indices in leaf order
// binding 2  nodes      uvec2[#N]      (first, count) per node, TetBvh layout
// binding 3  vertices   float[#V·3]    deformed positions, metres
// binding 4  boxes      float[#N·6]    from point_in_tet_refit.comp
// binding 5  points     float[#P·3]    query points, metres
// binding 6  counts     uint [#P]      count: written
// binding 7  offsets    uint [#P+1]    fill: exclusive prefix sum of counts
// binding 8  out_tets   uint [capacity]   fill: written
// binding 9  out_bary   vec4 [capacity]   fill: written
// binding 10 near_tets  uint [#P·kNear]   count: written; fill: read
// binding 11 near_bary  vec4 [#P·kNear]
//
// Dispatch: x covers point_count points from point_begin, one per invocation.

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint kSubgroupSize = 8;  // unused here; set by the runtime
layout(constant_id = 2) const uint kFill = 0;
layout(constant_id = 3) const uint kNear = 8;

layout(std430, binding = 0) readonly buffer Tets { uvec4 tets[]; };
layout(std430, binding = 1) readonly buffer LeafTets { uint leaf_tets[]; };
layout(std430, binding = 2) readonly buffer Nodes { uvec2 nodes[]; };
layout(std430, binding = 3) readonly buffer Vertices { float vertices[]; };
layout(std430, binding = 4) readonly buffer Boxes { float boxes[]; };
layout(std430, binding = 5) readonly buffer Points { float points[]; };
layout(std430, binding = 6) buffer Counts { uint counts[]; };
layout(std430, binding = 7) readonly buffer Offsets { uint offsets[]; };
layout(std430, binding = 8) buffer OutTets { uint out_tets[]; };
layout(std430, binding = 9) buffer OutBary { vec4 out_bary[]; };
layout(std430, binding = 10) buffer NearTets { uint near_tets[]; };
layout(std430, binding = 11) buffer NearBary { vec4 near_bary[]; };

layout(push_constant) uniform PointInTetQueryParams {
  uint point_begin;
  uint point_count;
  float lowest;
  uint capacity;
} p;

const int kStackSize = 64;

vec3 vertex(uint v) { return vec3(vertices[3 * v], vertices[3 * v + 1], vertices[3 * v + 2]); }

// det(x, y, z) = x · (y × z), as point_in_tet_bary writes it.
float det3(vec3 x, vec3 y, vec3 z) {
  precise float d = x[0] * (y[1] * z[2] - y[2] * z[1]) + x[1] * (y[2] * z[0] - y[0] * z[2]) +
                    x[2] * (y[0] * z[1] - y[1] * z[0]);
  return d;
}

// point_in_tet_bary: false for a degenerate tet (then l is not used). Written without an
// early return, as the loops below are without break (see main).
bool bary(vec3 q, uvec4 c, out vec4 l) {
  precise vec3 A = vertex(c[0]) - q;
  precise vec3 B = vertex(c[1]) - q;
  precise vec3 C = vertex(c[2]) - q;
  precise vec3 D = vertex(c[3]) - q;
  precise float w0 = det3(B, C, D);
  precise float w1 = det3(A, D, C);
  precise float w2 = det3(A, B, D);
  precise float w3 = det3(A, C, B);
  precise float sum = (w0 + w1) + (w2 + w3);
  const bool valid = abs(sum) > 1e-30;
  precise vec4 ratio = vec4(w0, w1, w2, w3) / (valid ? sum : 1.0);
  l = ratio;
  return valid;
}

// q is inside node n's box (bounds included), as the CPU tests it.
bool holds(vec3 q, uint n) {
  const uint b = 6 * n;
  const vec3 lo = vec3(boxes[b], boxes[b + 1], boxes[b + 2]);
  const vec3 hi = vec3(boxes[b + 3], boxes[b + 4], boxes[b + 5]);
  return !(any(lessThan(q, lo)) || any(greaterThan(q, hi)));
}

void main() {
  if (gl_GlobalInvocationID.x >= p.point_count) return;
  const uint point = p.point_begin + gl_GlobalInvocationID.x;
  const vec3 q = vec3(points[3 * point], points[3 * point + 1], points[3 * point + 2]);
  uint base = 0, room = 0;
  if (kFill != 0) {
    base = offsets[point];
    const uint end = offsets[point + 1];
    if (end > p.capacity || end == base) return;  // does not fit, or nothing to find
    room = end - base;
  }

  // The loops leave only through their conditions: with a `break` out of the traversal
  // loop (taken by no invocation), lavapipe (Mesa 22.3.6, LLVM 15) lost candidates of most
  // points and looped on others.
  uint found = 0;
  uint stack[kStackSize];
  int top = 0;
  const uint near = point * kNear;
  if (kFill != 0 && room <= kNear) {
    // count's row holds the whole list.
    for (uint i = 0; i < room; ++i) {
      out_tets[base + i] = near_tets[near + i];
      out_bary[base + i] = near_bary[near + i];
    }
    found = room;
  } else if (holds(q, 0)) {
    stack[top++] = 0;
  }
  while (top > 0) {
    const uint n = stack[--top];
    const uvec2 node = nodes[n];
    if (node.y == 0) {
      // The two children's boxes are adjacent: test both here, push those that hold q.
      // The host accepts no TetBvh deep enough for the stack to overflow (depth ≤ 62).
      const uint c = node.x;
      if (holds(q, c + 1) && top < kStackSize) stack[top++] = c + 1;
      if (holds(q, c) && top < kStackSize) stack[top++] = c;
    } else {
      for (uint i = node.x; i < node.x + node.y; ++i) {
        const uint t = leaf_tets[i];
        vec4 l;
        const bool valid = bary(q, tets[t], l);
        if (valid && all(greaterThanEqual(l, vec4(p.lowest)))) {
          if (kFill != 0 && found < room) {  // found < room always: count ran the same test
            out_tets[base + found] = t;
            out_bary[base + found] = l;
          }
          if (kFill == 0 && found < kNear) {
            near_tets[near + found] = t;
            near_bary[near + found] = l;
          }
          ++found;
        }
      }
    }
  }
  if (kFill == 0) {
    counts[point] = found;
  } else {
    // The point's tets ascending, as the CPU lists them: an insertion sort after the
    // traversal. Sorting inside the traversal loop, as each tet was found, left holes in
    // lists of hundreds of entries on lavapipe (Mesa 22.3.6); this one leaves them whole
    // but not always in order there, and the host puts each list in order as it collects it
    // (PointInTetConformance.LongCandidateListsMatchTheCpuOracle).
    const uint n = min(found, room);
    for (uint i = 1; i < n; ++i) {
      const uint t = out_tets[base + i];
      const vec4 l = out_bary[base + i];
      uint k = i;
      while (k > 0 && out_tets[base + k - 1] > t) {
        out_tets[base + k] = out_tets[base + k - 1];
        out_bary[base + k] = out_bary[base + k - 1];
        --k;
      }
      out_tets[base + k] = t;
      out_bary[base + k] = l;
    }
  }
}
