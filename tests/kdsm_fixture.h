#pragma once
// Shared by the KDSM tests: the mannequin's KDSM built once per test process at default
// settings, and the face count behind the conformity checks.
#include <algorithm>
#include <array>
#include <cstdlib>
#include <map>

#include "kdsm/kdsm.h"
#include "levelset/level_set.h"
#include "sample/mannequin.h"
#include "skinning/tet_weights.h"
#include "tetmesh/red_green.h"

namespace kdsm::test {

// The stages up to the tet mesh: what the mesher's tests need, without the skinning
// weights' solve (most of the build's time, ~5× more under the sanitizers).
struct MannequinMesh {
  body::Body body;
  levelset::LevelSet ls;
  tetmesh::TetMesh mesh;
  tetmesh::RedGreenStats stats;
};

struct MannequinKdsm : MannequinMesh {
  skinning::TetWeights weights;
};

inline const MannequinMesh& mannequin_mesh() {
  static const MannequinMesh b = [] {
    MannequinMesh x;
    x.body = sample::make_mannequin();
    x.ls = levelset::run_level_set({}, x.body);
    x.mesh = tetmesh::run_red_green({}, x.ls, &x.stats);
    return x;
  }();
  return b;
}

inline const MannequinKdsm& mannequin_kdsm() {
  static const MannequinKdsm b = [] {
    MannequinKdsm x;
    static_cast<MannequinMesh&>(x) = mannequin_mesh();
    x.weights = skinning::run_tet_weights({}, x.mesh, x.body, x.ls);
    return x;
  }();
  return b;
}

// mannequin_kdsm() as a build::Kdsm (what a .kdsm file holds).
inline build::Kdsm mannequin_kdsm_built() {
  const MannequinKdsm& m = mannequin_kdsm();
  build::Kdsm x;
  x.body = m.body;
  x.tets = m.mesh;
  x.joints = m.weights.joints;
  x.weights = m.weights.weights;
  x.influences = m.weights.influences;
  return x;
}

// The sample KDSM for the stages after the build. Under CTest it is the file that
// `kdsm build --sample` wrote once for the whole run (fixture.sample_kdsm, named by
// KDSM_TEST_SAMPLE_KDSM): building it in every test process cost ~9 s each (~2 min under
// the sanitizers). Run by hand, a test builds it itself. SampleKdsmFixture.* checks that
// the two are the same model.
inline const build::Kdsm& mannequin_kdsm_model() {
  static const build::Kdsm k = [] {
    const char* file = std::getenv("KDSM_TEST_SAMPLE_KDSM");
    return file && *file ? build::read_kdsm(file) : mannequin_kdsm_built();
  }();
  return k;
}

// How many tets hold each face (vertex triple, sorted).
inline std::map<std::array<uint32_t, 3>, int> face_counts(const tetmesh::TetMesh& m) {
  std::map<std::array<uint32_t, 3>, int> faces;
  for (size_t t = 0; t < m.num_tets(); ++t) {
    for (int skip = 0; skip < 4; ++skip) {
      std::array<uint32_t, 3> f;
      int n = 0;
      for (int c = 0; c < 4; ++c) {
        if (c != skip) f[size_t(n++)] = m.tets[4 * t + size_t(c)];
      }
      std::sort(f.begin(), f.end());
      ++faces[f];
    }
  }
  return faces;
}

}  // namespace kdsm::test
