// Level set of the body (level_set.h). OpenVDB is kept to this file.
#include "levelset/level_set.h"

#include <openvdb/openvdb.h>
#include <openvdb/tools/MeshToVolume.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "error.h"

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

std::string bare_joint_name(const std::string& name) {
  const size_t colon = name.rfind(':');
  return colon == std::string::npos ? name : name.substr(colon + 1);
}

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
      if (bare_joint_name(skel.names[j]) == want || skel.names[j] == want) {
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
  const float ex_voxels = float(exterior / h), in_voxels = float(config.interior_band / h);
  const std::vector<body::BodyPiece> pieces =
      body.pieces.empty()
          ? std::vector<body::BodyPiece>{{"body", 0, uint32_t(mesh.num_vertices()), 0,
                                          uint32_t(mesh.num_triangles())}}
          : body.pieces;
  for (const body::BodyPiece& piece : pieces) {
    std::vector<openvdb::Vec3s> points;
    std::vector<openvdb::Vec3I> triangles;
    std::vector<openvdb::Vec4I> quads;
    points.reserve(piece.num_vertices);
    for (uint32_t v = 0; v < piece.num_vertices; ++v) {
      const float* p = &mesh.vertices[3 * (piece.first_vertex + v)];
      points.emplace_back(p[0], p[1], p[2]);
    }
    for (uint32_t f = 0; f < piece.num_triangles; ++f) {
      const uint32_t* t = &mesh.triangles[3 * (piece.first_triangle + f)];
      triangles.emplace_back(t[0] - piece.first_vertex, t[1] - piece.first_vertex,
                             t[2] - piece.first_vertex);
    }
    const openvdb::FloatGrid::Ptr vdb = openvdb::tools::meshToSignedDistanceField<openvdb::FloatGrid>(
        *xform, points, triangles, quads, ex_voxels, in_voxels);
    const openvdb::FloatGrid::ConstAccessor acc = vdb->getConstAccessor();
    for (int k = 0; k < g.dims.z(); ++k) {
      for (int j = 0; j < g.dims.y(); ++j) {
        for (int i = 0; i < g.dims.x(); ++i) {
          const float d = acc.getValue(openvdb::Coord(first.x() + i, first.y() + j, first.z() + k));
          float& cell = g.values[g.index(i, j, k)];
          cell = std::min(cell, d);
        }
      }
    }
  }
  return out;
}

}  // namespace kdsm::levelset
