// The sample T-shirt (tshirt.h).
#include "sample/tshirt.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <cstdio>
#include <map>
#include <numeric>
#include <unistd.h>

#include "base/error.h"
#include "io/atomic_file.h"
#include "levelset/level_set.h"
#include "levelset/marching_tets.h"
#include "mesh/topology.h"

namespace kdsm::sample {
namespace {

Eigen::Vector3d vertex(const std::vector<float>& v, uint32_t i) {
  return Eigen::Map<const Eigen::Vector3f>(&v[3 * size_t(i)]).cast<double>();
}

Eigen::Vector3d joint_position(const body::Body& body, const std::vector<Eigen::Affine3d>& g,
                               const char* name) {
  for (size_t j = 0; j < body.skeleton.size(); ++j) {
    if (body::bare_joint_name(body.skeleton.names[j]) == name) return g[j].translation();
  }
  throw Error("cloth", ErrorKind::kInput,
              body.source + ": the T-shirt needs a joint named " + std::string(name));
}

// Keeps the part of `mesh` where keep(v) ≥ 0: triangles split exactly along the crossing
// of each mesh edge (shared by both triangles of the edge, so no T-junctions).
void clip(std::vector<float>& vertices, std::vector<uint32_t>& triangles, std::vector<double>& keep) {
  std::map<std::pair<uint32_t, uint32_t>, uint32_t> cut;
  auto crossing = [&](uint32_t a, uint32_t b) {
    const auto key = std::minmax(a, b);
    auto [it, inserted] = cut.try_emplace({key.first, key.second}, uint32_t(vertices.size() / 3));
    if (inserted) {
      const double t = keep[a] / (keep[a] - keep[b]);
      const Eigen::Vector3d p = vertex(vertices, a) + t * (vertex(vertices, b) - vertex(vertices, a));
      for (int c = 0; c < 3; ++c) vertices.push_back(float(p[c]));
      keep.push_back(0.0);
    }
    return it->second;
  };
  std::vector<uint32_t> out;
  for (size_t f = 0; f < triangles.size(); f += 3) {
    const uint32_t v[3] = {triangles[f], triangles[f + 1], triangles[f + 2]};
    int n_in = 0;
    for (uint32_t x : v) n_in += keep[x] >= 0;
    if (n_in == 3) {
      out.insert(out.end(), v, v + 3);
      continue;
    }
    if (n_in == 0) continue;
    // Rotate so the polygon walk starts at a kept vertex; walk the edges keeping the
    // kept side and adding crossings (Sutherland–Hodgman on one triangle).
    std::vector<uint32_t> poly;
    for (int e = 0; e < 3; ++e) {
      const uint32_t a = v[e], b = v[(e + 1) % 3];
      if (keep[a] >= 0) poly.push_back(a);
      if ((keep[a] > 0 && keep[b] < 0) || (keep[a] < 0 && keep[b] > 0)) poly.push_back(crossing(a, b));
    }
    for (size_t i = 1; i + 1 < poly.size(); ++i) out.insert(out.end(), {poly[0], poly[i], poly[i + 1]});
  }
  triangles = std::move(out);
}

// Keeps the connected piece with the most triangles and drops unused vertices.
void largest_piece(std::vector<float>& vertices, std::vector<uint32_t>& triangles) {
  const size_t nv = vertices.size() / 3;
  std::vector<uint32_t> parent(nv);
  std::iota(parent.begin(), parent.end(), 0u);
  auto find = [&](uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (size_t f = 0; f < triangles.size(); f += 3) {
    for (int e = 1; e < 3; ++e) parent[find(triangles[f + size_t(e)])] = find(triangles[f]);
  }
  std::map<uint32_t, size_t> size;
  for (size_t f = 0; f < triangles.size(); f += 3) ++size[find(triangles[f])];
  uint32_t best = 0;
  size_t best_size = 0;
  for (const auto& [root, n] : size) {
    if (n > best_size) {
      best = root;
      best_size = n;
    }
  }
  std::vector<uint32_t> remap(nv, UINT32_MAX), kept;
  std::vector<float> new_vertices;
  for (size_t f = 0; f < triangles.size(); f += 3) {
    if (find(triangles[f]) != best) continue;
    for (int c = 0; c < 3; ++c) {
      uint32_t& r = remap[triangles[f + size_t(c)]];
      if (r == UINT32_MAX) {
        r = uint32_t(new_vertices.size() / 3);
        const float* p = &vertices[3 * size_t(triangles[f + size_t(c)])];
        new_vertices.insert(new_vertices.end(), p, p + 3);
      }
      kept.push_back(r);
    }
  }
  vertices = std::move(new_vertices);
  triangles = std::move(kept);
}

// One pass of Delaunay edge flips over interior edges: an edge whose two opposite angles
// sum to more than 180° is flipped, unless the flip would fold the surface (the new
// triangles' normals must stay within 30° of the old ones) or duplicate an edge. Returns
// the number of flips.
size_t flip_pass(const std::vector<float>& vertices, std::vector<uint32_t>& triangles) {
  // The pass reads the connectivity before it: a flip touches its two triangles, which no
  // later flip of the pass may use, and no flip may make an edge the pass began with.
  const mesh::Topology topology(triangles, vertices.size() / 3, "cloth", "the sample shirt");
  std::vector<char> touched(triangles.size() / 3, 0);
  size_t flips = 0;
  auto normal = [&](uint32_t a, uint32_t b, uint32_t c) {
    return (vertex(vertices, b) - vertex(vertices, a)).cross(vertex(vertices, c) - vertex(vertices, a));
  };
  auto angle_at = [&](uint32_t apex, uint32_t a, uint32_t b) {
    const Eigen::Vector3d u = (vertex(vertices, a) - vertex(vertices, apex)).normalized();
    const Eigen::Vector3d w = (vertex(vertices, b) - vertex(vertices, apex)).normalized();
    return std::acos(std::clamp(u.dot(w), -1.0, 1.0));
  };
  for (const mesh::Edge& e : topology.edges()) {
    if (e.boundary() || touched[e.face[0]] || touched[e.face[1]]) continue;
    const uint32_t a = e.a, b = e.b, c = e.opposite[0], d = e.opposite[1];
    const size_t f0 = e.face[0], f1 = e.face[1];
    if (c == d || topology.has_edge(c, d)) continue;
    if (angle_at(c, a, b) + angle_at(d, a, b) <= M_PI + 1e-9) continue;
    // Keep each triangle's orientation: find a→b order in f0.
    uint32_t p = a, q = b;
    for (int k = 0; k < 3; ++k) {
      if (triangles[3 * f0 + size_t(k)] == b && triangles[3 * f0 + size_t((k + 1) % 3)] == a) std::swap(p, q);
    }
    // f0 = (p, q, c), f1 = (q, p, d) → (c, d, q)? New: (p, d, c) and (q, c, d).
    const Eigen::Vector3d n_old = (normal(p, q, c).normalized() + normal(q, p, d).normalized()).normalized();
    const Eigen::Vector3d n0 = normal(p, d, c), n1 = normal(q, c, d);
    if (n0.norm() < 1e-15 || n1.norm() < 1e-15) continue;
    if (n0.normalized().dot(n_old) < 0.866 || n1.normalized().dot(n_old) < 0.866) continue;
    triangles[3 * f0] = p, triangles[3 * f0 + 1] = d, triangles[3 * f0 + 2] = c;
    triangles[3 * f1] = q, triangles[3 * f1 + 1] = c, triangles[3 * f1 + 2] = d;
    touched[f0] = touched[f1] = 1;
    ++flips;
  }
  return flips;
}

}  // namespace

Tshirt make_tshirt(const TshirtConfig& config, const body::Body& body) {
  if (!(config.offset > 0 && config.offset < 0.1) || !(config.spacing >= 0.004 && config.spacing <= 0.05)) {
    throw Error("cloth", ErrorKind::kUsage, "T-shirt offset must be in (0, 10) cm and spacing 0.4–5 cm");
  }
  if (!(config.hem_ease >= 0 && config.hem_ease <= 0.1) || !(config.sleeve_ease >= 0 && config.sleeve_ease <= 0.1)) {
    throw Error("cloth", ErrorKind::kUsage, "T-shirt ease must be in [0, 10] cm");
  }
  const std::vector<Eigen::Affine3d> g = body::global_transforms(body.skeleton, body::Pose::rest(body.skeleton));
  const Eigen::Vector3d hips = joint_position(body, g, "Hips"), neck = joint_position(body, g, "Neck"),
                        head = joint_position(body, g, "Head");
  const Eigen::Vector3d arm[2] = {joint_position(body, g, "LeftArm"), joint_position(body, g, "RightArm")};
  const Eigen::Vector3d fore[2] = {joint_position(body, g, "LeftForeArm"), joint_position(body, g, "RightForeArm")};

  // The distance o(x) with its ease (tshirt.h).
  const Eigen::Vector3d up = (neck - hips).normalized();
  const double shoulder_height = 0.5 * (arm[0] + arm[1]).dot(up), waist = (hips - config.waist_drop * up).dot(up);
  Eigen::Vector3d sleeve_point[2], sleeve_dir[2];
  double sleeve_length[2];
  for (int side = 0; side < 2; ++side) {
    sleeve_dir[side] = (fore[side] - arm[side]).normalized();
    sleeve_point[side] = arm[side] + config.sleeve_fraction * (fore[side] - arm[side]);
    sleeve_length[side] = std::max(1e-6, config.sleeve_fraction * (fore[side] - arm[side]).norm());
  }
  auto smooth = [](double t) {
    t = std::clamp(t, 0.0, 1.0);
    return t * t * (3 - 2 * t);
  };
  auto distance_at = [&](const Eigen::Vector3d& p) {
    double ease = config.hem_ease * smooth((shoulder_height - p.dot(up)) / std::max(1e-6, shoulder_height - waist));
    for (int side = 0; side < 2; ++side) {
      ease = std::max(ease, config.sleeve_ease * smooth(sleeve_dir[side].dot(p - arm[side]) / sleeve_length[side]));
    }
    return config.offset + ease;
  };

  levelset::LevelSetConfig lc;
  lc.spacing = config.spacing;
  lc.thickness = config.offset + std::max(config.hem_ease, config.sleeve_ease);
  lc.margin = 2 * config.spacing;
  const levelset::LevelSet ls = levelset::run_level_set(lc, body);
  levelset::Grid3 grid = ls.phi;
  for (int k = 0; k < grid.dims.z(); ++k) {
    for (int j = 0; j < grid.dims.y(); ++j) {
      for (int i = 0; i < grid.dims.x(); ++i) {
        float& v = grid.values[grid.index(i, j, k)];
        const bool face = i == 0 || j == 0 || k == 0 || i + 1 == grid.dims.x() ||
                          j + 1 == grid.dims.y() || k + 1 == grid.dims.z();
        v = face ? std::max(1e-3f, std::abs(v)) : float(v - distance_at(grid.node(i, j, k)));
      }
    }
  }
  levelset::Surface s = levelset::marching_tets(grid, 0.1);

  // Cuts: the waist plane, a sphere around the head through the neck cut point (it opens
  // the neck without touching the shoulders), and the two sleeve planes.
  const Eigen::Vector3d neck_cut = neck - config.neck_drop * up;
  const double neck_radius = (head - neck_cut).norm();
  std::vector<double> keep(s.vertices.size() / 3);
  const double snap = 0.25 * config.spacing;
  for (size_t v = 0; v < keep.size(); ++v) {
    const Eigen::Vector3d p = vertex(s.vertices, uint32_t(v));
    double k = std::min(p.dot(up) - waist, (p - head).norm() - neck_radius);
    for (int side = 0; side < 2; ++side) k = std::min(k, sleeve_dir[side].dot(sleeve_point[side] - p));
    keep[v] = std::abs(k) < snap ? 0.0 : k;  // near-vertex cuts end on the vertex: no slivers
  }
  clip(s.vertices, s.triangles, keep);
  largest_piece(s.vertices, s.triangles);

  // The boundary (edges of one triangle; flips keep them).
  const size_t nv = s.vertices.size() / 3;
  auto topology = [&] { return mesh::Topology(s.triangles, nv, "cloth", "the sample shirt"); };
  const std::vector<uint8_t> on_boundary = topology().boundary_vertices();

  // Relax interior vertices tangentially and pull them back onto {φ = o(x)}, with
  // Delaunay edge flips between rounds.
  auto project = [&](Eigen::Vector3d p) {
    for (int step = 0; step < 3; ++step) {
      const double h = 0.25 * config.spacing;
      Eigen::Vector3d grad;
      for (int c = 0; c < 3; ++c) {
        Eigen::Vector3d d = Eigen::Vector3d::Zero();
        d[c] = h;
        grad[c] = (ls.phi.sample(p + d) - distance_at(p + d) - ls.phi.sample(p - d) + distance_at(p - d)) / (2 * h);
      }
      if (grad.squaredNorm() < 1e-12) break;
      p -= (ls.phi.sample(p) - distance_at(p)) * grad / grad.squaredNorm();
    }
    return p;
  };
  for (int it = 0; it < config.relax_iterations; ++it) {
    for (int pass = 0; pass < 4 && flip_pass(s.vertices, s.triangles) > 0; ++pass) {
    }
    const std::vector<std::vector<uint32_t>> neighbours = topology().neighbours();
    std::vector<float> next = s.vertices;
    for (size_t v = 0; v < nv; ++v) {
      if (neighbours[v].empty()) continue;
      // Boundary vertices stay where the cut put them (relaxing them along the loop
      // thinned the triangles beside them: min angle 9.6° → 3.3°).
      if (on_boundary[v]) continue;
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      for (uint32_t u : neighbours[v]) mean += vertex(s.vertices, u);
      mean /= double(neighbours[v].size());
      const Eigen::Vector3d p = project(vertex(s.vertices, uint32_t(v)) + 0.5 * (mean - vertex(s.vertices, uint32_t(v))));
      for (int c = 0; c < 3; ++c) next[3 * v + size_t(c)] = float(p[c]);
    }
    s.vertices = std::move(next);
  }
  Tshirt out;
  out.boundary_loops = topology().boundary_loops();
  out.vertices = std::move(s.vertices);
  out.triangles = std::move(s.triangles);
  return out;
}


namespace {

// Bumped whenever make_tshirt's output changes for the same inputs.
constexpr uint32_t kShirtCacheVersion = 3;  // 2: ease; 3: loops run as the triangles do

struct Fnv {
  uint64_t h = 1469598103934665603ull;
  void bytes(const void* p, size_t n) {
    for (size_t i = 0; i < n; ++i) {
      h ^= static_cast<const unsigned char*>(p)[i];
      h *= 1099511628211ull;
    }
  }
  template <class T>
  void value(const T& v) { bytes(&v, sizeof v); }
  template <class T>
  void array(const std::vector<T>& v) {
    value(uint64_t(v.size()));
    bytes(v.data(), v.size() * sizeof(T));
  }
  void text(const std::string& s) {
    value(uint64_t(s.size()));
    bytes(s.data(), s.size());
  }
};

uint64_t shirt_key(const TshirtConfig& c, const body::Body& body) {
  Fnv f;
  f.value(kShirtCacheVersion);
  for (double v : {c.offset, c.spacing, c.neck_drop, c.waist_drop, c.sleeve_fraction, c.hem_ease, c.sleeve_ease}) f.value(v);
  f.value(c.relax_iterations);
  f.array(body.mesh.vertices);
  f.array(body.mesh.triangles);
  f.value(uint64_t(body.pieces.size()));
  for (const body::BodyPiece& p : body.pieces) {
    f.text(p.name);
    for (uint32_t v : {p.first_vertex, p.num_vertices, p.first_triangle, p.num_triangles}) f.value(v);
  }
  f.value(uint64_t(body.skeleton.size()));
  for (size_t j = 0; j < body.skeleton.size(); ++j) {
    f.text(body.skeleton.names[j]);
    f.value(body.skeleton.parents[j]);
    const Eigen::Matrix4d m = body.skeleton.rest_local[j].matrix();
    f.bytes(m.data(), sizeof(double) * 16);
  }
  return f.h;
}

// The payload: key, then each array as u64 count + raw values; the file: "KDSMSHRT",
// payload, u64 FNV-1a of the payload.
std::string shirt_payload(uint64_t key, const Tshirt& t) {
  std::string out;
  auto put = [&](const void* p, size_t n) { out.append(static_cast<const char*>(p), n); };
  auto put_array = [&](const auto& v) {
    const uint64_t n = v.size();
    put(&n, 8);
    put(v.data(), v.size() * sizeof(v[0]));
  };
  put(&key, 8);
  put_array(t.vertices);
  put_array(t.triangles);
  const uint64_t loops = t.boundary_loops.size();
  put(&loops, 8);
  for (const auto& l : t.boundary_loops) put_array(l);
  return out;
}

// The cached shirt, or false when the file is missing, damaged or of another key.
bool read_cached_shirt(const std::filesystem::path& path, uint64_t key, Tshirt& t) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  const std::string file((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (file.size() < 24 || file.compare(0, 8, "KDSMSHRT") != 0) return false;
  const std::string payload = file.substr(8, file.size() - 16);
  Fnv f;
  f.bytes(payload.data(), payload.size());
  uint64_t sum = 0;
  std::memcpy(&sum, file.data() + file.size() - 8, 8);
  if (sum != f.h) return false;
  size_t at = 0;
  auto get = [&](void* p, size_t n) {
    if (payload.size() - at < n) return false;
    std::memcpy(p, payload.data() + at, n);
    at += n;
    return true;
  };
  auto get_array = [&](auto& v) {
    uint64_t n = 0;
    if (!get(&n, 8) || n > (payload.size() - at) / sizeof(v[0])) return false;
    v.resize(n);
    return get(v.data(), n * sizeof(v[0]));
  };
  uint64_t stored = 0, loops = 0;
  if (!get(&stored, 8) || stored != key || !get_array(t.vertices) || !get_array(t.triangles) || !get(&loops, 8) ||
      loops > 64) {
    return false;
  }
  t.boundary_loops.resize(loops);
  for (auto& l : t.boundary_loops) {
    if (!get_array(l)) return false;
  }
  return at == payload.size();
}

}  // namespace

Tshirt make_tshirt_cached(const TshirtConfig& config, const body::Body& body, const std::string& cache_dir) {
  if (cache_dir.empty()) return make_tshirt(config, body);
  const uint64_t key = shirt_key(config, body);
  char name[40];
  std::snprintf(name, sizeof name, "tshirt-%016llx.bin", static_cast<unsigned long long>(key));
  const std::filesystem::path path = std::filesystem::path(cache_dir) / name;
  Tshirt t;
  if (read_cached_shirt(path, key, t)) return t;
  t = make_tshirt(config, body);
  // A cache that cannot be written is no error: the shirt is made either way.
  std::error_code ec;
  std::filesystem::create_directories(cache_dir, ec);
  const std::filesystem::path part = path.string() + ".part." + std::to_string(::getpid());
  {
    std::ofstream out(part, std::ios::binary);
    const std::string payload = shirt_payload(key, t);
    Fnv f;
    f.bytes(payload.data(), payload.size());
    out.write("KDSMSHRT", 8);
    out.write(payload.data(), std::streamsize(payload.size()));
    out.write(reinterpret_cast<const char*>(&f.h), 8);
    if (!out) {
      out.close();
      std::filesystem::remove(part, ec);
      return t;
    }
  }
  std::filesystem::rename(part, path, ec);
  if (ec) std::filesystem::remove(part, ec);
  return t;
}

std::string shirt_cache_dir() {
  const char* d = std::getenv("KDSM_CACHE_DIR");
  return d ? std::string(d) : std::string();
}

}  // namespace kdsm::sample
