// run_build (build.h): the KDSM pipeline readable top to bottom.
#include "kdsm/build.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <algorithm>
#include <sstream>

#include "error.h"
#ifdef KDSM_HAVE_TETGEN
#include "tetmesh/tetgen_mesher.h"
#endif

namespace kdsm::build {
namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), f, v);
  return buf;
}

}  // namespace

Kdsm run_build(const BuildConfig& config, const body::Body& body, BuildReport* report_out,
               const std::function<void(const std::string&)>& progress) {
  auto say = [&](const std::string& s) {
    if (progress) progress(s);
  };
  BuildReport report;
  auto t0 = std::chrono::steady_clock::now();
  const levelset::LevelSet ls = levelset::run_level_set(config.level_set, body);
  report.level_set_s = seconds_since(t0);
  report.grid = ls.phi.dims;
  report.region_min = ls.region_min;
  report.region_max = ls.region_max;
  say("level set: " + std::to_string(ls.phi.dims.x()) + "×" + std::to_string(ls.phi.dims.y()) + "×" +
      std::to_string(ls.phi.dims.z()) + " nodes at " + fmt("%.2f", config.level_set.spacing * 100) +
      " cm in " + fmt("%.1f", report.level_set_s) + " s");

  t0 = std::chrono::steady_clock::now();
  Kdsm k;
  if (config.mesher == "bcc") {
    k.tets = tetmesh::run_red_green(config.red_green, ls, &report.red_green);
  } else if (config.mesher == "tetgen") {
#ifdef KDSM_HAVE_TETGEN
    tetmesh::TetgenConfig tg;
    const double e = config.red_green.fine_cube;
    tg.surface_spacing = e;
    tg.max_volume = e * e * e / (6 * std::sqrt(2.0));  // a regular tet with the BCC long edge
    k.tets = tetmesh::run_tetgen(tg, ls);
#else
    throw Error("build", ErrorKind::kUnsupported,
                "--mesher tetgen: this kdsm was built without TetGen (configure with "
                "-DKDSM_WITH_TETGEN=ON; TetGen is AGPL-3, see the README)");
#endif
  } else {
    throw Error("build", ErrorKind::kUsage, "--mesher " + config.mesher + ": expected bcc or tetgen");
  }
  report.mesh_s = seconds_since(t0);
  report.quality = tetmesh::quality(k.tets);
  say("tets: " + std::to_string(k.tets.num_tets()) + " tets, " + std::to_string(k.tets.num_vertices()) +
      " vertices in " + fmt("%.1f", report.mesh_s) + " s (dihedral " + fmt("%.1f", report.quality.min_dihedral_deg) +
      "–" + fmt("%.1f", report.quality.max_dihedral_deg) + "°)");
  if (report.quality.inverted > 0) {
    throw Error("build", ErrorKind::kInternal, std::to_string(report.quality.inverted) + " inverted rest tets");
  }

  t0 = std::chrono::steady_clock::now();
  skinning::TetWeights w = skinning::run_tet_weights(config.weights, k.tets, body, ls);
  report.weights_s = seconds_since(t0);
  report.near_vertices = w.near_vertices;
  report.harmonic_vertices = w.harmonic_vertices;
  say("weights: " + std::to_string(w.near_vertices) + " near-surface, " + std::to_string(w.harmonic_vertices) +
      " harmonic vertices in " + fmt("%.1f", report.weights_s) + " s");

  k.joints = std::move(w.joints);
  k.weights = std::move(w.weights);
  k.influences = w.influences;
  k.body = body;
  k.body.animations.clear();
  k.settings_json = settings_json(config, body);
  if (report_out) *report_out = report;
  return k;
}

std::string settings_json(const BuildConfig& c, const body::Body& body) {
  std::ostringstream o;
  o << "{\"body\": \"" << body.source << "\", \"mesher\": \"" << c.mesher << "\", \"region_joints\": [";
  for (size_t i = 0; i < c.level_set.region_joints.size(); ++i) {
    o << (i ? ", " : "") << '"' << c.level_set.region_joints[i] << '"';
  }
  o << "], \"spacing_cm\": " << c.level_set.spacing * 100 << ", \"thickness_cm\": "
    << c.level_set.thickness * 100 << ", \"margin_cm\": " << c.level_set.margin * 100
    << ", \"fine_cube_cm\": " << c.red_green.fine_cube * 100 << ", \"levels\": " << c.red_green.levels
    << ", \"band_inside_cm\": " << c.red_green.band_inside * 100
    << ", \"near_distance_cm\": " << c.weights.near_distance * 100;
  // Only when set, so that a default build's settings (and the sample's file) read as before.
  if (c.weights.shell > 0) o << ", \"shell_cm\": " << c.weights.shell * 100;
  o << ", \"influences\": " << c.weights.influences << "}";
  return o.str();
}

std::string report_json(const BuildConfig& c, const Kdsm& k, const BuildReport& r) {
  std::ostringstream o;
  o.precision(6);
  o << "{\n  \"settings\": " << k.settings_json << ",\n";
  o << "  \"counts\": {\"tets\": " << k.tets.num_tets() << ", \"vertices\": " << k.tets.num_vertices()
    << ", \"green_tets\": " << std::count(k.tets.green.begin(), k.tets.green.end(), 1)
    << ", \"body_vertices\": " << k.body.mesh.num_vertices() << ", \"body_triangles\": "
    << k.body.mesh.num_triangles() << ", \"joints\": " << k.body.skeleton.size()
    << ", \"near_surface_weight_vertices\": " << r.near_vertices
    << ", \"harmonic_weight_vertices\": " << r.harmonic_vertices << ", \"tets_per_level\": [";
  for (size_t l = 0; l < r.red_green.tets_per_level.size(); ++l) o << (l ? ", " : "") << r.red_green.tets_per_level[l];
  o << "]},\n";
  o << "  \"quality\": {\"dihedral_deg\": [" << r.quality.min_dihedral_deg << ", " << r.quality.max_dihedral_deg
    << "], \"volume_cm3\": [" << r.quality.min_volume * 1e6 << ", " << r.quality.max_volume * 1e6
    << "], \"edge_cm\": [" << r.quality.min_edge * 100 << ", " << r.quality.max_edge * 100
    << "], \"inverted\": " << r.quality.inverted << "},\n";
  if (!r.fit_json.empty()) o << "  \"fit\": " << r.fit_json << ",\n";
  o << "  \"grid\": [" << r.grid.x() << ", " << r.grid.y() << ", " << r.grid.z() << "],\n";
  o << "  \"region_cm\": {\"min\": [" << r.region_min.x() * 100 << ", " << r.region_min.y() * 100 << ", "
    << r.region_min.z() * 100 << "], \"max\": [" << r.region_max.x() * 100 << ", " << r.region_max.y() * 100
    << ", " << r.region_max.z() * 100 << "]},\n";
  o << "  \"timings_s\": {\"level_set\": " << r.level_set_s << ", \"mesh\": " << r.mesh_s
    << ", \"weights\": " << r.weights_s << "}\n}\n";
  (void)c;
  return o.str();
}

}  // namespace kdsm::build
