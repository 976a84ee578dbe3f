// BVH import and retargeting (bvh_import.h).
#include "body/bvh_import.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "base/error.h"
#include "base/text.h"
#include "body/skeleton.h"

namespace kdsm::body {
namespace {

class Tokens {
 public:
  Tokens(const std::filesystem::path& path) : path_(path) {
    std::ifstream in(path);
    if (!in) throw Error("bvh", ErrorKind::kIo, "cannot read " + path.string());
    std::string line;
    size_t number = 0;
    while (std::getline(in, line)) {
      ++number;
      std::istringstream words(line);
      for (std::string w; words >> w;) items_.push_back({w, number});
    }
  }
  [[noreturn]] void bad(const std::string& what) const {
    const size_t line = pos_ < items_.size() ? items_[pos_].second : (items_.empty() ? 0 : items_.back().second);
    throw Error("bvh", ErrorKind::kInput, path_.string() + ":" + std::to_string(line) + ": " + what);
  }
  bool done() const { return pos_ >= items_.size(); }
  size_t remaining() const { return items_.size() - pos_; }
  size_t position() const { return pos_; }
  size_t line() const { return done() ? 0 : items_[pos_].second; }
  size_t line_at(size_t k) const { return items_[k].second; }
  const std::string& peek() const {
    if (done()) bad("unexpected end of file");
    return items_[pos_].first;
  }
  std::string next() {
    const std::string w = peek();
    ++pos_;
    return w;
  }
  void expect(const std::string& w) {
    if (next() != w) {
      --pos_;
      bad("expected '" + w + "', found '" + peek() + "'");
    }
  }
  double number() {
    const std::string w = next();
    char* end = nullptr;
    const double v = std::strtod(w.c_str(), &end);
    if (end == w.c_str() || *end != '\0' || !std::isfinite(v)) {
      --pos_;
      bad("expected a finite number, found '" + w + "'");
    }
    return v;
  }

 private:
  std::filesystem::path path_;
  std::vector<std::pair<std::string, size_t>> items_;
  size_t pos_ = 0;
};

void parse_joint(Tokens& t, BvhMotion& m, int parent) {
  BvhJoint j;
  j.name = t.next();
  j.parent = parent;
  t.expect("{");
  t.expect("OFFSET");
  for (int c = 0; c < 3; ++c) j.offset[c] = t.number();
  t.expect("CHANNELS");
  const double n = t.number();
  if (n < 0 || n > 6 || n != std::floor(n)) t.bad("CHANNELS count must be 0..6");
  static const std::vector<std::string> kNames = {"Xposition", "Yposition", "Zposition",
                                                  "Xrotation", "Yrotation", "Zrotation"};
  for (int c = 0; c < int(n); ++c) {
    const std::string ch = t.next();
    if (std::find(kNames.begin(), kNames.end(), ch) == kNames.end()) t.bad("unknown channel " + ch);
    j.channels.push_back(ch);
  }
  j.first_channel = int(m.channels);
  m.channels += j.channels.size();
  const int index = int(m.joints.size());
  m.joints.push_back(j);
  while (t.peek() != "}") {
    const std::string w = t.next();
    if (w == "JOINT") {
      parse_joint(t, m, index);
    } else if (w == "End") {
      t.expect("Site");
      t.expect("{");
      t.expect("OFFSET");
      for (int c = 0; c < 3; ++c) t.number();
      t.expect("}");
    } else {
      t.bad("unexpected '" + w + "' in joint " + m.joints[size_t(index)].name);
    }
  }
  t.expect("}");
}

}  // namespace

Eigen::Affine3d BvhMotion::local(size_t j, size_t f) const {
  const BvhJoint& joint = joints[j];
  Eigen::Vector3d translation = joint.offset;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  for (size_t c = 0; c < joint.channels.size(); ++c) {
    const double v = frames[f][size_t(joint.first_channel) + c];
    const std::string& ch = joint.channels[c];
    const int axis = ch[0] - 'X';
    if (ch.compare(1, 8, "position") == 0) {
      translation[axis] += v;
    } else {
      rotation = rotation * Eigen::AngleAxisd(v * M_PI / 180.0, Eigen::Vector3d::Unit(axis)).toRotationMatrix();
    }
  }
  Eigen::Affine3d out = Eigen::Affine3d::Identity();
  out.translate(translation);
  out.rotate(rotation);
  return out;
}

BvhMotion load_bvh(const std::filesystem::path& path) {
  Tokens t(path);
  BvhMotion m;
  m.source = path.string();
  t.expect("HIERARCHY");
  t.expect("ROOT");
  parse_joint(t, m, -1);
  t.expect("MOTION");
  t.expect("Frames:");
  const double frames = t.number();
  if (frames < 1 || frames != std::floor(frames)) t.bad("Frames must be a positive integer");
  t.expect("Frame");
  t.expect("Time:");
  m.frame_time = t.number();
  if (!(m.frame_time > 0)) t.bad("Frame Time must be positive");
  // The claim against what the file holds, before any frame is kept: a header that
  // promises 10⁹ frames is refused at once.
  if (frames * double(m.channels) > double(t.remaining())) {
    // number_text, not a cast: the claim can be past any integer type (found by fuzz_bvh).
    t.bad("Frames: " + number_text(frames) + " claims " + number_text((long double)frames * m.channels) +
          " values (" + std::to_string(m.channels) + " channels a frame), the file holds " +
          std::to_string(t.remaining()));
  }
  m.frames.reserve(size_t(frames));
  for (size_t f = 0; f < size_t(frames); ++f) {
    // One frame a line, as wide as the hierarchy's channels.
    const size_t line = t.line();
    size_t width = 0;
    for (size_t k = t.position(); k < t.position() + t.remaining() && t.line_at(k) == line; ++k) ++width;
    if (width != m.channels) {
      t.bad("frame " + std::to_string(f) + " has " + std::to_string(width) + " values, the hierarchy has " +
            std::to_string(m.channels) + " channels");
    }
    std::vector<double> values(m.channels);
    for (double& v : values) v = t.number();
    m.frames.push_back(std::move(values));
  }
  if (!t.done()) t.bad("more values than " + std::to_string(size_t(frames)) + " frames hold");
  return m;
}

std::map<std::string, std::string> load_name_map(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw Error("bvh", ErrorKind::kIo, "cannot read " + path.string());
  std::map<std::string, std::string> out;
  std::string line;
  for (size_t n = 1; std::getline(in, line); ++n) {
    const size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream words(line);
    std::string a, b, extra;
    if (!(words >> a)) continue;
    if (!(words >> b) || (words >> extra)) {
      throw Error("bvh", ErrorKind::kInput, path.string() + ":" + std::to_string(n) + ": expected 'bvh_name body_name'");
    }
    out[a] = b;
  }
  return out;
}

Animation retarget(const BvhMotion& m, const Skeleton& skeleton, const RetargetConfig& config) {
  // Body joint → BVH joint.
  std::vector<int> source(skeleton.size(), -1);
  size_t mapped = 0;
  for (size_t b = 0; b < m.joints.size(); ++b) {
    const std::string bvh = bare_joint_name(m.joints[b].name);
    const auto it = config.name_map.find(bvh);
    const std::string target = it != config.name_map.end() ? it->second : bvh;
    for (size_t j = 0; j < skeleton.size(); ++j) {
      if (bare_joint_name(skeleton.names[j]) == target && source[j] < 0) {
        source[j] = int(b);
        ++mapped;
      }
    }
  }
  if (mapped == 0) {
    throw Error("bvh", ErrorKind::kInput, m.source + ": no BVH joint name matches the body's joints (use a name map)");
  }
  auto bvh_globals = [&](size_t f, bool rest) {
    std::vector<Eigen::Matrix3d> g(m.joints.size());
    for (size_t b = 0; b < m.joints.size(); ++b) {
      const Eigen::Matrix3d local = rest ? Eigen::Matrix3d(Eigen::Matrix3d::Identity()) : Eigen::Matrix3d(m.local(b, f).linear());
      g[b] = m.joints[b].parent < 0 ? local : Eigen::Matrix3d(g[size_t(m.joints[b].parent)] * local);
    }
    return g;
  };
  const std::vector<Eigen::Matrix3d> bvh_rest = bvh_globals(0, true);
  std::vector<Eigen::Matrix3d> body_rest(skeleton.size());
  const std::vector<Eigen::Affine3d> gr = global_transforms(skeleton, Pose::rest(skeleton));
  for (size_t j = 0; j < skeleton.size(); ++j) {
    Eigen::Matrix3d r, s;
    gr[j].computeRotationScaling(&r, &s);
    body_rest[j] = r;
  }
  // Rest bones that point differently (CMU's thighs splay ~20° outward where a body's hang
  // straight): joint j's bone runs to its one child c, mapped too, and A_j turns the body's
  // rest bone onto the BVH's, so that the BVH's world change, applied after A_j, gives the
  // body's bone the BVH bone's direction in every frame. A joint without such a bone takes
  // its parent's A (it stays rigid with that bone), the root none.
  std::vector<Eigen::Vector3d> bvh_rest_position(m.joints.size());
  for (size_t b = 0; b < m.joints.size(); ++b) {
    const int p = m.joints[b].parent;
    bvh_rest_position[b] = (p < 0 ? Eigen::Vector3d::Zero() : bvh_rest_position[size_t(p)]) + m.joints[b].offset;
  }
  auto bvh_ancestor = [&](int a, int b) {
    for (int x = m.joints[size_t(b)].parent; x >= 0; x = m.joints[size_t(x)].parent) {
      if (x == a) return true;
    }
    return false;
  };
  std::vector<Eigen::Matrix3d> align(skeleton.size(), Eigen::Matrix3d::Identity());
  for (size_t j = 0; j < skeleton.size(); ++j) {
    const int p = skeleton.parents[j];
    int child = -1, children = 0;
    for (size_t c = 0; c < skeleton.size(); ++c) {
      if (skeleton.parents[c] == int(j)) {
        ++children;
        child = int(c);
      }
    }
    const bool bone = children == 1 && source[j] >= 0 && source[size_t(child)] >= 0 &&
                      bvh_ancestor(source[j], source[size_t(child)]);
    if (!bone) {
      if (p >= 0) align[j] = align[size_t(p)];
      continue;
    }
    const Eigen::Vector3d body_bone = gr[size_t(child)].translation() - gr[j].translation();
    const Eigen::Vector3d bvh_bone = bvh_rest_position[size_t(source[size_t(child)])] - bvh_rest_position[size_t(source[j])];
    if (body_bone.norm() > 0 && bvh_bone.norm() > 0) {
      align[j] = Eigen::Quaterniond::FromTwoVectors(body_bone, bvh_bone).toRotationMatrix();
    }
  }
  Animation out;
  out.name = std::filesystem::path(m.source).stem().string();
  const Eigen::Vector3d root0 = m.local(0, 0).translation();
  for (size_t f = 0; f < m.frames.size(); ++f) {
    const std::vector<Eigen::Matrix3d> bvh = bvh_globals(f, false);
    Pose pose = Pose::rest(skeleton);
    std::vector<Eigen::Matrix3d> posed(skeleton.size());
    for (size_t j = 0; j < skeleton.size(); ++j) {
      const int p = skeleton.parents[j];
      // World-space change of the mapped BVH joint; unmapped joints keep their parent's.
      Eigen::Matrix3d delta;
      if (source[j] >= 0) {
        delta = bvh[size_t(source[j])] * bvh_rest[size_t(source[j])].transpose() * align[j];
      } else {
        delta = p < 0 ? Eigen::Matrix3d(Eigen::Matrix3d::Identity()) : Eigen::Matrix3d(posed[size_t(p)] * body_rest[size_t(p)].transpose());
      }
      posed[j] = delta * body_rest[j];
      // posed_j = posed_parent · rest_local_rot · q  →  q = rest_local_rot⁻¹ · posed_parent⁻¹ · posed_j
      const Eigen::Matrix3d parent = p < 0 ? Eigen::Matrix3d(Eigen::Matrix3d::Identity()) : posed[size_t(p)];
      const Eigen::Matrix3d parent_rest = p < 0 ? Eigen::Matrix3d(Eigen::Matrix3d::Identity()) : body_rest[size_t(p)];
      const Eigen::Matrix3d rest_local = parent_rest.transpose() * body_rest[j];
      pose.local_rotations[j] = Eigen::Quaterniond(rest_local.transpose() * parent.transpose() * posed[j]).normalized();
    }
    pose.root_translation = config.units_to_metres * (m.local(0, f).translation() - root0);
    out.times.push_back(double(f) * m.frame_time);
    out.frames.push_back(std::move(pose));
  }
  return out;
}

}  // namespace kdsm::body
