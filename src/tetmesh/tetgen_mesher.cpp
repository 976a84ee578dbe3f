// TetGen mesher (tetgen_mesher.h). TetGen reports errors by throwing an int.
#define TETLIBRARY
#include <tetgen.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "base/error.h"
#include "levelset/marching_tets.h"
#include "tetmesh/tetgen_mesher.h"

namespace kdsm::tetmesh {

TetMesh run_tetgen(const TetgenConfig& config, const levelset::LevelSet& ls) {
  // φ_t resampled at the surface spacing (about the target tet edge: a finer surface makes
  // TetGen keep every tiny facet edge as a constrained segment), forced positive outside
  // the region box and on the grid's faces so the surface closes with flat caps there.
  levelset::Grid3 g;
  g.spacing = config.surface_spacing;
  g.origin = ls.region_min.array() - g.spacing;
  g.dims = ((ls.region_max - ls.region_min) / g.spacing).array().ceil().cast<int>() + 3;
  g.values.resize(size_t(g.dims.prod()));
  for (int k = 0; k < g.dims.z(); ++k) {
    for (int j = 0; j < g.dims.y(); ++j) {
      for (int i = 0; i < g.dims.x(); ++i) {
        const Eigen::Vector3d p = g.node(i, j, k);
        const bool outside = (p.array() < ls.region_min.array()).any() ||
                             (p.array() > ls.region_max.array()).any();
        const double v = ls.thickened(p);
        g.values[g.index(i, j, k)] = float(outside ? std::max(1e-3, std::abs(v)) : v);
      }
    }
  }
  const levelset::Surface surface = levelset::marching_tets(g, 0.1);

  // Clean: drop triangles of (near) zero area, which TetGen rejects as degenerate facets.
  const double min_area2 = std::pow(1e-6 * g.spacing * g.spacing, 2);
  std::vector<int> facets;
  for (size_t f = 0; f < surface.triangles.size() / 3; ++f) {
    const uint32_t* t = &surface.triangles[3 * f];
    const Eigen::Vector3d a = Eigen::Map<const Eigen::Vector3f>(&surface.vertices[3 * t[0]]).cast<double>();
    const Eigen::Vector3d b = Eigen::Map<const Eigen::Vector3f>(&surface.vertices[3 * t[1]]).cast<double>();
    const Eigen::Vector3d c = Eigen::Map<const Eigen::Vector3f>(&surface.vertices[3 * t[2]]).cast<double>();
    if ((b - a).cross(c - a).squaredNorm() * 0.25 <= min_area2) continue;
    facets.insert(facets.end(), {int(t[0]), int(t[1]), int(t[2])});
  }

  tetgenio in, out;
  in.firstnumber = 0;
  in.numberofpoints = int(surface.vertices.size() / 3);
  in.pointlist = new REAL[surface.vertices.size()];
  for (size_t i = 0; i < surface.vertices.size(); ++i) in.pointlist[i] = surface.vertices[i];
  in.numberoffacets = int(facets.size() / 3);
  in.facetlist = new tetgenio::facet[size_t(in.numberoffacets)];
  for (int f = 0; f < in.numberoffacets; ++f) {
    tetgenio::facet& facet = in.facetlist[f];
    facet.numberofpolygons = 1;
    facet.polygonlist = new tetgenio::polygon[1];
    facet.numberofholes = 0;
    facet.holelist = nullptr;
    facet.polygonlist[0].numberofvertices = 3;
    facet.polygonlist[0].vertexlist = new int[3]{facets[size_t(3 * f)], facets[size_t(3 * f + 1)], facets[size_t(3 * f + 2)]};
  }
  const double edge = config.surface_spacing;
  const double volume = config.max_volume > 0 ? config.max_volume : edge * edge * edge / (6 * std::sqrt(2.0));

  char switches[128];
  std::snprintf(switches, sizeof(switches), "pq%.4g/%.4ga%.6gzQ", config.radius_edge, config.min_dihedral, volume);
  try {
    tetrahedralize(switches, &in, &out);
  } catch (int code) {
    throw Error("tetmesh", ErrorKind::kInput,
                "TetGen failed (code " + std::to_string(code) + ") on the " +
                    std::to_string(facets.size() / 3) +
                    "-triangle surface of the thickened level set; try another --spacing");
  }

  TetMesh mesh;
  mesh.vertices.resize(size_t(out.numberofpoints) * 3);
  for (size_t i = 0; i < mesh.vertices.size(); ++i) mesh.vertices[i] = float(out.pointlist[i]);
  for (int t = 0; t < out.numberoftetrahedra; ++t) {
    const int* c = &out.tetrahedronlist[t * out.numberofcorners];
    uint32_t v[4] = {uint32_t(c[0]), uint32_t(c[1]), uint32_t(c[2]), uint32_t(c[3])};
    mesh.tets.insert(mesh.tets.end(), v, v + 4);
    mesh.levels.push_back(0);
    mesh.green.push_back(0);
    if (tet_volume(mesh, mesh.num_tets() - 1) < 0) std::swap(mesh.tets[mesh.tets.size() - 1], mesh.tets[mesh.tets.size() - 2]);
  }
  if (mesh.num_tets() == 0) throw Error("tetmesh", ErrorKind::kInput, "TetGen produced no tets");
  return mesh;
}

}  // namespace kdsm::tetmesh
