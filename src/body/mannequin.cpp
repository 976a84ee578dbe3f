// The built-in mannequin (mannequin.h; DESIGN.md §7).
#include "body/mannequin.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <unordered_map>

#include "error.h"

namespace kdsm::body {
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

// Marching tetrahedra over a regular grid: each cube split into six tetrahedra around its
// main diagonal, the same split in every cube, so neighbouring cubes agree on their shared
// faces and the surface is closed. Edge vertices are shared through a map keyed by the
// grid-node pair, so the mesh is welded.
class Mesher {
 public:
  Mesher(const Eigen::Vector3d& lo, double h, const Eigen::Vector3i& n) : lo_(lo), h_(h), n_(n) {
    values_.resize(size_t(n.x() + 1) * size_t(n.y() + 1) * size_t(n.z() + 1));
    for (int k = 0; k <= n.z(); ++k) {
      for (int j = 0; j <= n.y(); ++j) {
        for (int i = 0; i <= n.x(); ++i) {
          double v = mannequin_distance(node_position(i, j, k));
          if (v == 0.0) v = 1e-12;  // no vertex exactly on a node: no zero-area triangles
          values_[node(i, j, k)] = v;
        }
      }
    }
  }

  void run(BodyMesh& mesh) {
    // Cube corners c0..c7 (bit 0: +x, bit 1: +y, bit 2: +z); six tets around c0–c7.
    static const int kTets[6][4] = {{0, 1, 3, 7}, {0, 3, 2, 7}, {0, 2, 6, 7},
                                    {0, 6, 4, 7}, {0, 4, 5, 7}, {0, 5, 1, 7}};
    for (int k = 0; k < n_.z(); ++k) {
      for (int j = 0; j < n_.y(); ++j) {
        for (int i = 0; i < n_.x(); ++i) {
          size_t corner[8];
          for (int c = 0; c < 8; ++c) corner[c] = node(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1));
          for (const auto& t : kTets) {
            tet(corner[t[0]], corner[t[1]], corner[t[2]], corner[t[3]], mesh);
          }
        }
      }
    }
  }

 private:
  size_t node(int i, int j, int k) const {
    return (size_t(k) * size_t(n_.y() + 1) + size_t(j)) * size_t(n_.x() + 1) + size_t(i);
  }
  Eigen::Vector3d node_position(size_t id) const {
    const size_t nx = size_t(n_.x() + 1), ny = size_t(n_.y() + 1);
    return node_position(int(id % nx), int(id / nx % ny), int(id / (nx * ny)));
  }
  Eigen::Vector3d node_position(int i, int j, int k) const {
    return lo_ + h_ * Eigen::Vector3d(i, j, k);
  }

  uint32_t edge_vertex(size_t a, size_t b, BodyMesh& mesh) {
    if (a > b) std::swap(a, b);
    const uint64_t key = uint64_t(a) * values_.size() + b;
    auto [it, inserted] = edges_.try_emplace(key, uint32_t(mesh.num_vertices()));
    if (inserted) {
      const double va = values_[a], vb = values_[b];
      const double t = va / (va - vb);
      const Eigen::Vector3d p = node_position(a) + t * (node_position(b) - node_position(a));
      for (int c = 0; c < 3; ++c) mesh.vertices.push_back(float(p[c]));
    }
    return it->second;
  }

  // Orientation of four grid nodes, exact (integer grid coordinates).
  int64_t orientation(size_t a, size_t b, size_t c, size_t d) const {
    auto ijk = [&](size_t id) {
      const int64_t nx = n_.x() + 1, ny = n_.y() + 1;
      return std::array<int64_t, 3>{int64_t(id) % nx, int64_t(id) / nx % ny, int64_t(id) / (nx * ny)};
    };
    const auto pa = ijk(a), pb = ijk(b), pc = ijk(c), pd = ijk(d);
    int64_t u[3], v[3], w[3];
    for (int i = 0; i < 3; ++i) {
      u[i] = pb[size_t(i)] - pa[size_t(i)];
      v[i] = pc[size_t(i)] - pa[size_t(i)];
      w[i] = pd[size_t(i)] - pa[size_t(i)];
    }
    return u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0]) +
           u[2] * (v[0] * w[1] - v[1] * w[0]);
  }

  // Triangle orientation comes from the tet's combinatorics, never from float normals, so
  // neighbouring triangles always agree. For a positively oriented (a, b, c, d):
  //   a alone inside:      (ab, ac, ad) faces away from a;
  //   a, b inside:         (ac, ad, bd) and (ac, bd, bc) face away from a and b.
  void tet(size_t v0, size_t v1, size_t v2, size_t v3, BodyMesh& mesh) {
    const size_t v[4] = {v0, v1, v2, v3};
    std::vector<size_t> in, out;
    for (size_t x : v) (values_[x] < 0 ? in : out).push_back(x);
    if (in.empty() || out.empty()) return;
    if (in.size() == 1 || out.size() == 1) {
      const bool lone_inside = in.size() == 1;
      std::vector<size_t> rest = lone_inside ? out : in;
      const size_t a = lone_inside ? in[0] : out[0];
      if (orientation(a, rest[0], rest[1], rest[2]) < 0) std::swap(rest[1], rest[2]);
      const uint32_t ab = edge_vertex(a, rest[0], mesh), ac = edge_vertex(a, rest[1], mesh),
                     ad = edge_vertex(a, rest[2], mesh);
      // Away from a is outward when a is inside, inward when a is outside.
      if (lone_inside) {
        mesh.triangles.insert(mesh.triangles.end(), {ab, ac, ad});
      } else {
        mesh.triangles.insert(mesh.triangles.end(), {ab, ad, ac});
      }
      return;
    }
    if (orientation(in[0], in[1], out[0], out[1]) < 0) std::swap(out[0], out[1]);
    const uint32_t ac = edge_vertex(in[0], out[0], mesh), ad = edge_vertex(in[0], out[1], mesh);
    const uint32_t bd = edge_vertex(in[1], out[1], mesh), bc = edge_vertex(in[1], out[0], mesh);
    mesh.triangles.insert(mesh.triangles.end(), {ac, ad, bd, ac, bd, bc});
  }

  Eigen::Vector3d lo_;
  double h_;
  Eigen::Vector3i n_;
  std::vector<double> values_;
  std::unordered_map<uint64_t, uint32_t> edges_;
};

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
  const Eigen::Vector3i n = ((hi - lo) / h).array().ceil().cast<int>();
  Mesher(lo, h, n).run(body.mesh);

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

}  // namespace kdsm::body
