// .kdsm file reading and writing (kdsm.h).
#include <cstring>
#include <fstream>
#include <sstream>

#include "base/error.h"
#include "io/atomic_file.h"
#include "kdsm/kdsm.h"

namespace kdsm::build {
namespace {

enum Tag : uint32_t {
  kSkeleton = 1,
  kBodyMesh = 2,
  kTetVertices = 3,
  kTets = 4,
  kTetWeights = 5,
  kSettings = 6,
  kBodyPieces = 7,
  kBodyTexcoords = 8,  // optional: only bodies with texture coordinates
};

uint64_t fnv1a(const std::string& bytes) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

class Writer {
 public:
  template <typename T>
  void pod(const T& v) {
    out_.append(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  template <typename T>
  void array(const std::vector<T>& v) {
    pod(uint64_t(v.size()));
    out_.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  void string(const std::string& s) {
    pod(uint64_t(s.size()));
    out_.append(s);
  }
  void section(uint32_t tag, const Writer& body) {
    pod(tag);
    pod(uint64_t(body.out_.size()));
    out_.append(body.out_);
  }
  const std::string& bytes() const { return out_; }

 private:
  std::string out_;
};

class Reader {
 public:
  Reader(const std::string& bytes, const std::string& file) : bytes_(bytes), file_(file) {}
  [[noreturn]] void bad(const std::string& what) const {
    throw Error("kdsm", ErrorKind::kInput, file_ + ": " + what);
  }
  template <typename T>
  T pod() {
    if (pos_ + sizeof(T) > bytes_.size()) bad("truncated");
    T v;
    std::memcpy(&v, bytes_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  template <typename T>
  std::vector<T> array() {
    const uint64_t n = pod<uint64_t>();
    if (n > (bytes_.size() - pos_) / sizeof(T)) bad("truncated array");
    std::vector<T> v(n);
    if (n > 0) std::memcpy(v.data(), bytes_.data() + pos_, n * sizeof(T));  // no null pointer for an empty array
    pos_ += n * sizeof(T);
    return v;
  }
  std::string string() {
    const uint64_t n = pod<uint64_t>();
    if (n > bytes_.size() - pos_) bad("truncated string");
    std::string s = bytes_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  bool done() const { return pos_ == bytes_.size(); }
  size_t pos() const { return pos_; }
  void skip(uint64_t n) {
    if (n > bytes_.size() - pos_) bad("truncated section");
    pos_ += n;
  }

 private:
  const std::string& bytes_;
  std::string file_;
  size_t pos_ = 0;
};

}  // namespace

void write_kdsm(const std::string& path, const Kdsm& k) {
  Writer payload;
  {
    Writer s;
    s.pod(uint64_t(k.body.skeleton.size()));
    for (size_t j = 0; j < k.body.skeleton.size(); ++j) {
      s.string(k.body.skeleton.names[j]);
      s.pod(int32_t(k.body.skeleton.parents[j]));
      const Eigen::Matrix4d m = k.body.skeleton.rest_local[j].matrix();
      for (int i = 0; i < 16; ++i) s.pod(m.data()[i]);
    }
    s.string(k.body.source);
    payload.section(kSkeleton, s);
  }
  {
    Writer s;
    s.array(k.body.mesh.vertices);
    s.array(k.body.mesh.triangles);
    s.array(k.body.mesh.joints);
    s.array(k.body.mesh.weights);
    payload.section(kBodyMesh, s);
  }
  {
    Writer s;
    s.pod(uint64_t(k.body.pieces.size()));
    for (const body::BodyPiece& p : k.body.pieces) {
      s.string(p.name);
      s.pod(p.first_vertex);
      s.pod(p.num_vertices);
      s.pod(p.first_triangle);
      s.pod(p.num_triangles);
    }
    payload.section(kBodyPieces, s);
  }
  if (!k.body.mesh.texcoords.empty()) {
    Writer s;
    s.array(k.body.mesh.texcoords);
    payload.section(kBodyTexcoords, s);
  }
  {
    Writer s;
    s.array(k.tets.vertices);
    payload.section(kTetVertices, s);
  }
  {
    Writer s;
    s.array(k.tets.tets);
    s.array(k.tets.levels);
    s.array(k.tets.green);
    payload.section(kTets, s);
  }
  {
    Writer s;
    s.pod(k.influences);
    s.array(k.joints);
    s.array(k.weights);
    payload.section(kTetWeights, s);
  }
  {
    Writer s;
    s.string(k.settings_json);
    payload.section(kSettings, s);
  }
  io::write_atomically(path, [&](std::ostream& out) {
    out.write("KDSM", 4);
    const uint32_t version = kKdsmVersion;
    out.write(reinterpret_cast<const char*>(&version), 4);
    const uint64_t length = payload.bytes().size();
    out.write(reinterpret_cast<const char*>(&length), 8);
    out.write(payload.bytes().data(), std::streamsize(length));
    const uint64_t sum = fnv1a(payload.bytes());
    out.write(reinterpret_cast<const char*>(&sum), 8);
  });
}

Kdsm read_kdsm(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("kdsm", ErrorKind::kIo, "cannot read " + path);
  const std::string all((std::istreambuf_iterator<char>(in)), {});
  Reader head(all, path);
  if (all.size() < 24 || all.compare(0, 4, "KDSM") != 0) head.bad("not a .kdsm file");
  head.skip(4);
  const uint32_t version = head.pod<uint32_t>();
  if (version != kKdsmVersion) {
    head.bad("file version " + std::to_string(version) + "; this kdsm reads version " +
             std::to_string(kKdsmVersion) + " (rebuild it with kdsm build)");
  }
  const uint64_t length = head.pod<uint64_t>();
  if (length != all.size() - 24) head.bad("truncated or padded: payload of " + std::to_string(length) + " bytes declared, " + std::to_string(all.size() - 24) + " present");
  const std::string payload = all.substr(16, length);
  uint64_t stored;
  std::memcpy(&stored, all.data() + 16 + length, 8);
#ifndef FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION  // the fuzzer reaches the sections behind it
  if (stored != fnv1a(payload)) head.bad("checksum mismatch (file corrupted)");
#endif

  Kdsm k;
  Reader r(payload, path);
  while (!r.done()) {
    const uint32_t tag = r.pod<uint32_t>();
    const uint64_t size = r.pod<uint64_t>();
    const size_t end = r.pos() + size;
    switch (tag) {
      case kSkeleton: {
        const uint64_t n = r.pod<uint64_t>();
        if (n > 100000) r.bad("implausible joint count");
        for (uint64_t j = 0; j < n; ++j) {
          k.body.skeleton.names.push_back(r.string());
          k.body.skeleton.parents.push_back(r.pod<int32_t>());
          Eigen::Matrix4d m;
          for (int i = 0; i < 16; ++i) m.data()[i] = r.pod<double>();
          Eigen::Affine3d a;
          a.matrix() = m;
          k.body.skeleton.rest_local.push_back(a);
        }
        k.body.source = r.string();
        break;
      }
      case kBodyMesh:
        k.body.mesh.vertices = r.array<float>();
        k.body.mesh.triangles = r.array<uint32_t>();
        k.body.mesh.joints = r.array<uint32_t>();
        k.body.mesh.weights = r.array<float>();
        break;
      case kBodyPieces: {
        const uint64_t n = r.pod<uint64_t>();
        for (uint64_t i = 0; i < n; ++i) {
          body::BodyPiece p;
          p.name = r.string();
          p.first_vertex = r.pod<uint32_t>();
          p.num_vertices = r.pod<uint32_t>();
          p.first_triangle = r.pod<uint32_t>();
          p.num_triangles = r.pod<uint32_t>();
          k.body.pieces.push_back(p);
        }
        break;
      }
      case kBodyTexcoords: k.body.mesh.texcoords = r.array<float>(); break;
      case kTetVertices: k.tets.vertices = r.array<float>(); break;
      case kTets:
        k.tets.tets = r.array<uint32_t>();
        k.tets.levels = r.array<uint8_t>();
        k.tets.green = r.array<uint8_t>();
        break;
      case kTetWeights:
        k.influences = r.pod<uint32_t>();
        k.joints = r.array<uint32_t>();
        k.weights = r.array<float>();
        break;
      case kSettings: k.settings_json = r.string(); break;
      default: r.skip(size); break;  // a section a newer writer added
    }
    if (r.pos() != end) r.bad("section " + std::to_string(tag) + " has the wrong length");
  }
  // Consistency.
  if (!k.body.mesh.texcoords.empty() && k.body.mesh.texcoords.size() != 2 * k.body.mesh.num_vertices()) {
    r.bad("body texture coordinates do not match the body vertices");
  }
  const size_t nv = k.tets.num_vertices(), nj = k.body.skeleton.size();
  if (nv == 0 || k.tets.tets.empty() || k.tets.tets.size() % 4) r.bad("no tets");
  for (uint32_t v : k.tets.tets) {
    if (v >= nv) r.bad("a tet names vertex " + std::to_string(v) + " of " + std::to_string(nv));
  }
  if (k.influences < 1 || k.influences > 8 || k.joints.size() != nv * k.influences ||
      k.weights.size() != nv * k.influences) {
    r.bad("tet weights do not match the tet vertices");
  }
  for (uint32_t j : k.joints) {
    if (j >= nj) r.bad("a tet weight names joint " + std::to_string(j) + " of " + std::to_string(nj));
  }
  const size_t body_vertices = k.body.mesh.vertices.size() / 3;
  if (k.body.mesh.vertices.size() % 3 || k.body.mesh.triangles.size() % 3) r.bad("body mesh arrays of the wrong size");
  for (uint32_t v : k.body.mesh.triangles) {
    if (v >= body_vertices) r.bad("a body triangle names vertex " + std::to_string(v) + " of " + std::to_string(body_vertices));
  }
  if (k.body.mesh.joints.size() != k.body.mesh.weights.size() ||
      (body_vertices > 0 && k.body.mesh.joints.size() % body_vertices)) {
    r.bad("body skin weights do not match the body vertices");
  }
  for (uint32_t j : k.body.mesh.joints) {
    if (j >= nj) r.bad("a body skin weight names joint " + std::to_string(j) + " of " + std::to_string(nj));
  }
  for (const body::BodyPiece& p : k.body.pieces) {
    if (uint64_t(p.first_vertex) + p.num_vertices > body_vertices ||
        uint64_t(p.first_triangle) + p.num_triangles > k.body.mesh.triangles.size() / 3) {
      r.bad("body piece " + p.name + " reaches past the body mesh");
    }
  }
  body::validate_skeleton(k.body.skeleton);
  return k;
}

}  // namespace kdsm::build
