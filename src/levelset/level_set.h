#pragma once
// Signed distance of the body on a grid over a region of interest, thickened (DESIGN.md §2;
// paper §3).
//
// For each piece of the body separately: |φ| from OpenVDB (tools::meshToSignedDistance-
// Field's magnitude, exact within the band) and the sign by the majority of three
// axis-aligned winding numbers (non-zero rule: self-overlapping parts unite; a hole
// corrupts only the rays through it, one vote at most; OpenVDB's own flood-fill sign
// leaked through a 3 cm hole to 38k wrong nodes). The pieces are united with min(): a body made of overlapping
// closed pieces (ybot's joints mesh inside its surface mesh) gets the distance to the
// boundary of their union, not to the buried inner surfaces. Beyond the band |φ| is the
// band width, a lower bound. The thickened field is φ_t = φ − δ; the KDSM fills
// {φ_t < 0}.
#include <string>
#include <vector>

#include "body/body.h"
#include "body/skeleton.h"
#include "levelset/grid.h"

namespace kdsm::levelset {

// Joints whose vertices make the default region: the upper body for a T-shirt, arms to the
// wrists. Matched against joint names with any "namespace:" prefix removed.
std::vector<std::string> upper_body_joints();

// How the inside is decided: the project's three-axis winding vote (default, robust to
// holes and self-overlap) or OpenVDB's own flood-fill sign (needs closed pieces; kept to
// compare against).
enum class SignMethod { kWinding, kOpenVdb };

struct LevelSetConfig {
  std::vector<std::string> region_joints = upper_body_joints();
  double spacing = 0.01;    // grid spacing h, metres
  double thickness = 0.12;  // δ, metres: holds the eased sample shirt's simulated cloth (README, issue 18)
  double margin = 0.03;     // region padding beyond the thickened band, metres
  // Exact distance is computed out to this far outside the body (and inside everywhere
  // the body is thinner than `interior_band`); beyond, |φ| is a lower bound with the right
  // sign. 0: thickness + margin + 4 h.
  double exterior_band = 0.0;
  double interior_band = 0.0;  // 0: the exterior band
  SignMethod sign = SignMethod::kWinding;
};

struct LevelSet {
  Grid3 phi;               // φ, negative inside the body, metres
  double thickness = 0.0;  // δ
  Eigen::Vector3d region_min, region_max;  // the region of interest (the grid covers it)
  std::vector<std::string> region_joints;  // as matched in the skeleton

  double thickened(const Eigen::Vector3d& p) const { return phi.sample(p) - thickness; }
};

// Throws kdsm::Error (stage "levelset"): kInput when no region joint is found or the body
// has no vertex in the region, kUsage for a bad configuration.
LevelSet run_level_set(const LevelSetConfig& config, const body::Body& body);

}  // namespace kdsm::levelset
