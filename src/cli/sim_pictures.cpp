#include "cli/sim_pictures.h"

#include "io/mesh_render.h"

namespace kdsm::cli {

void write_frame_strip(const std::filesystem::path& path, std::span<const uint32_t> body_triangles,
                       std::span<const uint32_t> cloth_triangles,
                       const std::vector<std::pair<std::vector<float>, std::vector<float>>>& frames) {
  std::vector<std::vector<float>> shifted;
  std::vector<io::RenderMesh> meshes;
  shifted.reserve(2 * frames.size());
  for (size_t k = 0; k < frames.size(); ++k) {
    for (const std::vector<float>* x : {&frames[k].first, &frames[k].second}) {
      shifted.push_back(*x);
      for (size_t v = 0; v < shifted.back().size(); v += 3) shifted.back()[v] += 0.8f * float(k);
    }
  }
  for (size_t k = 0; k < frames.size(); ++k) {
    meshes.push_back({shifted[2 * k], body_triangles, {205, 205, 205}});
    meshes.push_back({shifted[2 * k + 1], cloth_triangles, {80, 135, 220}});
  }
  const io::View views[] = {io::View::kFront};
  io::write_render_png(path, meshes, views, {});
}

}  // namespace kdsm::cli
