#include "eval/volume.h"

#include <array>
#include <cmath>
#include <map>
#include <string>

#include "base/error.h"

namespace kdsm::eval {

std::vector<std::vector<uint32_t>> boundary_loops(std::span<const uint32_t> triangles) {
  // Directed edges; an edge whose reverse is absent and which appears once is a boundary edge.
  std::map<std::pair<uint32_t, uint32_t>, int> count;
  for (size_t f = 0; f + 2 < triangles.size(); f += 3) {
    for (int c = 0; c < 3; ++c) ++count[{triangles[f + size_t(c)], triangles[f + size_t((c + 1) % 3)]}];
  }
  std::map<uint32_t, uint32_t> next;
  for (const auto& [e, n] : count) {
    if (n == 1 && !count.count({e.second, e.first})) {
      if (!next.emplace(e.first, e.second).second) {
        throw Error("eval", ErrorKind::kInput,
                    "the cloth's boundary is not a set of simple loops (vertex " + std::to_string(e.first) +
                        " starts two boundary edges)");
      }
    }
  }
  std::vector<std::vector<uint32_t>> loops;
  while (!next.empty()) {
    std::vector<uint32_t> loop;
    uint32_t v = next.begin()->first;
    while (next.count(v)) {
      loop.push_back(v);
      const uint32_t w = next[v];
      next.erase(v);
      v = w;
    }
    if (v != loop.front()) {
      throw Error("eval", ErrorKind::kInput, "the cloth's boundary has an open chain ending at vertex " + std::to_string(v));
    }
    loops.push_back(std::move(loop));
  }
  return loops;
}

CappedVolume::CappedVolume(std::span<const uint32_t> triangles)
    : triangles_(triangles.begin(), triangles.end()), loops_(boundary_loops(triangles)) {}

double CappedVolume::operator()(std::span<const float> x) const {
  auto p = [&](uint32_t i) { return std::array<double, 3>{x[3 * size_t(i)], x[3 * size_t(i) + 1], x[3 * size_t(i) + 2]}; };
  auto det = [](const std::array<double, 3>& a, const std::array<double, 3>& b, const std::array<double, 3>& c) {
    return a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0]);
  };
  double v = 0;
  for (size_t f = 0; f + 2 < triangles_.size(); f += 3) v += det(p(triangles_[f]), p(triangles_[f + 1]), p(triangles_[f + 2]));
  for (const std::vector<uint32_t>& loop : loops_) {
    std::array<double, 3> c{0, 0, 0};
    for (uint32_t i : loop) {
      for (int a = 0; a < 3; ++a) c[size_t(a)] += p(i)[size_t(a)] / double(loop.size());
    }
    // The loop runs the way its triangles do; the cap closes the surface going back.
    for (size_t k = 0; k < loop.size(); ++k) v += det(p(loop[(k + 1) % loop.size()]), p(loop[k]), c);
  }
  return std::abs(v) / 6.0;
}

}  // namespace kdsm::eval
