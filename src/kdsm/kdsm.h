#pragma once
// The KDSM: the skinned tetrahedral parameterization of the air around a body (paper §3),
// as built by run_build and stored in a .kdsm file for the later stages.
#include <cstdint>
#include <string>
#include <vector>

#include "body/body.h"
#include "tetmesh/tet_mesh.h"

namespace kdsm::build {

struct Kdsm {
  body::Body body;              // skeleton, T-pose mesh with weights (animations dropped)
  tetmesh::TetMesh tets;        // rest vertices (metres) and positively oriented tets
  std::vector<uint32_t> joints;  // #V×K skinning influences of the tet vertices
  std::vector<float> weights;    // #V×K, rows sum to 1
  uint32_t influences = 0;       // K
  std::string settings_json;     // the build settings, as written in build.json
};

// Binary .kdsm file, little-endian:
//   "KDSM" u32 version (kKdsmVersion) u64 payload bytes, payload, u64 FNV-1a of payload.
// Payload: sections, each u32 tag, u64 length, bytes: skeleton, body mesh, tet vertices,
// tets (+ levels, green flags), tet weights, settings JSON. Written atomically.
inline constexpr uint32_t kKdsmVersion = 1;

void write_kdsm(const std::string& path, const Kdsm& kdsm);
// Throws kdsm::Error (stage "kdsm"): kIo when unreadable, kInput naming the file for a bad
// magic, an unknown version, a checksum mismatch, truncation or inconsistent sizes.
Kdsm read_kdsm(const std::string& path);

}  // namespace kdsm::build
