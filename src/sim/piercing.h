#pragma once
// Edges that pierce triangles (the ground truth's plausibility filters, issue 18 item 5):
// the count GarmentCodeData reports per garment — cloth edges crossing the body's surface,
// and cloth edges crossing other cloth triangles — through a uniform grid of triangle boxes.
//
// An edge pq pierces triangle abc when the open segment crosses the triangle's interior:
// p and q strictly on opposite sides of its plane and the crossing point strictly inside
// (orientation signs, exact for the doubles given; touching and coplanar cases do not count).
// Each edge counts once however many triangles it crosses. A self-count skips the triangles
// that share a vertex with the edge (its own fan crosses nothing).
#include <cstdint>
#include <span>
#include <vector>

namespace kdsm::sim {

// The unique edges of a triangle mesh (#F×3), as #E×2 (lo, hi) pairs, sorted.
std::vector<uint32_t> mesh_edges(std::span<const uint32_t> triangles);

// Edges (#E×2 over edge_vertices #V×3, metres) that pierce a triangle (#F×3 over
// tri_vertices #W×3). same_mesh: the two are one mesh (a self-count). Thread-safe.
uint32_t count_piercing_edges(std::span<const double> edge_vertices, std::span<const uint32_t> edges,
                              std::span<const double> tri_vertices, std::span<const uint32_t> triangles,
                              bool same_mesh);

// Whether segment pq pierces triangle abc (the rule above).
bool segment_pierces_triangle(const double* p, const double* q, const double* a, const double* b, const double* c);

}  // namespace kdsm::sim
