#pragma once
// Building the KDSM from a body, top to bottom (paper §3; DESIGN.md §2–4):
//   level set φ of the body → red/green BCC tets of {φ − δ < 0} → tet skinning weights.
#include <functional>
#include <string>

#include "kdsm/kdsm.h"
#include "levelset/level_set.h"
#include "skinning/tet_weights.h"
#include "tetmesh/red_green.h"

namespace kdsm::build {

struct BuildConfig {
  levelset::LevelSetConfig level_set;
  tetmesh::RedGreenConfig red_green;
  skinning::TetWeightsConfig weights;
  std::string mesher = "bcc";  // bcc (red/green) or tetgen (builds with KDSM_WITH_TETGEN)

  static BuildConfig defaults() { return {}; }
};

struct BuildReport {
  double level_set_s = 0, mesh_s = 0, weights_s = 0;
  Eigen::Vector3i grid = Eigen::Vector3i::Zero();
  Eigen::Vector3d region_min = Eigen::Vector3d::Zero(), region_max = Eigen::Vector3d::Zero();
  tetmesh::TetQuality quality;
  tetmesh::RedGreenStats red_green;
  size_t near_vertices = 0, harmonic_vertices = 0;
  // How δ was chosen from ground truth (`kdsm build --fit-gt`): a JSON object, or empty.
  std::string fit_json;
};

// progress(step) is called with a line at the end of each step (for stderr).
Kdsm run_build(const BuildConfig& config, const body::Body& body, BuildReport* report,
               const std::function<void(const std::string&)>& progress = {});

// The settings and the report as the JSON build.json holds (centimetres for lengths a
// user reads, cm³ for volumes, seconds for times).
std::string settings_json(const BuildConfig& config, const body::Body& body);
std::string report_json(const Kdsm& kdsm, const BuildReport& report);

}  // namespace kdsm::build
