// The built-in mannequin (mannequin.h; DESIGN.md §7).
#include "sample/mannequin.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "base/error.h"
#include "levelset/marching_tets.h"

namespace kdsm::sample {

using body::Body;
using body::kBodyInfluences;
using body::Skeleton;
namespace {

struct JointSpec {
  const char* name;
  const char* parent;
  Eigen::Vector3d position;  // rest, model frame, metres
};

// Character's left is +X (Y up, facing +Z).
const std::array<JointSpec, 20> kJoints = {{
    {"Hips", nullptr, {0, 1.00, 0}},
    {"Spine", "Hips", {0, 1.10, 0}},
    {"Spine1", "Spine", {0, 1.22, 0}},
    {"Spine2", "Spine1", {0, 1.34, 0}},
    {"Neck", "Spine2", {0, 1.50, 0}},
    {"Head", "Neck", {0, 1.60, 0}},
    {"LeftShoulder", "Spine2", {0.06, 1.45, 0}},
    {"LeftArm", "LeftShoulder", {0.18, 1.45, 0}},
    {"LeftForeArm", "LeftArm", {0.45, 1.45, 0}},
    {"LeftHand", "LeftForeArm", {0.70, 1.45, 0}},
    {"RightShoulder", "Spine2", {-0.06, 1.45, 0}},
    {"RightArm", "RightShoulder", {-0.18, 1.45, 0}},
    {"RightForeArm", "RightArm", {-0.45, 1.45, 0}},
    {"RightHand", "RightForeArm", {-0.70, 1.45, 0}},
    {"LeftUpLeg", "Hips", {0.09, 0.95, 0}},
    {"LeftLeg", "LeftUpLeg", {0.09, 0.52, 0}},
    {"LeftFoot", "LeftLeg", {0.09, 0.08, 0}},
    {"RightUpLeg", "Hips", {-0.09, 0.95, 0}},
    {"RightLeg", "RightUpLeg", {-0.09, 0.52, 0}},
    {"RightFoot", "RightLeg", {-0.09, 0.08, 0}},
}};

// A round cone: the convex hull of a sphere of radius ra at a and one of rb at b.
struct RoundCone {
  Eigen::Vector3d a, b;
  double ra, rb;
};

// The body's pieces (left side; the right mirrors it in x), chosen for human proportions:
// a torso of two side-by-side cones (35 cm wide, 21 cm deep at the chest), head top 1.75 m.
std::vector<RoundCone> pieces() {
  std::vector<RoundCone> left = {
      {{0.06, 0.90, 0}, {0.06, 1.10, 0}, 0.11, 0.10},    // pelvis
      {{0.06, 1.10, 0}, {0.06, 1.30, 0}, 0.10, 0.105},   // abdomen
      {{0.07, 1.30, 0}, {0.07, 1.42, 0}, 0.105, 0.09},   // chest
      {{0.12, 1.43, 0}, {0.45, 1.45, 0}, 0.055, 0.04},   // upper arm
      {{0.45, 1.45, 0}, {0.70, 1.45, 0}, 0.04, 0.03},    // forearm
      {{0.70, 1.45, 0}, {0.86, 1.45, 0}, 0.03, 0.022},   // hand
      {{0.09, 0.92, 0}, {0.09, 0.52, 0}, 0.085, 0.055},  // thigh
      {{0.09, 0.52, 0}, {0.09, 0.10, 0}, 0.055, 0.04},   // shin
      {{0.09, 0.06, -0.02}, {0.09, 0.04, 0.14}, 0.045, 0.035},  // foot
  };
  std::vector<RoundCone> all = {
      {{0, 1.42, 0}, {0, 1.56, 0.005}, 0.055, 0.05},      // neck
      {{0, 1.63, 0.01}, {0, 1.66, 0.01}, 0.095, 0.09},    // head
  };
  for (const RoundCone& c : left) {
    all.push_back(c);
    RoundCone m = c;
    m.a.x() = -m.a.x();
    m.b.x() = -m.b.x();
    all.push_back(m);
  }
  return all;
}

const std::vector<RoundCone>& body_pieces() {
  static const std::vector<RoundCone> p = pieces();
  return p;
}

// Exact signed distance to a round cone (hull of two spheres).
double round_cone_distance(const Eigen::Vector3d& p, const RoundCone& c) {
  const Eigen::Vector3d ba = c.b - c.a;
  const double l2 = ba.squaredNorm();
  const double dr = c.ra - c.rb;
  const double a2 = l2 - dr * dr;  // > 0: neither sphere contains the other
  const Eigen::Vector3d pa = p - c.a;
  const double y = pa.dot(ba);
  const double z = y - l2;
  const double x2 = (pa * l2 - ba * y).squaredNorm();
  const double y2 = y * y * l2;
  const double z2 = z * z * l2;
  const double k = (dr > 0 ? 1.0 : (dr < 0 ? -1.0 : 0.0)) * dr * dr * x2;
  if ((z > 0 ? 1.0 : -1.0) * a2 * z2 > k) return std::sqrt(x2 + z2) / l2 - c.rb;
  if ((y > 0 ? 1.0 : -1.0) * a2 * y2 < k) return std::sqrt(x2 + y2) / l2 - c.ra;
  return (std::sqrt(x2 * a2 / l2) + y * dr) / l2 - c.ra;
}

// Polynomial smooth minimum: equals min(a, b) when |a − b| ≥ k, at most k/4 below it.
double smooth_min(double a, double b, double k) {
  const double h = std::max(k - std::abs(a - b), 0.0) / k;
  return std::min(a, b) - h * h * k * 0.25;
}

double segment_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                        const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (p - (a + t * ab)).norm();
}

constexpr double kWeightFalloff = 0.03;  // metres

// Each joint's bone for weighting: from the joint to its first child (leaves: a tip).
struct Bone {
  Eigen::Vector3d a, b;
};

const std::vector<Bone>& bones() {
  static const std::vector<Bone> out = [] {
    std::vector<Bone> v;
    for (size_t j = 0; j < kJoints.size(); ++j) {
      Eigen::Vector3d end = kJoints[j].position;
      bool found = false;
      for (size_t c = j + 1; c < kJoints.size() && !found; ++c) {
        if (kJoints[c].parent && std::string(kJoints[c].parent) == kJoints[j].name) {
          end = kJoints[c].position;
          found = true;
        }
      }
      if (!found) {
        const std::string name = kJoints[j].name;
        const double side = name.starts_with("Left") ? 1.0 : -1.0;
        end += name == "Head"             ? Eigen::Vector3d(0, 0.12, 0)
               : name.ends_with("Foot")   ? Eigen::Vector3d(0, -0.03, 0.14)
                                          : Eigen::Vector3d(side * 0.15, 0, 0);
      }
      v.push_back({kJoints[j].position, end});
    }
    return v;
  }();
  return out;
}

}  // namespace

Skeleton mannequin_skeleton() {
  Skeleton s;
  for (const JointSpec& spec : kJoints) {
    const int parent = spec.parent ? s.find(spec.parent) : -1;
    const Eigen::Vector3d offset =
        parent < 0 ? spec.position
                   : Eigen::Vector3d(spec.position - kJoints[size_t(parent)].position);
    s.names.emplace_back(spec.name);
    s.parents.push_back(parent);
    s.rest_local.emplace_back(Eigen::Translation3d(offset));
  }
  validate_skeleton(s);
  return s;
}

double mannequin_distance(const Eigen::Vector3d& p) {
  double d = INFINITY;
  for (const RoundCone& c : body_pieces()) d = smooth_min(d, round_cone_distance(p, c), kMannequinBlend);
  return d;
}

void mannequin_weights(const Eigen::Vector3d& p, uint32_t influences, uint32_t* joints,
                       float* weights) {
  const std::vector<Bone>& b = bones();
  std::array<double, kJoints.size()> d;
  for (size_t j = 0; j < b.size(); ++j) d[j] = segment_distance(p, b[j].a, b[j].b);
  const double nearest = *std::min_element(d.begin(), d.end());
  // Affinity falls by e every kWeightFalloff beyond the nearest bone: bones as near as
  // the nearest share the vertex, bones much farther get nothing, and the K kept carry
  // almost all of the total, so truncating to K changes weights little.
  std::array<std::pair<double, uint32_t>, kJoints.size()> affinity;
  for (size_t j = 0; j < b.size(); ++j) {
    affinity[j] = {std::exp(-(d[j] - nearest) / kWeightFalloff), uint32_t(j)};
  }
  std::partial_sort(affinity.begin(), affinity.begin() + influences, affinity.end(),
                    [](const auto& x, const auto& y) {
                      return x.first > y.first || (x.first == y.first && x.second < y.second);
                    });
  double sum = 0.0;
  for (uint32_t k = 0; k < influences; ++k) sum += affinity[k].first;
  for (uint32_t k = 0; k < influences; ++k) {
    joints[k] = affinity[k].second;
    weights[k] = float(affinity[k].first / sum);
  }
}

Body make_mannequin(const MannequinConfig& config) {
  if (!(config.mesh_spacing >= 0.002 && config.mesh_spacing <= 0.05) || config.influences < 1 ||
      config.influences > kBodyInfluences) {
    throw Error("mannequin", ErrorKind::kUsage,
                "mesh spacing must be 2 mm to 5 cm and influences 1..8");
  }
  Body body;
  body.source = "mannequin";
  body.skeleton = mannequin_skeleton();
  const double h = config.mesh_spacing;
  const Eigen::Vector3d lo(-0.95, -0.05, -0.20), hi(0.95, 1.80, 0.25);
  levelset::Grid3 grid;
  grid.origin = lo;
  grid.spacing = h;
  grid.dims = ((hi - lo) / h).array().ceil().cast<int>() + 1;
  grid.values.resize(size_t(grid.dims.prod()));
  for (int k = 0; k < grid.dims.z(); ++k) {
    for (int j = 0; j < grid.dims.y(); ++j) {
      for (int i = 0; i < grid.dims.x(); ++i) {
        grid.values[grid.index(i, j, k)] = float(mannequin_distance(grid.node(i, j, k)));
      }
    }
  }
  levelset::Surface surface = levelset::marching_tets(grid);
  body.mesh.vertices = std::move(surface.vertices);
  body.mesh.triangles = std::move(surface.triangles);

  // Pull every vertex onto the implicit (linear interpolation along grid edges leaves it
  // up to ~h²/R off): two Newton steps along the numerical gradient.
  const size_t nv = body.mesh.num_vertices();
  for (size_t v = 0; v < nv; ++v) {
    Eigen::Vector3d p(body.mesh.vertices[3 * v], body.mesh.vertices[3 * v + 1],
                      body.mesh.vertices[3 * v + 2]);
    for (int step = 0; step < 2; ++step) {
      const double e = 1e-5;
      Eigen::Vector3d g;
      for (int c = 0; c < 3; ++c) {
        Eigen::Vector3d dp = Eigen::Vector3d::Zero();
        dp[c] = e;
        g[c] = (mannequin_distance(p + dp) - mannequin_distance(p - dp)) / (2 * e);
      }
      const double f = mannequin_distance(p);
      if (g.squaredNorm() > 1e-12) p -= std::clamp(f, -0.5 * h, 0.5 * h) * g / g.squaredNorm();
    }
    for (int c = 0; c < 3; ++c) body.mesh.vertices[3 * v + size_t(c)] = float(p[c]);
  }

  body.mesh.joints.assign(nv * kBodyInfluences, 0);
  body.mesh.weights.assign(nv * kBodyInfluences, 0.0f);
  for (size_t v = 0; v < nv; ++v) {
    const Eigen::Vector3d p = Eigen::Map<const Eigen::Vector3f>(&body.mesh.vertices[3 * v]).cast<double>();
    mannequin_weights(p, config.influences, &body.mesh.joints[v * kBodyInfluences],
                      &body.mesh.weights[v * kBodyInfluences]);
  }
  body.pieces.push_back({"mannequin", 0, uint32_t(nv), 0, uint32_t(body.mesh.num_triangles())});
  return body;
}

}  // namespace kdsm::sample
