#pragma once
// The Hybrid method (paper §6; DESIGN.md §6), CPU.
//
//   1. A vertex with one parent takes Method 1's value. With several, the parent whose
//      u^m is nearest Method 2's u^m(θ), if within `threshold`; else, and with none, the
//      vertex is undefined.
//   2. Rounds: Poisson morph of Method 2's result toward the defined vertices — the
//      correction δ = u^m − u^m_2 is fixed at defined vertices and harmonic (uniform or
//      cotangent weights, kernels/poisson_jacobi.h) elsewhere — then validation of the
//      undefined vertices (`validation`, below). Until a round validates none (at most
//      max_rounds).
//   3. The rest keep their morphed values.
// The paper (§6): "the resulting predictions may contain significant errors, and thus we
// only validate those that are within a threshold (1 cm) of the results of Method 2". Two
// readings, HybridValidation:
//   kParentNearMorph (default): a vertex one of whose parents lies within `threshold` of
//     its morphed position is validated with the nearest such parent: Method 1's value,
//     exact against the ground truth, where the morph says which parent is right.
//   kMorphNearMethod2 (the paper's words): a vertex whose morphed position lies within
//     `threshold` of Method 2's is validated with its morphed value, fixed for the next
//     round's morph.
// The default keeps Method 1's zero-error value wherever the morph can pick a parent;
// the literal reading fixes morphed values, which carry the morph's error (Table 1 of a
// run under each: bench/RESULTS.md, issue 20).
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "kernels/point_in_tet.h"
#include "kernels/poisson_jacobi.h"

namespace kdsm::embed {

enum class HybridValidation : uint8_t { kParentNearMorph, kMorphNearMethod2 };
const char* validation_name(HybridValidation v);  // "parent-near-morph", "morph-near-method2"
// The inverse; throws kdsm::Error (kUsage) naming the two.
HybridValidation parse_validation(const std::string& name);

struct HybridConfig {
  float threshold = 0.01f;  // metres
  HybridValidation validation = HybridValidation::kParentNearMorph;
  // The fallback guard (MethodsRunner, embed/methods.h): a vertex left morphed whose
  // morphed u^m, skinned through the KDSM, lands farther from the ground truth than Method
  // 2's u^m does takes Method 2's. The morph interpolates δ harmonically, and across a seam
  // of the parameterisation (cloth near the armpit embedded in arm tets on one side, in
  // torso tets on the other: u^m ~20 cm apart in the T-pose) it puts a vertex between two
  // sheets, where the KDSM moves like neither.
  bool guard = true;
  bool cotangent = false;   // the morph's Laplacian: uniform (default) or clamped cotangent
                            // weights over the rest cloth
  int max_rounds = 50;  // a safety cap: the paper repeats until a round validates none; a
                        // sample pose takes 21 rounds (Hybrid.TableOneShapeOnFiftySamplePoses)
  kernels::PoissonJacobiParams jacobi;
};

enum class HybridState : uint8_t { kSingle, kChosen, kValidated, kMorphed };
const char* state_name(HybridState s);  // "single", "chosen", "validated", "morphed"

struct HybridResult {
  std::vector<float> um;  // #P×3
  std::vector<float> d;   // #P×3
  std::vector<HybridState> state;
  size_t single = 0, chosen = 0, validated = 0, morphed = 0;
  size_t guarded = 0;  // of the morphed, those the guard gave Method 2's value
  int rounds = 0;
  // The morph's Jacobi solves (one a round): how many, how many stopped at
  // config.jacobi.max_sweeps without reaching the tolerance, and the most sweeps one took.
  uint32_t morph_solves = 0, morph_unconverged = 0, morph_most_sweeps = 0;
};

// parents: every vertex's surviving parents in the pose (Method1Result::parents); tets /
// rest_vertices / deformed_vertices: the KDSM at rest and in the pose; gt: the GT cloth (a
// parent's u^m is Σ λ v^m with λ of the GT vertex in it recomputed in double, as Method 1
// does); um2: Method 2's u^m(θ); rest_cloth: u^{m_o}; triangles: the cloth mesh; jacobi: the
// morph's solver (any backend; its system is set here, per round).
HybridResult run_hybrid(const HybridConfig& config, const kernels::TetCandidates& parents,
                        std::span<const uint32_t> tets, std::span<const float> rest_vertices,
                        std::span<const float> deformed_vertices, std::span<const float> gt,
                        std::span<const float> um2, std::span<const float> rest_cloth,
                        std::span<const uint32_t> triangles, kernels::PoissonJacobiKernel& jacobi,
                        const kernels::PoissonJacobiSystem* laplacian = nullptr);

// One pose's own inputs to the hybrid (run_hybrid's, per pose).
struct HybridInputs {
  const kernels::TetCandidates* parents = nullptr;
  std::span<const float> deformed_vertices, gt, um2;
};

// Several poses at once: per pose run_hybrid's result, with each round's morphs of the poses
// still going solved in one PoissonJacobiKernel::run_batch (one batch of Jacobi sweeps on the
// device for them all). The host work between the solves (the choice, each round's fields
// and validation) runs on `threads` threads, a pose each; the results do not depend on it.
std::vector<HybridResult> run_hybrid_batch(const HybridConfig& config, std::span<const HybridInputs> poses,
                                           std::span<const uint32_t> tets, std::span<const float> rest_vertices,
                                           std::span<const float> rest_cloth, std::span<const uint32_t> triangles,
                                           kernels::PoissonJacobiKernel& jacobi,
                                           const kernels::PoissonJacobiSystem* laplacian = nullptr, int threads = 1);

// The morph's Laplacian over the rest cloth as config asks (uniform or cotangent), every
// vertex free. It depends on the cloth alone: build it once and pass it to run_hybrid
// (which otherwise builds it per call).
kernels::PoissonJacobiSystem morph_laplacian(const HybridConfig& config, std::span<const float> rest_cloth,
                                      std::span<const uint32_t> triangles);

}  // namespace kdsm::embed
