#include "io/vtu.h"

#include <iomanip>

#include "io/atomic_file.h"

namespace kdsm::io {
namespace {

void data_array(std::ostream& out, const VtuArray& a) {
  out << "        <DataArray type=\"Float64\" Name=\"" << a.name << "\" format=\"ascii\">\n";
  for (size_t i = 0; i < a.values.size(); ++i) out << a.values[i] << ((i % 8 == 7) ? "\n" : " ");
  out << "\n        </DataArray>\n";
}

}  // namespace

void write_vtu(const std::filesystem::path& path, std::span<const float> vertices,
               std::span<const uint32_t> tets, const std::vector<VtuArray>& point_data,
               const std::vector<VtuArray>& cell_data) {
  const size_t nv = vertices.size() / 3, nt = tets.size() / 4;
  write_atomically(path, [&](std::ostream& out) {
    out << std::setprecision(9);
    out << "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" "
           "byte_order=\"LittleEndian\">\n  <UnstructuredGrid>\n    <Piece NumberOfPoints=\""
        << nv << "\" NumberOfCells=\"" << nt << "\">\n";
    out << "      <PointData>\n";
    for (const VtuArray& a : point_data) data_array(out, a);
    out << "      </PointData>\n      <CellData>\n";
    for (const VtuArray& a : cell_data) data_array(out, a);
    out << "      </CellData>\n      <Points>\n        <DataArray type=\"Float32\" "
           "NumberOfComponents=\"3\" format=\"ascii\">\n";
    for (size_t v = 0; v < nv; ++v) {
      out << vertices[3 * v] << ' ' << vertices[3 * v + 1] << ' ' << vertices[3 * v + 2] << '\n';
    }
    out << "        </DataArray>\n      </Points>\n      <Cells>\n        <DataArray "
           "type=\"UInt32\" Name=\"connectivity\" format=\"ascii\">\n";
    for (size_t t = 0; t < nt; ++t) {
      out << tets[4 * t] << ' ' << tets[4 * t + 1] << ' ' << tets[4 * t + 2] << ' ' << tets[4 * t + 3] << '\n';
    }
    out << "        </DataArray>\n        <DataArray type=\"UInt64\" Name=\"offsets\" format=\"ascii\">\n";
    for (size_t t = 0; t < nt; ++t) out << 4 * (t + 1) << ((t % 16 == 15) ? "\n" : " ");
    out << "\n        </DataArray>\n        <DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n";
    for (size_t t = 0; t < nt; ++t) out << "10" << ((t % 32 == 31) ? "\n" : " ");  // VTK_TETRA
    out << "\n        </DataArray>\n      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n";
  });
}

void write_tetgen(const std::filesystem::path& prefix, std::span<const float> vertices,
                  std::span<const uint32_t> tets) {
  std::filesystem::path node = prefix, ele = prefix;
  node += ".node";
  ele += ".ele";
  write_atomically(node, [&](std::ostream& out) {
    out << std::setprecision(9) << vertices.size() / 3 << " 3 0 0\n";
    for (size_t v = 0; v < vertices.size() / 3; ++v) {
      out << v << ' ' << vertices[3 * v] << ' ' << vertices[3 * v + 1] << ' ' << vertices[3 * v + 2] << '\n';
    }
  });
  write_atomically(ele, [&](std::ostream& out) {
    out << tets.size() / 4 << " 4 0\n";
    for (size_t t = 0; t < tets.size() / 4; ++t) {
      out << t << ' ' << tets[4 * t] << ' ' << tets[4 * t + 1] << ' ' << tets[4 * t + 2] << ' ' << tets[4 * t + 3] << '\n';
    }
  });
}

}  // namespace kdsm::io
