// run_build (build.h): the KDSM pipeline readable top to bottom.
#include "kdsm/build.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <algorithm>

#include "base/error.h"
#include "io/json_write.h"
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
  using io::json_round;
  io::Json j;
  j["body"] = body.source;
  j["mesher"] = c.mesher;
  j["region_joints"] = c.level_set.region_joints;
  j["spacing_cm"] = json_round(c.level_set.spacing * 100);
  j["thickness_cm"] = json_round(c.level_set.thickness * 100);
  j["margin_cm"] = json_round(c.level_set.margin * 100);
  j["fine_cube_cm"] = json_round(c.red_green.fine_cube * 100);
  j["levels"] = c.red_green.levels;
  j["band_inside_cm"] = json_round(c.red_green.band_inside * 100);
  j["near_distance_cm"] = json_round(c.weights.near_distance * 100);
  // Only when set, so that a default build's settings read as before.
  if (c.weights.shell > 0) j["shell_cm"] = json_round(c.weights.shell * 100);
  j["influences"] = c.weights.influences;
  return io::json_text(j);
}

std::string report_json(const Kdsm& k, const BuildReport& r) {
  using io::json_round;
  auto cm = [](double v) { return json_round(v * 100); };
  io::Json j;
  j["settings"] = io::json_object_of(k.settings_json);
  j["counts"] = {{"tets", k.tets.num_tets()},
                 {"vertices", k.tets.num_vertices()},
                 {"green_tets", std::count(k.tets.green.begin(), k.tets.green.end(), 1)},
                 {"body_vertices", k.body.mesh.num_vertices()},
                 {"body_triangles", k.body.mesh.num_triangles()},
                 {"joints", k.body.skeleton.size()},
                 {"near_surface_weight_vertices", r.near_vertices},
                 {"harmonic_weight_vertices", r.harmonic_vertices},
                 {"tets_per_level", r.red_green.tets_per_level}};
  j["quality"] = {{"dihedral_deg", {json_round(r.quality.min_dihedral_deg), json_round(r.quality.max_dihedral_deg)}},
                  {"volume_cm3", {json_round(r.quality.min_volume * 1e6), json_round(r.quality.max_volume * 1e6)}},
                  {"edge_cm", {cm(r.quality.min_edge), cm(r.quality.max_edge)}},
                  {"inverted", r.quality.inverted}};
  if (!r.fit_json.empty()) j["fit"] = io::json_object_of(r.fit_json);
  j["grid"] = {r.grid.x(), r.grid.y(), r.grid.z()};
  j["region_cm"] = {{"min", {cm(r.region_min.x()), cm(r.region_min.y()), cm(r.region_min.z())}},
                    {"max", {cm(r.region_max.x()), cm(r.region_max.y()), cm(r.region_max.z())}}};
  j["timings_s"] = {{"level_set", json_round(r.level_set_s)}, {"mesh", json_round(r.mesh_s)},
                    {"weights", json_round(r.weights_s)}};
  return io::json_text(j, 2) + "\n";
}

}  // namespace kdsm::build
