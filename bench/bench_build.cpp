// BM_build/<stage>/<body>: the KDSM build's stages at default settings, on the built-in
// mannequin and on ../shared/assets/ybot.glb (skipped when absent). CPU only: these stages
// have no Vulkan twin. Counter tets/s = tets of the resulting KDSM per second of the stage.
#include <benchmark/benchmark.h>

#include <filesystem>

#include "body/gltf_import.h"
#include "kdsm/build.h"
#include "sample/mannequin.h"

namespace kdsm::bench {
namespace {

const body::Body* load(const std::string& which) {
  static const body::Body mannequin = sample::make_mannequin();
  static const std::filesystem::path ybot =
      std::filesystem::path(__FILE__).parent_path() / ".." / ".." / "shared" / "assets" / "ybot.glb";
  static const std::unique_ptr<body::Body> y =
      std::filesystem::exists(ybot) ? std::make_unique<body::Body>(body::load_gltf(ybot)) : nullptr;
  return which == "mannequin" ? &mannequin : y.get();
}

void bm_stage(benchmark::State& state, const std::string& stage, const std::string& which) {
  const body::Body* body = load(which);
  if (!body) {
    state.SkipWithError("../shared/assets/ybot.glb not found");
    return;
  }
  const build::BuildConfig config = build::BuildConfig::defaults();
  const levelset::LevelSet ls = levelset::run_level_set(config.level_set, *body);
  const tetmesh::TetMesh mesh = tetmesh::run_red_green(config.red_green, ls);
  for (auto _ : state) {
    if (stage == "level_set") {
      benchmark::DoNotOptimize(levelset::run_level_set(config.level_set, *body));
    } else if (stage == "mesh") {
      benchmark::DoNotOptimize(tetmesh::run_red_green(config.red_green, ls));
    } else if (stage == "weights") {
      benchmark::DoNotOptimize(skinning::run_tet_weights(config.weights, mesh, *body, ls));
    } else {
      benchmark::DoNotOptimize(build::run_build(config, *body, nullptr));
    }
  }
  state.counters["tets"] = double(mesh.num_tets());
  state.counters["tets/s"] = benchmark::Counter(double(mesh.num_tets()), benchmark::Counter::kIsIterationInvariantRate);
}

void register_all() {
  for (const char* which : {"mannequin", "ybot"}) {
    for (const char* stage : {"level_set", "mesh", "weights", "total"}) {
      benchmark::RegisterBenchmark((std::string("BM_build/") + stage + "/" + which).c_str(), bm_stage,
                                   std::string(stage), std::string(which))
          ->Unit(benchmark::kSecond)
          ->UseRealTime()
          ->Iterations(2);
    }
  }
}

}  // namespace
}  // namespace kdsm::bench

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  kdsm::bench::register_all();
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
