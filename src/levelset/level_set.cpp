// Level set of the body (level_set.h). OpenVDB is kept to this file.
#include "levelset/level_set.h"

#include <openvdb/openvdb.h>
#include <openvdb/tools/MeshToVolume.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <span>

#include "base/error.h"

namespace kdsm::levelset {

double Grid3::sample(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d u = (p - origin) / spacing;
  const Eigen::Vector3d hi = (dims - Eigen::Vector3i::Ones()).cast<double>();
  const Eigen::Vector3d c = u.cwiseMax(Eigen::Vector3d::Zero()).cwiseMin(hi);
  const double outside = (u - c).norm() * spacing;
  int i0[3];
  double t[3];
  for (int a = 0; a < 3; ++a) {
    i0[a] = std::min(int(std::floor(c[a])), dims[a] - 2);
    i0[a] = std::max(i0[a], 0);
    t[a] = c[a] - i0[a];
  }
  double v = 0.0;
  for (int corner = 0; corner < 8; ++corner) {
    const int dx = corner & 1, dy = (corner >> 1) & 1, dz = (corner >> 2) & 1;
    const double w = (dx ? t[0] : 1 - t[0]) * (dy ? t[1] : 1 - t[1]) * (dz ? t[2] : 1 - t[2]);
    v += w * at(i0[0] + dx, i0[1] + dy, i0[2] + dz);
  }
  return v + outside;
}

std::vector<std::string> upper_body_joints() {
  return {"Hips",         "Spine",         "Spine1",       "Spine2",     "Neck",
          "LeftShoulder", "LeftArm",       "LeftForeArm",  "RightShoulder", "RightArm",
          "RightForeArm"};
}

namespace {

// Inside votes of one piece at every grid node, by winding number along one axis: walking
// each grid line parallel to `axis`, a triangle crossing adds ±1 by the side its normal
// faces, and nodes with a non-zero count are inside (so overlapping or self-intersecting
// consistently oriented parts unite instead of cancelling, as plain parity would). Lines are tested against triangles with
// a top-left rule on exact edge functions, so a line through a shared edge or vertex
// crosses exactly one of its triangles; a hole or a self-intersection only corrupts the
// lines that pass through it.
void add_winding_votes(const Grid3& g, std::span<const float> vertices,
                      std::span<const uint32_t> triangles, int axis, std::vector<uint8_t>& votes) {
  const int u = (axis + 1) % 3, v = (axis + 2) % 3;
  const int nu = g.dims[u], nv = g.dims[v], na = g.dims[axis];
  std::vector<std::vector<std::pair<double, int>>> crossings(size_t(nu) * size_t(nv));
  for (size_t f = 0; f < triangles.size() / 3; ++f) {
    Eigen::Vector3d p[3];
    for (int c = 0; c < 3; ++c) {
      p[c] = Eigen::Map<const Eigen::Vector3f>(&vertices[3 * triangles[3 * f + size_t(c)]]).cast<double>();
    }
    // Projected coordinates in grid units.
    double x[3], y[3];
    for (int c = 0; c < 3; ++c) {
      x[c] = (p[c][u] - g.origin[u]) / g.spacing;
      y[c] = (p[c][v] - g.origin[v]) / g.spacing;
    }
    const double area = (x[1] - x[0]) * (y[2] - y[0]) - (x[2] - x[0]) * (y[1] - y[0]);
    if (area == 0.0) continue;  // edge-on: parallel to the lines
    const double sgn = area > 0 ? 1.0 : -1.0;
    const int i0 = std::max(0, int(std::ceil(std::min({x[0], x[1], x[2]}))));
    const int i1 = std::min(nu - 1, int(std::floor(std::max({x[0], x[1], x[2]}))));
    const int j0 = std::max(0, int(std::ceil(std::min({y[0], y[1], y[2]}))));
    const int j1 = std::min(nv - 1, int(std::floor(std::max({y[0], y[1], y[2]}))));
    for (int j = j0; j <= j1; ++j) {
      for (int i = i0; i <= i1; ++i) {
        double w[3];
        bool inside = true;
        for (int e = 0; e < 3 && inside; ++e) {
          const int a = (e + 1) % 3, b = (e + 2) % 3;
          // Edge function of edge a→b at (i, j), oriented so the triangle is positive.
          w[e] = sgn * ((x[b] - x[a]) * (j - y[a]) - (y[b] - y[a]) * (i - x[a]));
          if (w[e] < 0) inside = false;
          if (w[e] == 0) {
            // Top-left rule: a point on an edge belongs to the triangle only for edges
            // pointing "up", or horizontal edges pointing "left" (in the positive frame).
            const double dx = sgn * (x[b] - x[a]), dy = sgn * (y[b] - y[a]);
            inside = dy < 0 || (dy == 0 && dx > 0);
          }
        }
        if (!inside) continue;
        const double sum = w[0] + w[1] + w[2];
        const double t = (w[0] * p[0][axis] + w[1] * p[1][axis] + w[2] * p[2][axis]) / sum;
        // A face seen from below (normal along −axis) is entered going +axis.
        crossings[size_t(j) * size_t(nu) + size_t(i)].emplace_back((t - g.origin[axis]) / g.spacing,
                                                                   area < 0 ? 1 : -1);
      }
    }
  }
  for (int j = 0; j < nv; ++j) {
    for (int i = 0; i < nu; ++i) {
      std::vector<std::pair<double, int>>& c = crossings[size_t(j) * size_t(nu) + size_t(i)];
      std::sort(c.begin(), c.end());
      size_t next = 0;
      int winding = 0;
      for (int a = 0; a < na; ++a) {
        while (next < c.size() && c[next].first < a) winding += c[next++].second;
        if (winding != 0) {
          int ijk[3];
          ijk[axis] = a;
          ijk[u] = i;
          ijk[v] = j;
          ++votes[g.index(ijk[0], ijk[1], ijk[2])];
        }
      }
    }
  }
}

}  // namespace

LevelSet run_level_set(const LevelSetConfig& config, const body::Body& body) {
  if (!(config.spacing >= 0.002 && config.spacing <= 0.1) || !(config.thickness >= 0) ||
      !(config.margin >= 0)) {
    throw Error("levelset", ErrorKind::kUsage,
                "spacing must be 2 mm to 10 cm, thickness and margin ≥ 0");
  }
  const body::Skeleton& skel = body.skeleton;
  const body::BodyMesh& mesh = body.mesh;
  std::set<uint32_t> region;
  LevelSet out;
  for (const std::string& want : config.region_joints) {
    for (size_t j = 0; j < skel.size(); ++j) {
      if (body::bare_joint_name(skel.names[j]) == want || skel.names[j] == want) {
        region.insert(uint32_t(j));
        out.region_joints.push_back(skel.names[j]);
      }
    }
  }
  if (region.empty()) {
    throw Error("levelset", ErrorKind::kInput,
                body.source + ": none of the region joints is in the skeleton (first: " +
                    (config.region_joints.empty() ? "none" : config.region_joints[0]) + ")");
  }
  // Region: bounds of the vertices whose dominant joint is a region joint, padded.
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = -lo;
  for (size_t v = 0; v < mesh.num_vertices(); ++v) {
    if (!region.count(mesh.joints[v * body::kBodyInfluences])) continue;
    const Eigen::Vector3d p = Eigen::Map<const Eigen::Vector3f>(&mesh.vertices[3 * v]).cast<double>();
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  if (!(lo.x() <= hi.x())) {
    throw Error("levelset", ErrorKind::kInput, body.source + ": no body vertex is bound to the region joints");
  }
  const double pad = config.thickness + config.margin;
  out.region_min = lo.array() - pad;
  out.region_max = hi.array() + pad;
  out.thickness = config.thickness;

  const double h = config.spacing;
  Grid3& g = out.phi;
  g.spacing = h;
  // Nodes on multiples of h (OpenVDB voxel centres), one node beyond the region each side.
  const Eigen::Vector3i first = (out.region_min / h).array().floor().cast<int>() - 1;
  const Eigen::Vector3i last = (out.region_max / h).array().ceil().cast<int>() + 1;
  g.origin = first.cast<double>() * h;
  g.dims = last - first + Eigen::Vector3i::Ones();
  g.values.assign(size_t(g.dims.prod()), std::numeric_limits<float>::max());

  openvdb::initialize();
  const openvdb::math::Transform::Ptr xform = openvdb::math::Transform::createLinearTransform(h);
  const double exterior = config.exterior_band > 0 ? config.exterior_band : pad + 4 * h;
  const double interior = config.interior_band > 0 ? config.interior_band : exterior;
  const float ex_voxels = float(exterior / h), in_voxels = float(interior / h);
  const std::vector<body::BodyPiece> pieces =
      body.pieces.empty()
          ? std::vector<body::BodyPiece>{{"body", 0, uint32_t(mesh.num_vertices()), 0,
                                          uint32_t(mesh.num_triangles())}}
          : body.pieces;
  for (const body::BodyPiece& piece : pieces) {
    const std::span<const float> piece_vertices(&mesh.vertices[3 * size_t(piece.first_vertex)],
                                                3 * size_t(piece.num_vertices));
    std::vector<uint32_t> piece_triangles;
    piece_triangles.reserve(3 * size_t(piece.num_triangles));
    for (uint32_t f = 0; f < 3 * piece.num_triangles; ++f) {
      piece_triangles.push_back(mesh.triangles[3 * size_t(piece.first_triangle) + f] - piece.first_vertex);
    }
    // |φ| from OpenVDB (exact in the band)…
    std::vector<openvdb::Vec3s> points;
    std::vector<openvdb::Vec3I> triangles;
    std::vector<openvdb::Vec4I> quads;
    points.reserve(piece.num_vertices);
    for (uint32_t v = 0; v < piece.num_vertices; ++v) {
      points.emplace_back(piece_vertices[3 * v], piece_vertices[3 * v + 1], piece_vertices[3 * v + 2]);
    }
    for (size_t f = 0; f < piece_triangles.size(); f += 3) {
      triangles.emplace_back(piece_triangles[f], piece_triangles[f + 1], piece_triangles[f + 2]);
    }
    // (The signed variant's magnitudes: its band is renormalised more accurately than the
    // unsigned variant's, 7.7 vs 10.8 mm worst on the mannequin; its sign is not used.)
    const openvdb::FloatGrid::Ptr vdb = openvdb::tools::meshToSignedDistanceField<openvdb::FloatGrid>(
        *xform, points, triangles, quads, std::max(ex_voxels, in_voxels), std::max(ex_voxels, in_voxels));
    const openvdb::FloatGrid::ConstAccessor acc = vdb->getConstAccessor();
    // …and the sign by the majority of three axis-aligned winding numbers, which a small
    // hole can mislead along one axis only.
    const bool winding = config.sign == SignMethod::kWinding;
    std::vector<uint8_t> votes(winding ? g.values.size() : 0, 0);
    for (int axis = 0; axis < 3 && winding; ++axis) {
      add_winding_votes(g, piece_vertices, piece_triangles, axis, votes);
    }
    for (int k = 0; k < g.dims.z(); ++k) {
      for (int j = 0; j < g.dims.y(); ++j) {
        for (int i = 0; i < g.dims.x(); ++i) {
          const size_t id = g.index(i, j, k);
          const float vdb_phi = acc.getValue(openvdb::Coord(first.x() + i, first.y() + j, first.z() + k));
          const float d = std::abs(vdb_phi);
          const float phi = winding ? (votes[id] >= 2 ? -d : d) : vdb_phi;
          g.values[id] = std::min(g.values[id], phi);
        }
      }
    }
  }
  return out;
}

}  // namespace kdsm::levelset
