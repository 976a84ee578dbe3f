#pragma once
// The sample T-shirt (DESIGN.md §7): an offset surface of the torso and upper arms of any
// body with the standard upper-body joints (names matched without "namespace:" prefixes),
// cut by planes at the neck, waist and mid upper arms into a tube with four boundary loops.
//
//   surface {φ = offset} of the body's level set (marching tetrahedra, crossings kept off
//   grid nodes) → clipped exactly by the four planes (new vertices on the planes, near-
//   vertex cuts snapped to avoid slivers) → largest connected piece → tangential
//   relaxation of interior vertices, re-projected onto {φ = offset}.
//
// The grid spacing sets the resolution: ~1.2 cm gives ~5–8k vertices on the mannequin.
#include <array>
#include <span>
#include <cstdint>
#include <string>
#include <vector>

#include "body/body.h"

namespace kdsm::cloth {

struct TshirtConfig {
  double offset = 0.02;        // distance from the body surface, metres
  double spacing = 0.02;       // grid spacing of the surface extraction, metres
  double neck_drop = 0.02;     // neck cut this far below the Neck joint, metres
  double waist_drop = 0.0;     // waist cut this far below the Hips joint, metres
  double sleeve_fraction = 0.5;  // sleeve cut this far from Arm to ForeArm (0..1)
  int relax_iterations = 20;
};

struct Tshirt {
  std::vector<float> vertices;      // #V×3 rest positions (T-pose), metres
  std::vector<uint32_t> triangles;  // #F×3, normals facing away from the body
  std::vector<std::vector<uint32_t>> boundary_loops;  // vertex loops at the four cuts
};

// Throws kdsm::Error (stage "cloth", kInput) when a needed joint is missing.
Tshirt make_tshirt(const TshirtConfig& config, const body::Body& body);

// OBJ with `vt` texture coordinates (one per vertex, e.g. pixel coordinates), atomically.
void write_obj(const std::string& path, std::span<const float> vertices,
               std::span<const uint32_t> triangles, std::span<const float> uv = {});

}  // namespace kdsm::cloth
