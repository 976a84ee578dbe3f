#pragma once
// Triangle meshes read from Wavefront OBJ and PLY files (rest cloth meshes, ground-truth
// cloth frames). The inverse of write_ply_mesh (io/ply.h) and io::write_obj
// (cloth/tshirt.h): positions read back bit-exactly.
//
// OBJ: `v x y z` (a w or colour after z is ignored); `f` with `a`, `a/b`, `a/b/c`, `a//c`,
// 1-based or negative (relative to the vertices read so far) indices; polygons are
// fan-triangulated; vt, vn, groups, materials and every other statement are ignored.
// PLY: ascii and binary_little_endian; a `vertex` element with x, y, z among properties
// of any type; a `face` element with a list property `vertex_indices` (or `vertex_index`)
// of any integer count and index types, fan-triangulated; other elements and properties
// skipped. binary_big_endian is kUnsupported.
//
// Every problem throws kdsm::Error, stage "mesh", naming the file (and the line for OBJ):
// kIo when the file cannot be read, kUnsupported for an unknown extension or format,
// kInput for malformed content (bad numbers, indices out of range, truncation, a bad
// header). Coordinates are not checked for finiteness here (NaN and inf are read as such,
// so callers can report them).
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace kdsm::io {

struct TriMesh {
  std::vector<float> vertices;      // #V×3, the file's units (metres for kdsm's own files)
  std::vector<uint32_t> triangles;  // #F×3 0-based vertex indices
};

// Dispatches on the extension, case-insensitive: .obj or .ply.
TriMesh read_mesh(const std::filesystem::path& path);
TriMesh read_obj(const std::filesystem::path& path);
TriMesh read_ply(const std::filesystem::path& path);

// OBJ with `vt` texture coordinates (one per vertex, e.g. pixel coordinates), atomically.
// The first line is a comment with the counts (it still names the T-shirt, which it was
// first written for, so the files it wrote before stay byte-identical).
void write_obj(const std::string& path, std::span<const float> vertices,
               std::span<const uint32_t> triangles, std::span<const float> uv = {});

}  // namespace kdsm::io
