#pragma once
// The body the cloth collides with (issue 18 item 3): the body mesh decimated to a few
// thousand triangles per piece, so that re-skinning it and rebuilding its closest-point grid
// at every substep is cheap. The sample mannequin has 152k triangles; contact needs the
// surface to about a millimetre, not its 3 mm triangles.
//
// Each piece (body::BodyPiece, or the whole mesh when it has none) separately: its vertices
// at one position welded into one (glTF splits them along texture seams, which would leave
// the surface open there), then decimated by OpenMesh's
// quadric-error decimater (Garland & Heckbert 1997: half-edge collapses, so every kept
// vertex is a body vertex at its rest position and keeps its skinning weights exactly),
// stopped at `max_error` (metres, the quadric's distance) or the piece's share of
// `triangles`, whichever comes first, with normal flips forbidden. A piece OpenMesh cannot
// take as a manifold (a face it refuses) is kept whole.
#include <cstdint>
#include <vector>

#include "body/body.h"

namespace kdsm::sim {

struct CollisionBodyConfig {
  uint32_t triangles = 24000;  // the whole body's budget (shared by area)
  double max_error = 0.0015;   // metres: no collapse moves the surface farther
  double max_aspect = 5;       // no collapse makes a triangle longer than this × its height (0: any)
};

struct CollisionBody {
  std::vector<uint32_t> vertices;   // #B: body mesh vertex of each collision vertex
  std::vector<uint32_t> triangles;  // #T×3 over collision vertices, counter-clockwise outside
  uint32_t kept_whole = 0;          // pieces OpenMesh could not take, kept undecimated
};

CollisionBody make_collision_body(const body::Body& body, const CollisionBodyConfig& config = {});

}  // namespace kdsm::sim
