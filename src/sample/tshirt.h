#pragma once
// The sample T-shirt (DESIGN.md §7): an offset surface of the torso and upper arms of any
// body with the standard upper-body joints (names matched without "namespace:" prefixes),
// cut by planes at the neck, waist and mid upper arms into a tube with four boundary loops.
//
//   surface {φ = o(x)} of the body's level set (marching tetrahedra, crossings kept off
//   grid nodes) → clipped exactly by the four planes (new vertices on the planes, near-
//   vertex cuts snapped to avoid slivers) → largest connected piece → tangential
//   relaxation of interior vertices, re-projected onto {φ = o(x)}.
//
// Ease (issue 18: a shirt that hangs and folds rather than hugging the body): the distance
// o(x) = offset + max(hem, sleeve) grows from `offset` at shoulder height to offset +
// hem_ease at the waist cut (smoothstep in height along Hips → Neck), and along each upper
// arm from `offset` at the shoulder joint to offset + sleeve_ease at the sleeve cut
// (smoothstep along Arm → ForeArm): looser toward the hem, sleeves wider than the arm.
// Zero eases give the plain offset surface.
//
// The grid spacing sets the resolution: ~1.2 cm gives ~5–8k vertices on the mannequin.
#include <array>
#include <span>
#include <cstdint>
#include <string>
#include <vector>

#include "body/body.h"

namespace kdsm::sample {

struct TshirtConfig {
  double offset = 0.02;        // distance from the body surface, metres
  double spacing = 0.02;       // grid spacing of the surface extraction, metres
  double neck_drop = 0.02;     // neck cut this far below the Neck joint, metres
  double waist_drop = 0.0;     // waist cut this far below the Hips joint, metres
  double sleeve_fraction = 0.5;  // sleeve cut this far from Arm to ForeArm (0..1)
  double hem_ease = 0.02;      // extra distance at the waist cut, metres (0 at shoulder height)
  double sleeve_ease = 0.015;  // extra distance at the sleeve cuts, metres (0 at the shoulder joint)
  int relax_iterations = 20;
};

struct Tshirt {
  std::vector<float> vertices;      // #V×3 rest positions (T-pose), metres
  std::vector<uint32_t> triangles;  // #F×3, normals facing away from the body
  std::vector<std::vector<uint32_t>> boundary_loops;  // vertex loops at the four cuts
};

// Throws kdsm::Error (stage "cloth", kInput) when a needed joint is missing.
Tshirt make_tshirt(const TshirtConfig& config, const body::Body& body);

// make_tshirt through a cache folder (each `kdsm generate`, `methods`, `sample` of the
// sample shirt otherwise redoes its level set, ~2 s here): cache_dir/tshirt-<key>.bin, key a
// 64-bit FNV-1a of everything make_tshirt reads (the config, the body's mesh, pieces and
// skeleton) and of this code's version. A missing, damaged or other-key file is remade and
// replaced (written under a per-process name, then renamed). Empty cache_dir: make_tshirt.
// The result is bit-identical to make_tshirt's.
Tshirt make_tshirt_cached(const TshirtConfig& config, const body::Body& body, const std::string& cache_dir);

// The folder the CLI caches sample shirts in: $KDSM_CACHE_DIR, or "" (no cache) when unset.
std::string shirt_cache_dir();

}  // namespace kdsm::sample
