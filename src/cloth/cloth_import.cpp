#include "cloth/cloth_import.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <optional>
#include <sstream>

#include "base/error.h"
#include "io/npy.h"
#include "mesh/topology.h"

namespace kdsm::cloth {
namespace {

std::string triple(const uint32_t* t) {
  return "(" + std::to_string(t[0]) + ", " + std::to_string(t[1]) + ", " + std::to_string(t[2]) + ")";
}

std::string point(const float* p) {
  std::ostringstream s;
  s << '(' << p[0] << ", " << p[1] << ", " << p[2] << ')';
  return s.str();
}

// The last run of digits in a file stem: frame_0007 → 7; none (or too many digits) → nullopt.
std::optional<uint64_t> pose_index(const std::string& stem) {
  size_t end = stem.size();
  while (end > 0 && !std::isdigit(static_cast<unsigned char>(stem[end - 1]))) --end;
  size_t begin = end;
  while (begin > 0 && std::isdigit(static_cast<unsigned char>(stem[begin - 1]))) --begin;
  if (begin == end) return std::nullopt;
  uint64_t v = 0;
  const auto [p, ec] = std::from_chars(stem.data() + begin, stem.data() + end, v);
  if (ec != std::errc()) return std::nullopt;
  return v;
}

bool is_mesh_file(const std::filesystem::path& p) {
  std::string ext = p.extension().string();
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  return ext == ".obj" || ext == ".ply";
}

// The first problem of a frame against the rest mesh, or "" when it matches.
std::string check_frame(const io::TriMesh& rest, const io::TriMesh& frame, const std::string& name) {
  const size_t nv = rest.vertices.size() / 3, fv = frame.vertices.size() / 3;
  if (fv != nv) {
    return name + ": " + std::to_string(fv) + " vertices, the rest mesh has " + std::to_string(nv);
  }
  const size_t nf = rest.triangles.size() / 3, ff = frame.triangles.size() / 3;
  if (ff != nf) {
    return name + ": " + std::to_string(ff) + " triangles, the rest mesh has " + std::to_string(nf);
  }
  for (size_t f = 0; f < nf; ++f) {
    const uint32_t* a = &frame.triangles[3 * f];
    const uint32_t* b = &rest.triangles[3 * f];
    if (a[0] != b[0] || a[1] != b[1] || a[2] != b[2]) {
      return name + ": triangle " + std::to_string(f) + " is " + triple(a) +
             ", the rest mesh's triangle " + std::to_string(f) + " is " + triple(b);
    }
  }
  size_t bad = 0, first = 0;
  for (size_t v = 0; v < fv; ++v) {
    const float* p = &frame.vertices[3 * v];
    if (std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2])) continue;
    if (bad++ == 0) first = v;
  }
  if (bad > 0) {
    return name + ": " + std::to_string(bad) + " of " + std::to_string(fv) +
           " vertices have non-finite coordinates, the first is vertex " + std::to_string(first) +
           " " + point(&frame.vertices[3 * first]);
  }
  return "";
}

}  // namespace

size_t read_pose_count(const std::filesystem::path& poses_npy) {
  const io::NpyArray a = io::read_npy_f32(poses_npy);
  auto bad = [&](const std::string& why) {
    throw Error("import", ErrorKind::kInput, poses_npy.string() + ": " + why);
  };
  auto shape_text = [&] {
    std::string s = "(";
    for (size_t i = 0; i < a.shape.size(); ++i) s += (i ? ", " : "") + std::to_string(a.shape[i]);
    return s + ")";
  };
  if (a.shape.size() != 3 || a.shape[2] != 4) {
    bad("shape " + shape_text() + ", expected N×J×4 quaternions (w, x, y, z)");
  }
  const size_t n = a.shape[0], j = a.shape[1];
  if (n == 0 || j == 0) bad("shape " + shape_text() + " holds no poses");
  for (size_t q = 0; q < n * j; ++q) {
    const float* v = &a.data[4 * q];
    const std::string where = "pose " + std::to_string(q / j) + " joint " + std::to_string(q % j);
    double norm2 = 0.0;
    for (int c = 0; c < 4; ++c) {
      if (!std::isfinite(v[c])) bad(where + ": non-finite quaternion component " + std::to_string(v[c]));
      norm2 += double(v[c]) * v[c];
    }
    if (std::abs(std::sqrt(norm2) - 1.0) > 1e-3) {
      bad(where + ": quaternion of norm " + std::to_string(std::sqrt(norm2)) +
          ", expected 1 within 1e-3");
    }
  }
  return n;
}

void check_rest_mesh(const io::TriMesh& rest, const std::string& name) {
  auto bad = [&](const std::string& why) { throw Error("import", ErrorKind::kInput, name + ": " + why); };
  const size_t nv = rest.vertices.size() / 3, nf = rest.triangles.size() / 3;
  if (nf == 0) bad("the rest mesh has no triangles (" + std::to_string(nv) + " vertices)");
  size_t non_finite = 0, first = 0;
  for (size_t v = 0; v < nv; ++v) {
    const float* p = &rest.vertices[3 * v];
    if (std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2])) continue;
    if (non_finite++ == 0) first = v;
  }
  if (non_finite > 0) {
    bad(std::to_string(non_finite) + " of " + std::to_string(nv) +
        " rest vertices have non-finite coordinates, the first is vertex " + std::to_string(first));
  }
  for (size_t f = 0; f < nf; ++f) {
    const uint32_t* t = &rest.triangles[3 * f];
    for (int c = 0; c < 3; ++c) {
      if (t[c] >= nv) {
        bad("triangle " + std::to_string(f) + " " + triple(t) + " refers to vertex " +
            std::to_string(t[c]) + ", the mesh has " + std::to_string(nv) + " vertices");
      }
    }
    // Zero area, relative to the triangle's size so that units do not matter.
    std::array<double, 3> e[3];
    for (int c = 0; c < 3; ++c) {
      for (int k = 0; k < 3; ++k) {
        e[c][size_t(k)] = double(rest.vertices[3 * t[(c + 1) % 3] + size_t(k)]) -
                          rest.vertices[3 * t[c] + size_t(k)];
      }
    }
    const double cx = e[0][1] * e[1][2] - e[0][2] * e[1][1];
    const double cy = e[0][2] * e[1][0] - e[0][0] * e[1][2];
    const double cz = e[0][0] * e[1][1] - e[0][1] * e[1][0];
    double longest2 = 0.0;
    for (const auto& d : e) longest2 = std::max(longest2, d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (std::sqrt(cx * cx + cy * cy + cz * cz) <= 1e-12 * longest2) {
      bad("triangle " + std::to_string(f) + " " + triple(t) + " has zero area");
    }
  }
  // A surface OpenMesh takes: no edge of three triangles, the triangles consistently
  // oriented, each vertex's triangles in fans.
  [[maybe_unused]] const mesh::Topology surface(rest.triangles, nv, "import", name);
}

ClothSequence import_cloth_sequence(const io::TriMesh& rest, const std::filesystem::path& gt_dir,
                                    size_t pose_count, OnError on_error,
                                    const std::function<void(size_t, size_t)>& progress) {
  ClothSequence seq;
  auto problem = [&](const std::string& message) {
    if (on_error == OnError::kStop) throw Error("import", ErrorKind::kInput, message);
    seq.problems.push_back(message);
  };

  std::vector<std::filesystem::path> files;
  {
    std::error_code ec;
    std::filesystem::directory_iterator it(gt_dir, ec), end;
    if (ec) throw Error("import", ErrorKind::kIo, "cannot list " + gt_dir.string() + ": " + ec.message());
    for (; it != end; it.increment(ec)) {
      if (ec) break;
      if (it->is_regular_file(ec) && is_mesh_file(it->path())) files.push_back(it->path().filename());
    }
    if (ec) throw Error("import", ErrorKind::kIo, "cannot list " + gt_dir.string() + ": " + ec.message());
  }
  std::sort(files.begin(), files.end());

  // Names first: a file for no pose or for a pose that does not exist is a problem even
  // when every pose has its file.
  std::vector<std::vector<size_t>> by_pose(pose_count);
  for (size_t i = 0; i < files.size(); ++i) {
    const std::string name = (gt_dir / files[i]).string();
    const std::optional<uint64_t> p = pose_index(files[i].stem().string());
    if (!p) {
      problem(name + ": no pose index in the name (the last run of digits gives it, e.g. frame_0007.obj)");
    } else if (*p >= pose_count) {
      problem(name + ": pose " + std::to_string(*p) + ", but there are " +
              std::to_string(pose_count) + " poses (0.." + std::to_string(pose_count - 1) + ")");
    } else {
      by_pose[*p].push_back(i);
    }
  }

  const size_t nv = rest.vertices.size() / 3;
  for (size_t p = 0; p < pose_count; ++p) {
    const std::vector<size_t>& mine = by_pose[p];
    if (mine.empty()) {
      problem("pose " + std::to_string(p) + ": no file in " + gt_dir.string());
    } else if (mine.size() > 1) {
      std::string names;
      for (size_t i : mine) names += (names.empty() ? "" : ", ") + files[i].string();
      problem("pose " + std::to_string(p) + ": " + std::to_string(mine.size()) + " files in " +
              gt_dir.string() + " (" + names + ")");
    } else {
      const std::string name = (gt_dir / files[mine[0]]).string();
      std::optional<io::TriMesh> frame;
      try {
        frame = io::read_mesh(gt_dir / files[mine[0]]);
      } catch (const Error& e) {
        if (on_error == OnError::kStop) throw;
        seq.problems.push_back(e.message());  // names the file (and line)
      }
      if (frame) {
        const std::string why = check_frame(rest, *frame, name);
        if (why.empty()) {
          seq.poses.push_back(uint32_t(p));
          seq.positions.insert(seq.positions.end(), frame->vertices.begin(),
                               frame->vertices.begin() + std::ptrdiff_t(3 * nv));
        } else {
          problem(why);
        }
      }
    }
    if (progress) progress(p + 1, pose_count);
  }
  return seq;
}

}  // namespace kdsm::cloth
