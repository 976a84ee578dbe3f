#pragma once
// Cloth–cloth contact (issue 18 item 4): vertex–triangle proximity with a thickness, as a
// position correction after the solve and the body contacts of each substep (cloth_sim.h).
//
// Broad phase: spatial hashes of the triangles' and the edges' boxes, at the positions the
// candidate lists are made at (below), grown by reach + margin; cells one mean rest edge
// wide, filled by counting (no sort) in index order, so the lists, and so the result, do
// not depend on threads.
// Narrow phase, per vertex v and candidate triangle t (no corner of t within `rings` edges
// of v on the mesh: a flat or gently curved sheet is not its own contact, while layers that
// start near each other, sleeve and torso, still are):
// the projection of v onto t's plane lies in t and |d| ≤ reach, d the signed distance to
// the plane; the side v was on at the start of the substep (the sign of d then) is the side
// it belongs on; if it is nearer than `thickness` on that side, or across, v and t's corners
// are moved apart along t's normal by the shortfall, shared by inverse mass as in
// position-based dynamics (a pinned vertex, inverse mass 0, does not move).
// Edge–edge (two edges crossing with no vertex near the other's triangles, as where a
// sleeve's rim lies across a fold): every cloth edge e and, from the hash cells its box
// covers, the edges of the triangles there with a larger index (each pair once) and no end
// within `edge_rings` of e's ends (by default none: only edges that share an end are
// skipped), and not nearer than `thickness` in the rest shape (a sliver is not a contact);
// the closest points p(s) on e and q(t) on the other; the side is the direction from q to
// p at the substep's start (same s, t); nearer than `thickness` on that side, or across,
// both edges are moved apart along it by the shortfall, shared by the four ends by their
// weights (1 − s, s, 1 − t, t) and inverse masses.
// Why edges two rings apart count: where the cloth is pressed into small folds (a collar,
// an armpit, a sleeve between the arm and the chest) it buckles at the scale of the mesh,
// and an edge then crosses a triangle two edges away. With the vertex–triangle rule's two
// rings for the edges as well, twelve sampled poses kept 66 such crossings; with none, 0,
// for 16 % more time a pose (14.6 → 17.0 s; bench/RESULTS.md, issue 18, eighth part).
// Corrections of one pass are accumulated per vertex and averaged (Jacobi), so a pass is
// data-parallel; `passes` passes resolve stacks of contacts.
// Candidates (a Verlet list): the broad phase runs only when some vertex has moved more
// than margin/2 since it last ran. It lists, per vertex, the triangles whose box (at the
// positions then) lies within reach + margin of it, and per edge the edges within reach +
// margin of it (the boxes first, then the segments' distance); every pass tests those
// alone. Until a vertex moves margin/2 (measured from the centre of all the vertices'
// moves' box, so that the cloth carried along as a whole does not count), no pair comes
// nearer by more than margin, so each pair within reach is listed: the contacts found are
// those a full search would find. A settling shirt moves well under a millimetre a substep, so the lists last many
// substeps; in the drive, ~3 (bench/RESULTS.md, issue 18, seventh part).
//
// Not yet: friction between layers.
#include <cstdint>
#include <span>
#include <vector>

namespace kdsm::sim {

struct SelfContactConfig {
  double thickness = 0.001;  // m, the distance kept between layers (Fabric::thickness)
  double reach = 0.004;      // m, how far across a triangle a vertex is still taken back
  int passes = 3;
  bool edges = true;         // edge–edge proximity as well as vertex–triangle
  double margin = 0.004;     // m, the candidate lists' slack beyond `reach`
};

class SelfCollision {
 public:
  // rest: #V×3 (metres), triangles #F×3; rings ≥ 1 (vertex–triangle), edge_rings ≥ 0
  // (edge–edge: 0 skips only the edges that share an end).
  SelfCollision(std::span<const double> rest, std::span<const uint32_t> triangles, int rings = 2, int edge_rings = 0);

  // Corrects x (#V×3) against the start-of-substep positions x_prev; inv_mass per vertex.
  // Returns the contacts (vertex–triangle and edge–edge) found in the first pass. moved (#V, or empty):
  // each vertex's total correction, in metres, added.
  uint32_t resolve(std::span<double> x, std::span<const double> x_prev, std::span<const double> inv_mass,
                   const SelfContactConfig& config, std::span<double> moved = {});

  double cell() const { return cell_; }
  // How many times the candidate lists were built, and their sizes at the last build.
  uint64_t rebuilds() const { return rebuilds_; }
  size_t vertex_candidates() const { return vt_tri_.size(); }
  size_t edge_candidates() const { return ee_other_.size(); }

 private:
  struct Contact {
    uint32_t triangle;
    float normal[3];  // the side v belongs on
    float depth;      // the shortfall, metres
    float bary[3];
  };
  struct EdgeContact {
    uint32_t other;   // the other edge
    float normal[3];  // the side this edge belongs on
    float depth;      // the shortfall, metres
    float s, t;       // the closest points' parameters on this edge and the other
  };
  static constexpr int kSlots = 8;  // contacts kept per vertex (or edge) per pass

  // The boxes of primitives of `corners` vertices each (prims: #P×corners) at x, into box_.
  void make_boxes(std::span<const uint32_t> prims, int corners, std::span<const double> x);
  // Bins the primitives by their boxes (box_), grown by `grow`, into start_/items_.
  void build_grid(double grow);
  // The candidate lists at x, for pairs within `radius`, none of the edge pairs the rest
  // shape holds within `rest_gap`; x becomes the base.
  void build_candidates(std::span<const double> x, double radius, double rest_gap);
  bool stale(std::span<const double> x, double margin) const;
  void find_edge_contacts(std::span<const double> x, std::span<const double> x_prev, double thickness, double reach);
  uint32_t bucket(int64_t i, int64_t j, int64_t k) const;

  std::vector<double> rest_;
  std::vector<uint32_t> triangles_;
  double cell_ = 0;
  std::vector<uint32_t> near_start_, near_;  // per vertex, sorted: the vertices within `rings`
  std::vector<uint32_t> edge_near_start_, edge_near_;  // the same within `edge_rings`
  uint32_t mask_ = 0;
  std::vector<uint32_t> start_, items_;   // the hash: bucket → primitives
  std::vector<double> box_;               // #P×6: the binned primitives' boxes (lo, hi)
  std::vector<double> base_;              // #V×3, the positions the candidates were listed at
  double radius_ = -1;                    // reach + margin they were listed for
  double rest_gap_ = -1;                  // the thickness they were listed for
  std::vector<uint32_t> vt_start_, vt_tri_;    // per vertex (CSR): candidate triangles
  std::vector<uint32_t> ee_start_, ee_other_;  // per edge (CSR): candidate edges of larger index
  uint64_t rebuilds_ = 0;
  std::vector<Contact> slots_;            // #V × kSlots
  std::vector<uint32_t> edges_;           // #E×2, each edge once (smaller vertex first)
  std::vector<uint32_t> triangle_edge_;   // #F×3: corner k's edge, k → k+1
  std::vector<EdgeContact> edge_slots_;   // #E × kSlots
  std::vector<uint8_t> edge_count_;
  std::vector<uint8_t> count_;
  std::vector<double> delta_;
  std::vector<uint32_t> hits_;
};

}  // namespace kdsm::sim
