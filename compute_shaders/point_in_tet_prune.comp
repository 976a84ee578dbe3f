#version 450
// Pruning of each point's candidates to distinct parents (paper §6; kernels/point_in_tet.h,
// prune_candidates in point_in_tet.cpp, whose rule this follows step for step). Mirrors
// kdsm::kernels::PointInTetPruneParams. Per point, in its CSR range [offsets[p],
// offsets[p+1]) of the parent arrays:
//   1. the candidates copied there by insertion sort on (minimum barycentric descending,
//      tet index ascending) — a strict total order, so the same as the CPU's std::sort;
//   2. in that order: skip a deleted entry; keep the entry (moved to the front of the
//      range, survivors in order); take its smallest-weight corner (scanning c = 1..3 with
//      l[c] < l[smallest], so ties go to the lower corner) and the face opposite it;
//      delete every later entry whose tet shares a vertex with that face;
//   3. parent_counts[p] = the number kept; the host compacts the ranges into a CSR.
// A point whose range ends past `capacity` is skipped (the host reruns, see query).
//
// binding 0  tets           uvec4[#T]         corner vertex indices
// binding 1  offsets        uint [#P+1]       candidate CSR offsets
// binding 2  cand_tets      uint [capacity]   candidates, ascending tet per point
// binding 3  cand_bary      vec4 [capacity]
// binding 4  parent_tets    uint [capacity]   written: survivors at the range's front
// binding 5  parent_bary    vec4 [capacity]
// binding 6  parent_counts  uint [#P]         written
//
// Dispatch: x covers point_count points from point_begin, one per invocation.

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint kSubgroupSize = 8;  // unused here; set by the runtime

layout(std430, binding = 0) readonly buffer Tets { uvec4 tets[]; };
layout(std430, binding = 1) readonly buffer Offsets { uint offsets[]; };
layout(std430, binding = 2) readonly buffer CandTets { uint cand_tets[]; };
layout(std430, binding = 3) readonly buffer CandBary { vec4 cand_bary[]; };
layout(std430, binding = 4) buffer ParentTets { uint parent_tets[]; };
layout(std430, binding = 5) buffer ParentBary { vec4 parent_bary[]; };
layout(std430, binding = 6) writeonly buffer ParentCounts { uint parent_counts[]; };

layout(push_constant) uniform PointInTetPruneParams {
  uint point_begin;
  uint point_count;
  uint capacity;
  uint pad;
} p;

const uint kGone = 0xffffffffu;

float min_weight(vec4 l) { return min(min(l.x, l.y), min(l.z, l.w)); }

// The CPU's sort key: larger minimum weight first, ties by lower tet index.
bool goes_before(float key, uint t, float other_key, uint other_t) {
  return key != other_key ? key > other_key : t < other_t;
}

void main() {
  if (gl_GlobalInvocationID.x >= p.point_count) return;
  const uint point = p.point_begin + gl_GlobalInvocationID.x;
  const uint begin = offsets[point], end = offsets[point + 1];
  if (end > p.capacity) return;
  const uint n = end - begin;

  // No break or continue in these loops: lavapipe (Mesa 22.3) miscompiled a loop exit
  // nested in loops (see point_in_tet_query.comp).
  for (uint i = 0; i < n; ++i) {
    const uint t = cand_tets[begin + i];
    const vec4 l = cand_bary[begin + i];
    const float key = min_weight(l);
    uint k = i;
    while (k > 0 && goes_before(key, t, min_weight(parent_bary[begin + k - 1]),
                                parent_tets[begin + k - 1])) {
      parent_tets[begin + k] = parent_tets[begin + k - 1];
      parent_bary[begin + k] = parent_bary[begin + k - 1];
      --k;
    }
    parent_tets[begin + k] = t;
    parent_bary[begin + k] = l;
  }

  uint kept = 0;
  for (uint k = 0; k < n; ++k) {
    const uint t = parent_tets[begin + k];
    if (t != kGone) {
      const vec4 l = parent_bary[begin + k];
      parent_tets[begin + kept] = t;
      parent_bary[begin + kept] = l;
      ++kept;
      int smallest = 0;
      for (int c = 1; c < 4; ++c) smallest = l[c] < l[smallest] ? c : smallest;
      const uvec4 corners = tets[t];
      uvec3 face;
      for (int c = 0, f = 0; c < 4; ++c) {
        if (c != smallest) face[f++] = corners[c];
      }
      for (uint j = k + 1; j < n; ++j) {
        const uint tj = parent_tets[begin + j];
        if (tj != kGone) {
          const uvec4 o = tets[tj];
          const bool shares = any(equal(o, uvec4(face.x))) || any(equal(o, uvec4(face.y))) ||
                              any(equal(o, uvec4(face.z)));
          if (shares) parent_tets[begin + j] = kGone;
        }
      }
    }
  }
  parent_counts[point] = kept;
}
