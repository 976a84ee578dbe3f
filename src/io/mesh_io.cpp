#include "io/mesh_io.h"

#include <algorithm>
#include <bit>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cstring>
#include <fstream>
#include <limits>
#include <ostream>
#include <string>
#include <string_view>

#include "base/error.h"
#include "io/atomic_file.h"

namespace kdsm::io {
namespace {

[[noreturn]] void fail(ErrorKind kind, const std::filesystem::path& path, const std::string& why) {
  throw Error("mesh", kind, path.string() + ": " + why);
}

std::string read_whole(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) fail(ErrorKind::kIo, path, "no such file");
  if (!std::filesystem::is_regular_file(path, ec)) fail(ErrorKind::kIo, path, "not a regular file");
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(ErrorKind::kIo, path, std::string("cannot open: ") + std::strerror(errno));
  std::string text;
  in.seekg(0, std::ios::end);
  text.resize(size_t(in.tellg()));
  in.seekg(0);
  if (!in.read(text.data(), std::streamsize(text.size()))) fail(ErrorKind::kIo, path, "read failed");
  return text;
}

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v'; }

// The next whitespace-separated token of `s` from `pos` (empty at the end).
std::string_view next_token(std::string_view s, size_t& pos) {
  while (pos < s.size() && is_space(s[pos])) ++pos;
  const size_t start = pos;
  while (pos < s.size() && !is_space(s[pos])) ++pos;
  return s.substr(start, pos - start);
}

// Whole-token parses; a leading '+' is accepted (from_chars does not).
template <typename T>
bool parse(std::string_view s, T& out) {
  if (s.size() > 1 && s[0] == '+') s.remove_prefix(1);
  if (s.empty()) return false;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && end == s.data() + s.size();
}

std::string quoted(std::string_view s) {
  if (s.size() > 40) return "'" + std::string(s.substr(0, 40)) + "…'";
  return "'" + std::string(s) + "'";
}

// ---------------------------------------------------------------------------------- PLY

enum class PlyType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

bool ply_type(std::string_view name, PlyType& type) {
  static const std::pair<std::string_view, PlyType> kNames[] = {
      {"char", PlyType::kInt8},     {"int8", PlyType::kInt8},       {"uchar", PlyType::kUint8},
      {"uint8", PlyType::kUint8},   {"short", PlyType::kInt16},     {"int16", PlyType::kInt16},
      {"ushort", PlyType::kUint16}, {"uint16", PlyType::kUint16},   {"int", PlyType::kInt32},
      {"int32", PlyType::kInt32},   {"uint", PlyType::kUint32},     {"uint32", PlyType::kUint32},
      {"float", PlyType::kFloat32}, {"float32", PlyType::kFloat32}, {"double", PlyType::kFloat64},
      {"float64", PlyType::kFloat64}};
  for (const auto& [n, t] : kNames) {
    if (n == name) {
      type = t;
      return true;
    }
  }
  return false;
}

size_t ply_size(PlyType t) {
  switch (t) {
    case PlyType::kInt8: case PlyType::kUint8: return 1;
    case PlyType::kInt16: case PlyType::kUint16: return 2;
    case PlyType::kInt32: case PlyType::kUint32: case PlyType::kFloat32: return 4;
    case PlyType::kFloat64: return 8;
  }
  return 0;
}

bool is_integer(PlyType t) { return t != PlyType::kFloat32 && t != PlyType::kFloat64; }

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kFloat32;  // the item type for a list
  bool list = false;
  PlyType count_type = PlyType::kUint8;
};

struct PlyElement {
  std::string name;
  uint64_t count = 0;
  std::vector<PlyProperty> properties;
};

// Reads the scalars of a PLY body, ascii or binary little-endian. Every value comes back
// as a double: exact for all PLY integer types and for float32 (read as float, widened).
class PlyBody {
 public:
  PlyBody(const std::filesystem::path& path, std::string_view body, bool ascii)
      : path_(path), body_(body), ascii_(ascii) {}

  // `where` names the element and item for the error message.
  double read(PlyType t, const std::string& where) {
    if (ascii_) {
      const std::string_view token = next_token(body_, pos_);
      if (token.empty()) fail(ErrorKind::kInput, path_, "file ends early, in " + where);
      if (is_integer(t)) {
        int64_t v = 0;
        if (!parse(token, v)) fail(ErrorKind::kInput, path_, "bad integer " + quoted(token) + " in " + where);
        return double(v);
      }
      if (t == PlyType::kFloat32) {
        float v = 0;
        if (!parse(token, v)) fail(ErrorKind::kInput, path_, "bad number " + quoted(token) + " in " + where);
        return double(v);
      }
      double v = 0;
      if (!parse(token, v)) fail(ErrorKind::kInput, path_, "bad number " + quoted(token) + " in " + where);
      return v;
    }
    const size_t n = ply_size(t);
    if (pos_ + n > body_.size()) fail(ErrorKind::kInput, path_, "file ends early (truncated), in " + where);
    const char* p = body_.data() + pos_;
    pos_ += n;
    // The bytes are little-endian; memcpy reads them as such on a little-endian host.
    static_assert(std::endian::native == std::endian::little, "PLY reader assumes a little-endian host");
    switch (t) {
      case PlyType::kInt8: { int8_t v; std::memcpy(&v, p, 1); return v; }
      case PlyType::kUint8: { uint8_t v; std::memcpy(&v, p, 1); return v; }
      case PlyType::kInt16: { int16_t v; std::memcpy(&v, p, 2); return v; }
      case PlyType::kUint16: { uint16_t v; std::memcpy(&v, p, 2); return v; }
      case PlyType::kInt32: { int32_t v; std::memcpy(&v, p, 4); return v; }
      case PlyType::kUint32: { uint32_t v; std::memcpy(&v, p, 4); return v; }
      case PlyType::kFloat32: { float v; std::memcpy(&v, p, 4); return v; }
      case PlyType::kFloat64: { double v; std::memcpy(&v, p, 8); return v; }
    }
    return 0;
  }

  size_t remaining() const { return body_.size() - std::min(pos_, body_.size()); }

 private:
  const std::filesystem::path& path_;
  std::string_view body_;
  bool ascii_;
  size_t pos_ = 0;
};

}  // namespace

TriMesh read_ply(const std::filesystem::path& path) {
  const std::string text = read_whole(path);
  auto bad = [&](const std::string& why) { fail(ErrorKind::kInput, path, why); };

  // Header: lines up to "end_header".
  size_t pos = 0, line_no = 0;
  bool ascii = false, have_format = false, ended = false;
  std::vector<PlyElement> elements;
  while (pos < text.size()) {
    const size_t eol = std::min(text.find('\n', pos), text.size());
    const std::string_view line(text.data() + pos, eol - pos);
    pos = eol + 1;
    ++line_no;
    const std::string at = "header line " + std::to_string(line_no) + ": ";
    size_t p = 0;
    const std::string_view kw = next_token(line, p);
    if (line_no == 1) {
      if (kw != "ply") bad("not a PLY file (no 'ply' on the first line)");
      continue;
    }
    if (kw.empty() || kw == "comment" || kw == "obj_info") continue;
    if (kw == "end_header") {
      ended = true;
      break;
    }
    if (kw == "format") {
      const std::string_view f = next_token(line, p);
      if (f == "ascii") {
        ascii = true;
      } else if (f == "binary_little_endian") {
        ascii = false;
      } else if (f == "binary_big_endian") {
        fail(ErrorKind::kUnsupported, path, "binary_big_endian PLY is not read (convert it to "
                                            "binary_little_endian or ascii)");
      } else {
        bad(at + "unknown format " + quoted(f));
      }
      have_format = true;
    } else if (kw == "element") {
      PlyElement e;
      e.name = std::string(next_token(line, p));
      const std::string_view count = next_token(line, p);
      if (e.name.empty() || !parse(count, e.count)) bad(at + "expected 'element NAME COUNT'");
      elements.push_back(std::move(e));
    } else if (kw == "property") {
      if (elements.empty()) bad(at + "property before any element");
      PlyProperty prop;
      std::string_view type = next_token(line, p);
      if (type == "list") {
        prop.list = true;
        const std::string_view count_type = next_token(line, p);
        if (!ply_type(count_type, prop.count_type)) bad(at + "unknown type " + quoted(count_type));
        if (!is_integer(prop.count_type)) bad(at + "a list's count type must be an integer type");
        type = next_token(line, p);
      }
      if (!ply_type(type, prop.type)) bad(at + "unknown type " + quoted(type));
      prop.name = std::string(next_token(line, p));
      if (prop.name.empty()) bad(at + "property without a name");
      elements.back().properties.push_back(std::move(prop));
    } else {
      bad(at + "unknown header keyword " + quoted(kw));
    }
  }
  if (!ended) bad("no end_header (truncated header?)");
  if (!have_format) bad("no format line in the header");
  if (pos > text.size()) pos = text.size();

  PlyBody body(path, std::string_view(text).substr(pos), ascii);
  TriMesh mesh;
  bool have_vertices = false;
  uint64_t vertex_count = 0;
  for (const PlyElement& e : elements) {
    const bool is_vertex = e.name == "vertex", is_face = e.name == "face";
    int xyz[3] = {-1, -1, -1};
    int indices = -1;
    for (size_t i = 0; i < e.properties.size(); ++i) {
      const PlyProperty& prop = e.properties[i];
      if (is_vertex && !prop.list && (prop.name == "x" || prop.name == "y" || prop.name == "z")) {
        xyz[prop.name[0] - 'x'] = int(i);
      }
      if (is_face && prop.list && (prop.name == "vertex_indices" || prop.name == "vertex_index")) {
        if (!is_integer(prop.type)) bad("face " + prop.name + " must have an integer index type");
        indices = int(i);
      }
    }
    if (is_vertex && (xyz[0] < 0 || xyz[1] < 0 || xyz[2] < 0)) bad("the vertex element lacks x, y or z");
    if (is_face && indices < 0) bad("the face element has no vertex_indices list");
    // Every item takes at least one byte (binary) or two characters (ascii) per property:
    // a count beyond that is a truncated file, caught before anything is allocated.
    size_t min_item = 0;
    for (const PlyProperty& prop : e.properties) {
      min_item += ascii ? 2 : ply_size(prop.list ? prop.count_type : prop.type);
    }
    if (min_item > 0 && e.count > (body.remaining() + 1) / min_item) {
      bad("element '" + e.name + "' has " + std::to_string(e.count) +
          " items but the file ends before them (truncated)");
    }
    if (is_vertex) {
      have_vertices = true;
      vertex_count = e.count;
      mesh.vertices.reserve(size_t(e.count) * 3);
    }
    if (is_face) mesh.triangles.reserve(size_t(e.count) * 3);
    if (e.properties.empty()) continue;  // items of nothing: no bytes to read, whatever the count
    std::vector<uint32_t> polygon;
    for (uint64_t item = 0; item < e.count; ++item) {
      const std::string where = "element '" + e.name + "' item " + std::to_string(item) + " of " +
                                std::to_string(e.count);
      float position[3] = {0, 0, 0};
      for (size_t i = 0; i < e.properties.size(); ++i) {
        const PlyProperty& prop = e.properties[i];
        if (!prop.list) {
          const double v = body.read(prop.type, where);
          for (int c = 0; c < 3; ++c) {
            if (int(i) == xyz[c]) position[c] = float(v);
          }
          continue;
        }
        const double n = body.read(prop.count_type, where);
        if (n < 0) bad("negative list length in " + where);
        const bool wanted = int(i) == indices;
        polygon.clear();
        for (uint64_t k = 0; k < uint64_t(n); ++k) {
          const double v = body.read(prop.type, where);
          if (!wanted) continue;
          if (v < 0 || v > double(std::numeric_limits<uint32_t>::max())) {
            bad("vertex index " + std::to_string(int64_t(v)) + " out of range in " + where);
          }
          polygon.push_back(uint32_t(v));
        }
        if (wanted) {
          if (polygon.size() < 3) {
            bad("face " + std::to_string(item) + " has " + std::to_string(polygon.size()) +
                " vertices (at least 3 needed)");
          }
          for (size_t k = 1; k + 1 < polygon.size(); ++k) {
            mesh.triangles.insert(mesh.triangles.end(), {polygon[0], polygon[k], polygon[k + 1]});
          }
        }
      }
      if (is_vertex) mesh.vertices.insert(mesh.vertices.end(), position, position + 3);
    }
  }
  if (!have_vertices) bad("no vertex element");
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    if (mesh.triangles[t] >= vertex_count) {
      bad("a face refers to vertex " + std::to_string(mesh.triangles[t]) + ", but there are " +
          std::to_string(vertex_count) + " vertices");
    }
  }
  return mesh;
}

TriMesh read_obj(const std::filesystem::path& path) {
  const std::string text = read_whole(path);
  TriMesh mesh;
  size_t pos = 0, line_no = 0;
  auto bad = [&](const std::string& why) {
    fail(ErrorKind::kInput, path, "line " + std::to_string(line_no) + ": " + why);
  };
  std::vector<uint32_t> polygon;
  while (pos < text.size()) {
    const size_t eol = std::min(text.find('\n', pos), text.size());
    std::string_view line(text.data() + pos, eol - pos);
    pos = eol + 1;
    ++line_no;
    line = line.substr(0, line.find('#'));
    size_t p = 0;
    const std::string_view kw = next_token(line, p);
    if (kw == "v") {
      float xyz[3];
      for (int c = 0; c < 3; ++c) {
        const std::string_view token = next_token(line, p);
        if (token.empty()) bad("a vertex needs 3 coordinates, got " + std::to_string(c));
        if (!parse(token, xyz[c])) bad("bad number " + quoted(token));
      }
      mesh.vertices.insert(mesh.vertices.end(), xyz, xyz + 3);
    } else if (kw == "f") {
      const int64_t so_far = int64_t(mesh.vertices.size() / 3);
      polygon.clear();
      for (std::string_view token = next_token(line, p); !token.empty(); token = next_token(line, p)) {
        const std::string_view index_text = token.substr(0, token.find('/'));
        int64_t i = 0;
        if (!parse(index_text, i)) bad("bad face vertex " + quoted(token));
        // Positive indices count from 1; negative ones back from the last vertex read.
        const int64_t v = i > 0 ? i - 1 : so_far + i;
        if (i == 0 || v < 0 || v >= so_far) {
          bad("face vertex index " + std::to_string(i) + " out of range (" +
              std::to_string(so_far) + " vertices so far)");
        }
        polygon.push_back(uint32_t(v));
      }
      if (polygon.size() < 3) {
        bad("a face needs at least 3 vertices, got " + std::to_string(polygon.size()));
      }
      for (size_t k = 1; k + 1 < polygon.size(); ++k) {
        mesh.triangles.insert(mesh.triangles.end(), {polygon[0], polygon[k], polygon[k + 1]});
      }
    }
    // vt, vn, vp, o, g, s, usemtl, mtllib, l, ...: not needed for a triangle mesh.
  }
  return mesh;
}

TriMesh read_mesh(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  if (ext == ".obj") return read_obj(path);
  if (ext == ".ply") return read_ply(path);
  fail(ErrorKind::kUnsupported, path, "unknown mesh format '" + ext + "' (expected .obj or .ply)");
}

void write_obj(const std::string& path, std::span<const float> vertices,
               std::span<const uint32_t> triangles, std::span<const float> uv) {
  io::write_atomically(path, [&](std::ostream& out) {
    out.precision(9);
    out << "# kdsm T-shirt: " << vertices.size() / 3 << " vertices, " << triangles.size() / 3
        << " triangles, metres\n";
    for (size_t v = 0; v < vertices.size() / 3; ++v) {
      out << "v " << vertices[3 * v] << ' ' << vertices[3 * v + 1] << ' ' << vertices[3 * v + 2] << '\n';
    }
    for (size_t v = 0; v < uv.size() / 2; ++v) out << "vt " << uv[2 * v] << ' ' << uv[2 * v + 1] << '\n';
    for (size_t f = 0; f < triangles.size() / 3; ++f) {
      out << 'f';
      for (int c = 0; c < 3; ++c) {
        const uint32_t i = triangles[3 * f + size_t(c)] + 1;
        out << ' ' << i;
        if (!uv.empty()) out << '/' << i;
      }
      out << '\n';
    }
  });
}

}  // namespace kdsm::io
