// glTF 2.0 skinned-character export (gltf_export.h). The model is assembled as tinygltf
// structures over one binary buffer and written by tinygltf as a .glb (its first buffer,
// without a uri, becomes the BIN chunk), inside io::write_atomically.
//
// Layout choices, for the spec (glTF 2.0 §3.6–3.7, §5) and for Blender's importer:
// node j is joint j, so skin.joints is 0..J−1 and JOINTS_n hold skeleton indices; the mesh
// node is the last node, at the scene root (a skinned mesh's own transform is ignored);
// every accessor has its own 4-byte-aligned buffer view, vertex data with target
// ARRAY_BUFFER, indices with ELEMENT_ARRAY_BUFFER, the rest (inverse bind matrices,
// animation samplers) with none.
#include "body/gltf_export.h"

#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "base/error.h"
#include "io/atomic_file.h"

namespace kdsm::body {
namespace {

[[noreturn]] void fail(ErrorKind kind, const std::filesystem::path& path, const std::string& why) {
  throw Error("gltf", kind, "cannot write " + path.string() + ": " + why);
}

// A rest transform as glTF TRS. `shear`: how far T·R·S is from it; `nonuniform`: how far S
// is from a multiple of the identity (an animated rotation R·q reproduces rest_local ·
// rot(q) only for a uniform S). Both relative to the size of the linear part.
struct Trs {
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Quaterniond r = Eigen::Quaterniond::Identity();
  Eigen::Vector3d s = Eigen::Vector3d::Ones();
  bool has_rotation = false, has_scale = false;
  double shear = 0.0, nonuniform = 0.0;
};

// TRS reproducing a rest transform to double round-off: written as TRS, else as a matrix.
constexpr double kExactTrs = 1e-9;
// Imported rigs carry float noise (a "uniform" scale of (1, 0.99999994, 1)); composing an
// animated rotation with a scale this close to uniform errs far below the float the
// rotations are written in, so an animated joint may be this far from TRS.
constexpr double kAnimatedTrs = 1e-6;

Trs decompose(const Eigen::Affine3d& a) {
  Trs x;
  x.t = a.translation();
  const Eigen::Matrix3d linear = a.linear();
  if (linear == Eigen::Matrix3d::Identity()) return x;  // the common case: an offset
  Eigen::Matrix3d rotation, scaling;
  a.computeRotationScaling(&rotation, &scaling);
  x.r = Eigen::Quaterniond(rotation).normalized();
  x.has_rotation = true;
  const double size = std::max(1e-300, linear.cwiseAbs().maxCoeff());
  x.s = scaling.diagonal();
  x.has_scale = (x.s - Eigen::Vector3d::Ones()).cwiseAbs().maxCoeff() > 1e-12;
  if (!x.has_scale) x.s = Eigen::Vector3d::Ones();
  const Eigen::Matrix3d back = x.r.toRotationMatrix() * x.s.asDiagonal();
  x.shear = (back - linear).cwiseAbs().maxCoeff() / size;
  x.nonuniform = (x.s.array() - x.s.x()).abs().maxCoeff() / size;
  return x;
}

class Exporter {
 public:
  Exporter(const std::filesystem::path& path, const Body& body) : path_(path), body_(body) {}

  tinygltf::Model run();

 private:
  [[noreturn]] void bad(const std::string& why) const { fail(ErrorKind::kInput, path_, why); }

  void validate() const;
  void add_nodes();
  void add_skin();
  void add_mesh();
  void add_animation(const Animation& animation);

  // Appends `bytes` to the buffer in a new 4-byte-aligned view; returns the view.
  int add_view(const void* data, size_t bytes, int target);
  int add_accessor(const void* data, size_t bytes, int target, int component, int type,
                   size_t count, std::vector<double> min = {}, std::vector<double> max = {});

  std::filesystem::path path_;
  const Body& body_;
  tinygltf::Model model_;
  std::vector<Trs> rest_;  // per joint
};

void Exporter::validate() const {
  validate_skeleton(body_.skeleton);
  const size_t nj = body_.skeleton.size();
  if (nj > size_t(std::numeric_limits<uint16_t>::max()) + 1) {
    fail(ErrorKind::kUnsupported, path_,
         std::to_string(nj) + " joints; JOINTS_n as unsigned short hold at most 65536");
  }
  const BodyMesh& m = body_.mesh;
  if (m.vertices.empty() || m.vertices.size() % 3 != 0)
    bad("the mesh has no vertices or a partial one");
  if (m.triangles.empty() || m.triangles.size() % 3 != 0)
    bad("the mesh has no triangles or a partial one");
  const size_t nv = m.num_vertices();
  if (m.joints.size() != nv * kBodyInfluences || m.weights.size() != nv * kBodyInfluences) {
    bad("joints/weights are not #V×" + std::to_string(kBodyInfluences));
  }
  for (float x : m.vertices) {
    if (!std::isfinite(x)) bad("a vertex position is not finite");
  }
  for (uint32_t i : m.triangles) {
    if (i >= nv)
      bad("triangle index " + std::to_string(i) + " past the " + std::to_string(nv) + " vertices");
  }
  for (size_t k = 0; k < m.joints.size(); ++k) {
    if (m.joints[k] >= nj)
      bad("vertex " + std::to_string(k / kBodyInfluences) + " names joint " +
          std::to_string(m.joints[k]));
    if (!(m.weights[k] >= 0.0f) || !std::isfinite(m.weights[k]))
      bad("vertex " + std::to_string(k / kBodyInfluences) + " has a bad weight");
  }
  for (const Animation& a : body_.animations) {
    if (a.times.size() != a.frames.size())
      bad("animation " + a.name + " has " + std::to_string(a.times.size()) + " times for " +
          std::to_string(a.frames.size()) + " frames");
    for (size_t k = 0; k < a.frames.size(); ++k) {
      const Pose& p = a.frames[k];
      if (p.local_rotations.size() != nj)
        bad("animation " + a.name + ": frame " + std::to_string(k) + " has " +
            std::to_string(p.local_rotations.size()) + " rotations for " + std::to_string(nj) +
            " joints");
      if (!p.root_translation.allFinite())
        bad("animation " + a.name + ": frame " + std::to_string(k) +
            " has a non-finite root translation");
      for (const Eigen::Quaterniond& q : p.local_rotations) {
        if (!q.coeffs().allFinite() || q.norm() < 1e-12)
          bad("animation " + a.name + ": frame " + std::to_string(k) + " has a bad rotation");
      }
      // Times go out as float; the spec wants them strictly increasing there too.
      if (!std::isfinite(a.times[k]) || (k > 0 && !(float(a.times[k]) > float(a.times[k - 1])))) {
        bad("animation " + a.name +
            ": frame times are not finite and strictly increasing (as float)");
      }
    }
  }
}

int Exporter::add_view(const void* data, size_t bytes, int target) {
  std::vector<unsigned char>& buf = model_.buffers[0].data;
  buf.resize((buf.size() + 3) / 4 * 4, 0);
  tinygltf::BufferView view;
  view.buffer = 0;
  view.byteOffset = buf.size();
  view.byteLength = bytes;
  view.target = target;
  const auto* p = static_cast<const unsigned char*>(data);
  buf.insert(buf.end(), p, p + bytes);
  model_.bufferViews.push_back(view);
  return int(model_.bufferViews.size() - 1);
}

int Exporter::add_accessor(const void* data, size_t bytes, int target, int component, int type,
                           size_t count, std::vector<double> min, std::vector<double> max) {
  tinygltf::Accessor a;
  a.bufferView = add_view(data, bytes, target);
  a.byteOffset = 0;
  a.componentType = component;
  a.type = type;
  a.count = count;
  a.minValues = std::move(min);
  a.maxValues = std::move(max);
  model_.accessors.push_back(a);
  return int(model_.accessors.size() - 1);
}

void Exporter::add_nodes() {
  const Skeleton& s = body_.skeleton;
  for (size_t j = 0; j < s.size(); ++j) {
    const Trs& x = rest_[j];
    tinygltf::Node n;
    n.name = s.names[j];
    // Animated nodes must be TRS (glTF 2.0 §5.25); add_animation checks they are close.
    if (x.shear <= kExactTrs || !body_.animations.empty()) {
      if (x.t != Eigen::Vector3d::Zero()) n.translation = {x.t.x(), x.t.y(), x.t.z()};
      if (x.has_rotation) n.rotation = {x.r.x(), x.r.y(), x.r.z(), x.r.w()};
      if (x.has_scale) n.scale = {x.s.x(), x.s.y(), x.s.z()};
    } else {
      const Eigen::Matrix4d m = s.rest_local[j].matrix();
      for (int c = 0; c < 4; ++c) {
        for (int r = 0; r < 4; ++r) n.matrix.push_back(m(r, c));  // column-major
      }
    }
    model_.nodes.push_back(n);
    if (s.parents[j] >= 0) model_.nodes[size_t(s.parents[j])].children.push_back(int(j));
  }
}

void Exporter::add_skin() {
  const Skeleton& s = body_.skeleton;
  const std::vector<Eigen::Affine3d> rest = global_transforms(s, Pose::rest(s));
  std::vector<float> ibm;
  ibm.reserve(s.size() * 16);
  for (const Eigen::Affine3d& g : rest) {
    Eigen::Matrix4d m = g.inverse(Eigen::Affine).matrix();
    m.row(3) << 0, 0, 0, 1;  // exactly, as the spec requires
    for (int c = 0; c < 4; ++c) {
      for (int r = 0; r < 4; ++r) ibm.push_back(float(m(r, c)));
    }
  }
  tinygltf::Skin skin;
  skin.name = "skeleton";
  for (size_t j = 0; j < s.size(); ++j) skin.joints.push_back(int(j));
  if (std::count(s.parents.begin(), s.parents.end(), -1) == 1) skin.skeleton = 0;
  skin.inverseBindMatrices =
      add_accessor(ibm.data(), ibm.size() * sizeof(float), 0, TINYGLTF_COMPONENT_TYPE_FLOAT,
                   TINYGLTF_TYPE_MAT4, s.size());
  model_.skins.push_back(skin);
}

void Exporter::add_mesh() {
  const BodyMesh& m = body_.mesh;
  const size_t nv = m.num_vertices();
  std::vector<double> lo(3, INFINITY), hi(3, -INFINITY);
  for (size_t v = 0; v < nv; ++v) {
    for (size_t c = 0; c < 3; ++c) {
      lo[c] = std::min(lo[c], double(m.vertices[3 * v + c]));
      hi[c] = std::max(hi[c], double(m.vertices[3 * v + c]));
    }
  }
  // Area-weighted vertex normals: the sum of the unnormalised face normals (twice the
  // area times the unit normal) around each vertex. A vertex on no face, or where they
  // cancel, gets +Y: the spec wants unit normals everywhere.
  std::vector<Eigen::Vector3d> sum(nv, Eigen::Vector3d::Zero());
  auto at = [&](uint32_t i) {
    return Eigen::Map<const Eigen::Vector3f>(&m.vertices[3 * size_t(i)]).cast<double>().eval();
  };
  for (size_t f = 0; f < m.num_triangles(); ++f) {
    const uint32_t a = m.triangles[3 * f], b = m.triangles[3 * f + 1], c = m.triangles[3 * f + 2];
    const Eigen::Vector3d n = (at(b) - at(a)).cross(at(c) - at(a));
    sum[a] += n;
    sum[b] += n;
    sum[c] += n;
  }
  std::vector<float> normals(3 * nv);
  for (size_t v = 0; v < nv; ++v) {
    const double len = sum[v].norm();
    const Eigen::Vector3d n =
        len > 1e-300 ? Eigen::Vector3d(sum[v] / len) : Eigen::Vector3d::UnitY();
    for (size_t c = 0; c < 3; ++c) normals[3 * v + c] = float(n[Eigen::Index(c)]);
  }
  // The 8 influence slots as two sets of 4.
  std::vector<uint16_t> joints[2];
  std::vector<float> weights[2];
  for (size_t v = 0; v < nv; ++v) {
    for (uint32_t k = 0; k < kBodyInfluences; ++k) {
      joints[k / 4].push_back(uint16_t(m.joints[v * kBodyInfluences + k]));
      weights[k / 4].push_back(m.weights[v * kBodyInfluences + k]);
    }
  }

  const std::string name = body_.pieces.size() == 1 ? body_.pieces[0].name : "body";
  tinygltf::Primitive prim;
  prim.mode = TINYGLTF_MODE_TRIANGLES;
  prim.attributes["POSITION"] = add_accessor(
      m.vertices.data(), m.vertices.size() * sizeof(float), TINYGLTF_TARGET_ARRAY_BUFFER,
      TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, nv, lo, hi);
  prim.attributes["NORMAL"] =
      add_accessor(normals.data(), normals.size() * sizeof(float), TINYGLTF_TARGET_ARRAY_BUFFER,
                   TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, nv);
  if (m.texcoords.size() == 2 * nv) {
    prim.attributes["TEXCOORD_0"] =
        add_accessor(m.texcoords.data(), m.texcoords.size() * sizeof(float), TINYGLTF_TARGET_ARRAY_BUFFER,
                     TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC2, nv);
  }
  for (int set = 0; set < 2; ++set) {
    prim.attributes["JOINTS_" + std::to_string(set)] = add_accessor(
        joints[set].data(), joints[set].size() * sizeof(uint16_t), TINYGLTF_TARGET_ARRAY_BUFFER,
        TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, TINYGLTF_TYPE_VEC4, nv);
    prim.attributes["WEIGHTS_" + std::to_string(set)] = add_accessor(
        weights[set].data(), weights[set].size() * sizeof(float), TINYGLTF_TARGET_ARRAY_BUFFER,
        TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC4, nv);
  }
  prim.indices =
      add_accessor(m.triangles.data(), m.triangles.size() * sizeof(uint32_t),
                   TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT,
                   TINYGLTF_TYPE_SCALAR, m.triangles.size());
  tinygltf::Mesh mesh;
  mesh.name = name;
  mesh.primitives.push_back(prim);
  model_.meshes.push_back(mesh);

  tinygltf::Node node;
  node.name = name;
  node.mesh = 0;
  node.skin = 0;
  model_.nodes.push_back(node);
}

void Exporter::add_animation(const Animation& a) {
  if (a.frames.empty()) return;
  const Skeleton& s = body_.skeleton;
  for (size_t j = 0; j < s.size(); ++j) {
    if (rest_[j].shear > kAnimatedTrs || rest_[j].nonuniform > kAnimatedTrs) {
      fail(ErrorKind::kUnsupported, path_,
           "joint " + s.names[j] +
               " is animated but its rest transform is not translation · "
               "rotation · uniform scale");
    }
  }
  tinygltf::Animation out;
  out.name = a.name;
  std::vector<float> times(a.times.begin(), a.times.end());
  const int input = add_accessor(times.data(), times.size() * sizeof(float), 0,
                                 TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_SCALAR, times.size(),
                                 {double(times.front())}, {double(times.back())});
  auto channel = [&](size_t joint, const char* target, const std::vector<float>& values, int type) {
    tinygltf::AnimationSampler sampler;
    sampler.input = input;
    sampler.output = add_accessor(values.data(), values.size() * sizeof(float), 0,
                                  TINYGLTF_COMPONENT_TYPE_FLOAT, type, times.size());
    sampler.interpolation = "LINEAR";
    out.samplers.push_back(sampler);
    tinygltf::AnimationChannel ch;
    ch.sampler = int(out.samplers.size() - 1);
    ch.target_node = int(joint);
    ch.target_path = target;
    out.channels.push_back(ch);
  };
  for (size_t j = 0; j < s.size(); ++j) {
    // The node's rotation replaces R in T·R·S: R·q gives rest_local · rot(q) for a uniform S.
    std::vector<float> rotation;
    Eigen::Quaterniond previous = rest_[j].r;
    for (const Pose& p : a.frames) {
      Eigen::Quaterniond q = (rest_[j].r * p.local_rotations[j].normalized()).normalized();
      if (previous.dot(q) < 0.0) q.coeffs() = -q.coeffs();  // the short way between keys
      previous = q;
      rotation.insert(rotation.end(), {float(q.x()), float(q.y()), float(q.z()), float(q.w())});
    }
    channel(j, "rotation", rotation, TINYGLTF_TYPE_VEC4);
    if (s.parents[j] < 0) {
      // Roots sit at the scene root: translate(t) · T · R · S has translation t + T.
      std::vector<float> translation;
      for (const Pose& p : a.frames) {
        const Eigen::Vector3d t = rest_[j].t + p.root_translation;
        translation.insert(translation.end(), {float(t.x()), float(t.y()), float(t.z())});
      }
      channel(j, "translation", translation, TINYGLTF_TYPE_VEC3);
    }
  }
  model_.animations.push_back(out);
}

tinygltf::Model Exporter::run() {
  validate();
  model_.asset.version = "2.0";
  model_.asset.generator = "kdsm";
  model_.buffers.emplace_back();
  for (const Eigen::Affine3d& a : body_.skeleton.rest_local) rest_.push_back(decompose(a));
  add_nodes();
  add_skin();
  add_mesh();
  for (const Animation& a : body_.animations) add_animation(a);
  tinygltf::Scene scene;
  for (size_t j = 0; j < body_.skeleton.size(); ++j) {
    if (body_.skeleton.parents[j] < 0) scene.nodes.push_back(int(j));
  }
  scene.nodes.push_back(int(model_.nodes.size() - 1));  // the mesh node
  model_.scenes.push_back(scene);
  model_.defaultScene = 0;
  return std::move(model_);
}

}  // namespace

void write_glb(const std::filesystem::path& path, const Body& body) {
  const tinygltf::Model model = Exporter(path, body).run();
  try {
    io::write_atomically(path, [&](std::ostream& out) {
      tinygltf::TinyGLTF writer;
      if (!writer.WriteGltfSceneToStream(&model, out, /*prettyPrint=*/false,
                                         /*writeBinary=*/true)) {
        fail(ErrorKind::kIo, path, "tinygltf could not serialise the model");
      }
    });
  } catch (const Error& e) {
    if (e.stage() != "io") throw;
    throw Error("gltf", e.kind(), e.message());  // the message already names the file
  }
}

}  // namespace kdsm::body
