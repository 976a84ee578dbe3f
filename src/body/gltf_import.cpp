// glTF 2.0 skinned-character import (gltf_import.h). tinygltf parses; this file checks
// every accessor against its buffer before reading it, so a malformed file is an error,
// never an out-of-bounds read.
#include "body/gltf_import.h"

#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <exception>
#include <map>
#include <numeric>
#include <set>

#include "base/error.h"
#include "base/text.h"

namespace kdsm::body {
namespace {

class Importer {
 public:
  explicit Importer(const std::filesystem::path& path) : path_(path) {}

  Body run();

 private:
  [[noreturn]] void bad(const std::string& what) const {
    throw Error("gltf", ErrorKind::kInput, path_.string() + ": " + what);
  }
  [[noreturn]] void unsupported(const std::string& what) const {
    throw Error("gltf", ErrorKind::kUnsupported, path_.string() + ": " + what);
  }

  void load();
  void compute_world(int node, const Eigen::Affine3d& parent);
  void build_skeleton();
  void add_primitive(const tinygltf::Mesh& mesh, const tinygltf::Primitive& primitive,
                     const tinygltf::Skin& skin, Body& body);
  void read_animation(const tinygltf::Animation& animation, Body& body);

  // Reads accessor `index` as `count × components` values (floats, or unsigned integers
  // converted to float; normalized integers scaled to [0, 1]).
  std::vector<double> read(int index, int components, const char* what) const;
  const tinygltf::Accessor& accessor(int index, const char* what) const;

  std::filesystem::path path_;
  tinygltf::Model model_;
  std::vector<Eigen::Affine3d> local_, world_;
  std::vector<int> parent_;           // node → parent node, -1 for scene roots
  std::vector<bool> in_scene_;
  std::map<int, int> joint_of_node_;  // node → skeleton joint
  std::vector<int> node_of_joint_;
  Skeleton skeleton_;
  bool uv_missing_ = false;  // a primitive without TEXCOORD_0: the body keeps no texcoords
};

Eigen::Affine3d node_transform(const tinygltf::Node& n) {
  Eigen::Affine3d t = Eigen::Affine3d::Identity();
  if (n.matrix.size() == 16) {
    Eigen::Matrix4d m;
    for (int c = 0; c < 4; ++c) {
      for (int r = 0; r < 4; ++r) m(r, c) = n.matrix[size_t(c * 4 + r)];  // column-major
    }
    t.matrix() = m;
    return t;
  }
  if (n.translation.size() == 3) {
    t.translate(Eigen::Vector3d(n.translation[0], n.translation[1], n.translation[2]));
  }
  if (n.rotation.size() == 4) {
    t.rotate(Eigen::Quaterniond(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2])
                 .normalized());
  }
  if (n.scale.size() == 3) t.scale(Eigen::Vector3d(n.scale[0], n.scale[1], n.scale[2]));
  return t;
}

void Importer::load() {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path_, ec)) {
    throw Error("gltf", ErrorKind::kIo, "cannot read " + path_.string() + ": no such file");
  }
  tinygltf::TinyGLTF loader;
  std::string err, warn;
  const std::string ext = path_.extension().string();
  const bool binary = ext == ".glb" || ext == ".GLB";
  if (!binary && ext != ".gltf" && ext != ".GLTF") bad("not a .glb or .gltf file");
  bool ok = false;
  try {
    ok = binary ? loader.LoadBinaryFromFile(&model_, &err, &warn, path_.string())
                : loader.LoadASCIIFromFile(&model_, &err, &warn, path_.string());
  } catch (const std::exception& e) {
    // tinygltf 2.7 reports most faults in err but throws on a few: a GLB buffer of
    // byteLength 0 beside a BIN chunk reaches data.at(0) (found by fuzz_gltf).
    ok = false;
    err = std::string("tinygltf stopped: ") + e.what();
  }
  if (!ok) {
    if (!err.empty() && err.back() == '\n') err.pop_back();
    bad("not a valid glTF 2.0 file (" + (err.empty() ? std::string("parse failed") : err) + ")");
  }
  for (const std::string& e : model_.extensionsRequired) {
    unsupported("requires the glTF extension " + e);
  }
}

const tinygltf::Accessor& Importer::accessor(int index, const char* what) const {
  if (index < 0 || size_t(index) >= model_.accessors.size()) {
    bad(std::string(what) + ": accessor " + std::to_string(index) + " does not exist");
  }
  return model_.accessors[size_t(index)];
}

std::vector<double> Importer::read(int index, int components, const char* what) const {
  const tinygltf::Accessor& a = accessor(index, what);
  const int have = tinygltf::GetNumComponentsInType(uint32_t(a.type));
  if (have != components) {
    bad(std::string(what) + " has " + std::to_string(have) + " components, expected " +
        std::to_string(components));
  }
  if (a.sparse.isSparse) unsupported(std::string(what) + " uses a sparse accessor");
  if (a.bufferView < 0 || size_t(a.bufferView) >= model_.bufferViews.size()) {
    bad(std::string(what) + " has no buffer view");
  }
  const tinygltf::BufferView& view = model_.bufferViews[size_t(a.bufferView)];
  if (view.buffer < 0 || size_t(view.buffer) >= model_.buffers.size()) {
    bad(std::string(what) + ": buffer view names a missing buffer");
  }
  const std::vector<unsigned char>& data = model_.buffers[size_t(view.buffer)].data;
  const int elem = tinygltf::GetComponentSizeInBytes(uint32_t(a.componentType));
  if (elem <= 0) bad(std::string(what) + " has an unknown component type");
  const size_t packed = size_t(elem) * size_t(components);
  const size_t stride = view.byteStride ? view.byteStride : packed;
  const size_t start = view.byteOffset + a.byteOffset;
  const size_t count = a.count;
  // The claimed count against the bytes there are, before anything is allocated and
  // without overflow: an accessor claiming 10¹² elements is refused here.
  if (view.byteOffset > data.size() || view.byteLength > data.size() - view.byteOffset) {
    bad(std::string(what) + ": its buffer view reaches past the end of its buffer (truncated file?)");
  }
  if (count > 0 && (a.byteOffset > view.byteLength || packed > view.byteLength - a.byteOffset ||
                    count - 1 > (view.byteLength - a.byteOffset - packed) / stride)) {
    bad(std::string(what) + " claims " + std::to_string(count) + " elements, more than its buffer view's " +
        std::to_string(view.byteLength) + " bytes hold (truncated file?)");
  }
  std::vector<double> out(count * size_t(components));
  for (size_t i = 0; i < count; ++i) {
    const unsigned char* p = data.data() + start + i * stride;
    for (int c = 0; c < components; ++c) {
      const unsigned char* q = p + size_t(c) * size_t(elem);
      double v = 0.0;
      switch (a.componentType) {
        case TINYGLTF_COMPONENT_TYPE_FLOAT: {
          float f;
          std::memcpy(&f, q, 4);
          v = f;
          break;
        }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
          v = a.normalized ? q[0] / 255.0 : q[0];
          break;
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
          uint16_t s;
          std::memcpy(&s, q, 2);
          v = a.normalized ? s / 65535.0 : s;
          break;
        }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
          uint32_t u;
          std::memcpy(&u, q, 4);
          v = u;
          break;
        }
        default:
          unsupported(std::string(what) + " has component type " +
                      std::to_string(a.componentType));
      }
      out[i * size_t(components) + size_t(c)] = v;
    }
  }
  return out;
}

void Importer::compute_world(int node, const Eigen::Affine3d& parent) {
  if (in_scene_[size_t(node)]) bad("node " + std::to_string(node) + " appears twice in the scene");
  in_scene_[size_t(node)] = true;
  world_[size_t(node)] = parent * local_[size_t(node)];
  for (int child : model_.nodes[size_t(node)].children) {
    if (child < 0 || size_t(child) >= model_.nodes.size()) bad("a node names a missing child");
    parent_[size_t(child)] = node;
    compute_world(child, world_[size_t(node)]);
  }
}

void Importer::build_skeleton() {
  const size_t n = model_.nodes.size();
  local_.resize(n);
  world_.assign(n, Eigen::Affine3d::Identity());
  parent_.assign(n, -1);
  in_scene_.assign(n, false);
  for (size_t i = 0; i < n; ++i) {
    local_[i] = node_transform(model_.nodes[i]);
    if (!local_[i].matrix().allFinite()) bad("node " + model_.nodes[i].name + " has a non-finite transform");
  }
  const int scene = model_.defaultScene >= 0 ? model_.defaultScene : 0;
  if (model_.scenes.empty()) bad("the file has no scene");
  if (size_t(scene) >= model_.scenes.size()) {
    bad("the default scene " + std::to_string(scene) + " does not exist (" + std::to_string(model_.scenes.size()) +
        " scenes)");
  }
  for (int root : model_.scenes[size_t(scene)].nodes) {
    if (root < 0 || size_t(root) >= n) bad("the scene names a missing node");
    compute_world(root, Eigen::Affine3d::Identity());
  }

  std::set<int> joint_nodes;
  for (const tinygltf::Skin& skin : model_.skins) {
    for (int j : skin.joints) {
      if (j < 0 || size_t(j) >= n || !in_scene_[size_t(j)]) bad("skin " + skin.name + " names a joint outside the scene");
      joint_nodes.insert(j);
    }
  }
  if (joint_nodes.empty()) bad("no skin: kdsm needs a skinned character");
  // Parents before children: order joints by depth, then by node index.
  auto depth = [&](int node) {
    int d = 0;
    for (int p = parent_[size_t(node)]; p >= 0; p = parent_[size_t(p)]) ++d;
    return d;
  };
  std::vector<int> order(joint_nodes.begin(), joint_nodes.end());
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return depth(a) < depth(b); });
  for (int node : order) {
    int parent_joint = -1;
    for (int p = parent_[size_t(node)]; p >= 0; p = parent_[size_t(p)]) {
      if (joint_of_node_.count(p)) {
        parent_joint = joint_of_node_[p];
        break;
      }
    }
    const Eigen::Affine3d parent_world =
        parent_joint < 0 ? Eigen::Affine3d::Identity() : world_[size_t(node_of_joint_[size_t(parent_joint)])];
    joint_of_node_[node] = int(node_of_joint_.size());
    node_of_joint_.push_back(node);
    std::string name = model_.nodes[size_t(node)].name;
    if (name.empty()) name = "node" + std::to_string(node);
    skeleton_.names.push_back(name);
    skeleton_.parents.push_back(parent_joint);
    skeleton_.rest_local.push_back(parent_world.inverse() * world_[size_t(node)]);
  }
  validate_skeleton(skeleton_);
}

void Importer::add_primitive(const tinygltf::Mesh& mesh, const tinygltf::Primitive& prim,
                             const tinygltf::Skin& skin, Body& body) {
  const std::string name = mesh.name.empty() ? "mesh" : mesh.name;
  if (prim.mode != TINYGLTF_MODE_TRIANGLES && prim.mode != -1) {
    unsupported("primitive of " + name + " has mode " + std::to_string(prim.mode) +
                "; only triangles are read");
  }
  auto attr = [&](const char* key) {
    auto it = prim.attributes.find(key);
    return it == prim.attributes.end() ? -1 : it->second;
  };
  if (attr("POSITION") < 0) bad(name + ": a primitive has no POSITION");
  if (attr("JOINTS_0") < 0 || attr("WEIGHTS_0") < 0) bad(name + ": a skinned primitive has no JOINTS_0/WEIGHTS_0");
  const std::vector<double> pos = read(attr("POSITION"), 3, "POSITION");
  const size_t nv = pos.size() / 3;
  std::vector<double> joints = read(attr("JOINTS_0"), 4, "JOINTS_0");
  std::vector<double> weights = read(attr("WEIGHTS_0"), 4, "WEIGHTS_0");
  int sets = 1;
  if (attr("JOINTS_2") >= 0 || attr("WEIGHTS_2") >= 0) {
    unsupported(name + ": more than 8 joint influences per vertex (JOINTS_2/WEIGHTS_2); kdsm reads at most 8");
  }
  if (attr("JOINTS_1") >= 0 && attr("WEIGHTS_1") >= 0) {
    const std::vector<double> j1 = read(attr("JOINTS_1"), 4, "JOINTS_1");
    const std::vector<double> w1 = read(attr("WEIGHTS_1"), 4, "WEIGHTS_1");
    if (j1.size() != nv * 4 || w1.size() != nv * 4) bad(name + ": JOINTS_1/WEIGHTS_1 counts differ from POSITION");
    std::vector<double> jj, ww;
    for (size_t v = 0; v < nv; ++v) {
      jj.insert(jj.end(), joints.begin() + 4 * v, joints.begin() + 4 * v + 4);
      jj.insert(jj.end(), j1.begin() + 4 * v, j1.begin() + 4 * v + 4);
      ww.insert(ww.end(), weights.begin() + 4 * v, weights.begin() + 4 * v + 4);
      ww.insert(ww.end(), w1.begin() + 4 * v, w1.begin() + 4 * v + 4);
    }
    joints = std::move(jj);
    weights = std::move(ww);
    sets = 2;
  }
  const size_t per = size_t(sets) * 4;
  if (attr("TEXCOORD_0") >= 0) {
    const std::vector<double> uv = read(attr("TEXCOORD_0"), 2, "TEXCOORD_0");
    if (uv.size() != nv * 2) bad(name + ": TEXCOORD_0 count differs from POSITION");
    for (size_t i = 0; i < uv.size(); ++i) {
      if (!std::isfinite(uv[i])) bad(name + ": TEXCOORD_0 of vertex " + std::to_string(i / 2) + " is not finite");
      body.mesh.texcoords.push_back(float(uv[i]));
    }
  } else {
    uv_missing_ = true;
  }
  if (joints.size() != nv * per || weights.size() != nv * per) bad(name + ": JOINTS/WEIGHTS counts differ from POSITION");

  // Bind-pose skinning matrices G_j(rest) · IBM_j of this skin's joints.
  std::vector<Eigen::Affine3d> bind(skin.joints.size(), Eigen::Affine3d::Identity());
  if (skin.inverseBindMatrices >= 0) {
    const std::vector<double> ibm = read(skin.inverseBindMatrices, 16, "inverseBindMatrices");
    if (ibm.size() != skin.joints.size() * 16) bad("skin " + skin.name + ": inverseBindMatrices count differs from its joints");
    for (size_t j = 0; j < skin.joints.size(); ++j) {
      Eigen::Matrix4d m;
      for (int c = 0; c < 4; ++c) {
        for (int r = 0; r < 4; ++r) m(r, c) = ibm[j * 16 + size_t(c * 4 + r)];
      }
      Eigen::Affine3d a;
      a.matrix() = m;
      bind[j] = world_[size_t(skin.joints[j])] * a;
    }
  } else {
    for (size_t j = 0; j < skin.joints.size(); ++j) bind[j] = world_[size_t(skin.joints[j])];
  }

  BodyPiece piece{name, uint32_t(body.mesh.num_vertices()), uint32_t(nv),
                  uint32_t(body.mesh.num_triangles()), 0};
  const uint32_t base = piece.first_vertex;
  for (size_t v = 0; v < nv; ++v) {
    std::vector<std::pair<double, uint32_t>> infl;
    for (size_t k = 0; k < per; ++k) {
      const double w = weights[v * per + k], joint = joints[v * per + k];
      if (!(w >= 0.0) || !std::isfinite(w)) bad(name + ": vertex " + std::to_string(v) + " has a bad weight");
      if (w == 0.0) continue;
      // Compared as a double first: a float JOINTS value past size_t's range would make
      // the conversion undefined (found by fuzz_gltf).
      if (!(joint >= 0.0 && joint < double(skin.joints.size()))) {
        bad(name + ": vertex " + std::to_string(v) + " names skin joint " + number_text(joint) + " of " +
            std::to_string(skin.joints.size()));
      }
      const auto j = size_t(joint);
      infl.emplace_back(w, uint32_t(j));
    }
    double sum = 0.0;
    for (const auto& [w, j] : infl) sum += w;
    if (sum < 1e-6) bad(name + ": vertex " + std::to_string(v) + " has no skin weight");
    std::stable_sort(infl.begin(), infl.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
    const Eigen::Vector3d p(pos[3 * v], pos[3 * v + 1], pos[3 * v + 2]);
    if (!p.allFinite()) bad(name + ": POSITION of vertex " + std::to_string(v) + " is not finite");
    Eigen::Vector3d rest = Eigen::Vector3d::Zero();
    for (const auto& [w, j] : infl) rest += (w / sum) * (bind[j] * p);
    for (int c = 0; c < 3; ++c) body.mesh.vertices.push_back(float(rest[c]));
    for (uint32_t k = 0; k < kBodyInfluences; ++k) {
      if (k < infl.size()) {
        body.mesh.joints.push_back(uint32_t(joint_of_node_.at(skin.joints[infl[k].second])));
        body.mesh.weights.push_back(float(infl[k].first / sum));
      } else {
        body.mesh.joints.push_back(0);
        body.mesh.weights.push_back(0.0f);
      }
    }
  }

  std::vector<double> idx;
  if (prim.indices >= 0) {
    idx = read(prim.indices, 1, "indices");
  } else {
    idx.resize(nv);
    std::iota(idx.begin(), idx.end(), 0.0);
  }
  if (idx.size() % 3 != 0) bad(name + ": index count " + std::to_string(idx.size()) + " is not a multiple of 3");
  for (double i : idx) {
    // (Negative and NaN too: a float accessor can hold them, and converting them is undefined.)
    if (!(i >= 0 && i < double(nv))) {
      bad(name + ": index " + number_text(i) + " is not one of its " + std::to_string(nv) + " vertices");
    }
    body.mesh.triangles.push_back(base + uint32_t(i));
  }
  piece.num_triangles = uint32_t(idx.size() / 3);
  body.pieces.push_back(piece);
}

// Linear interpolation of keyframed values at time t (rotations by slerp).
Eigen::VectorXd sample_channel(const std::vector<double>& times, const std::vector<double>& values,
                               int comps, bool cubic, const std::string& interpolation, double t,
                               bool rotation) {
  const size_t stride = size_t(comps) * (cubic ? 3 : 1);
  const size_t offset = cubic ? size_t(comps) : 0;  // CUBICSPLINE: (in-tangent, value, out-tangent)
  auto value = [&](size_t k) {
    return Eigen::Map<const Eigen::VectorXd>(values.data() + k * stride + offset, comps);
  };
  if (t <= times.front()) return value(0);
  if (t >= times.back()) return value(times.size() - 1);
  const size_t k = size_t(std::upper_bound(times.begin(), times.end(), t) - times.begin()) - 1;
  if (interpolation == "STEP") return value(k);
  const double u = (t - times[k]) / (times[k + 1] - times[k]);
  if (rotation) {
    const Eigen::Quaterniond a(value(k)[3], value(k)[0], value(k)[1], value(k)[2]);
    const Eigen::Quaterniond b(value(k + 1)[3], value(k + 1)[0], value(k + 1)[1], value(k + 1)[2]);
    const Eigen::Quaterniond q = a.normalized().slerp(u, b.normalized());
    Eigen::VectorXd out(4);
    out << q.x(), q.y(), q.z(), q.w();
    return out;
  }
  return (1.0 - u) * value(k) + u * value(k + 1);
}

void Importer::read_animation(const tinygltf::Animation& anim, Body& body) {
  struct Track {
    int joint;
    std::string path;
    std::vector<double> times, values;
    std::string interpolation;
  };
  std::vector<Track> tracks;
  std::set<double> all_times;
  for (const tinygltf::AnimationChannel& ch : anim.channels) {
    if (ch.sampler < 0 || size_t(ch.sampler) >= anim.samplers.size()) bad("animation " + anim.name + ": a channel names a missing sampler");
    auto it = joint_of_node_.find(ch.target_node);
    if (it == joint_of_node_.end()) continue;  // animates a non-joint node
    if (ch.target_path != "rotation" && ch.target_path != "translation") continue;
    const tinygltf::AnimationSampler& s = anim.samplers[size_t(ch.sampler)];
    Track tr{it->second, ch.target_path, read(s.input, 1, "animation input"), {}, s.interpolation};
    const int comps = ch.target_path == "rotation" ? 4 : 3;
    tr.values = read(s.output, comps, "animation output");
    const size_t keys = tr.times.size() * (s.interpolation == "CUBICSPLINE" ? 3 : 1);
    if (tr.times.empty() || tr.values.size() != keys * size_t(comps)) bad("animation " + anim.name + ": sampler input and output counts disagree");
    if (!std::is_sorted(tr.times.begin(), tr.times.end())) bad("animation " + anim.name + ": keyframe times are not increasing");
    all_times.insert(tr.times.begin(), tr.times.end());
    tracks.push_back(std::move(tr));
  }
  if (tracks.empty()) return;
  Animation out;
  out.name = anim.name.empty() ? "animation" + std::to_string(body.animations.size()) : anim.name;
  const size_t nj = skeleton_.size();
  for (double t : all_times) {
    // Local TRS of every joint at t: rest values, overridden by the animated channels.
    std::vector<Eigen::Quaterniond> rot(nj);
    std::vector<Eigen::Vector3d> trans(nj);
    for (size_t j = 0; j < nj; ++j) {
      const tinygltf::Node& n = model_.nodes[size_t(node_of_joint_[j])];
      rot[j] = n.rotation.size() == 4 ? Eigen::Quaterniond(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]).normalized()
                                      : Eigen::Quaterniond(local_[size_t(node_of_joint_[j])].rotation());
      trans[j] = local_[size_t(node_of_joint_[j])].translation();
    }
    std::vector<Eigen::Quaterniond> rest_rot = rot;
    std::vector<Eigen::Vector3d> rest_trans = trans;
    for (const Track& tr : tracks) {
      const bool is_rot = tr.path == "rotation";
      const Eigen::VectorXd v = sample_channel(tr.times, tr.values, is_rot ? 4 : 3,
                                               tr.interpolation == "CUBICSPLINE", tr.interpolation, t, is_rot);
      if (!v.allFinite()) bad("animation " + out.name + " has non-finite values");
      if (is_rot) {
        rot[size_t(tr.joint)] = Eigen::Quaterniond(v[3], v[0], v[1], v[2]).normalized();
      } else {
        trans[size_t(tr.joint)] = v.head<3>();
      }
    }
    Pose pose = Pose::rest(skeleton_);
    for (size_t j = 0; j < nj; ++j) {
      pose.local_rotations[j] = (rest_rot[j].inverse() * rot[j]).normalized();
      if (skeleton_.parents[j] < 0) {
        // The node's translation lives in its parent's frame; express its change in the
        // model frame.
        const int parent = parent_[size_t(node_of_joint_[j])];
        const Eigen::Matrix3d frame = parent < 0 ? Eigen::Matrix3d(Eigen::Matrix3d::Identity())
                                                 : Eigen::Matrix3d(world_[size_t(parent)].linear());
        pose.root_translation = frame * (trans[j] - rest_trans[j]);
      }
    }
    out.times.push_back(t);
    out.frames.push_back(std::move(pose));
  }
  body.animations.push_back(std::move(out));
}

Body Importer::run() {
  load();
  build_skeleton();
  Body body;
  body.source = path_.string();
  body.skeleton = skeleton_;
  for (size_t n = 0; n < model_.nodes.size(); ++n) {
    const tinygltf::Node& node = model_.nodes[n];
    if (node.mesh < 0 || node.skin < 0 || !in_scene_[n]) continue;
    if (size_t(node.mesh) >= model_.meshes.size() || size_t(node.skin) >= model_.skins.size()) bad("node " + node.name + " names a missing mesh or skin");
    const tinygltf::Mesh& mesh = model_.meshes[size_t(node.mesh)];
    for (const tinygltf::Primitive& prim : mesh.primitives) {
      add_primitive(mesh, prim, model_.skins[size_t(node.skin)], body);
    }
  }
  if (body.mesh.num_triangles() == 0) bad("no skinned triangle mesh in the scene");
  if (uv_missing_) body.mesh.texcoords.clear();  // all or nothing
  for (const tinygltf::Animation& anim : model_.animations) read_animation(anim, body);
  return body;
}

}  // namespace

Body load_gltf(const std::filesystem::path& path) { return Importer(path).run(); }

}  // namespace kdsm::body
