// The Poisson morph's Jacobi solve (kernels/poisson_jacobi.h) against an Eigen direct solve
// of the same Dirichlet problem, on the sample shirt with free patches like the hybrid
// method's undefined regions. PoissonJacobiConformance.*: the Vulkan backend against the CPU
// oracle on the same inputs (the shirt, and seeded grids of sizes that are not multiples of
// the workgroup size with random weights).
#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstring>
#include <iostream>
#include <limits>
#include <map>
#include <set>
#include <random>

#include "base/error.h"
#include "kernels/kernels.h"
#include "kernels/poisson_jacobi.h"
#include "kernels/poisson_jacobi_vk.h"
#include "sample/mannequin.h"
#include "sample/tshirt.h"
#include "tests/vk_test_env.h"
#include "embed/morph_laplacian.h"

namespace kdsm {
namespace {

struct Problem {
  sample::Tshirt shirt;
  kernels::PoissonJacobiSystem system;
  std::vector<float> x;  // fixed values, free entries 0
};

// Free patches of `radius` around `patches` random vertices; the fixed vertices carry a
// smooth field (a few centimetres, like Method 1 − Method 2 corrections).
Problem make_problem(uint32_t seed, int patches, float radius) {
  static const sample::Tshirt shirt = sample::make_tshirt({}, sample::make_mannequin());
  Problem p;
  p.shirt = shirt;
  const size_t nv = shirt.vertices.size() / 3;
  p.system = embed::uniform_laplacian(shirt.triangles, nv);
  std::mt19937 rng(seed);
  std::uniform_int_distribution<size_t> pick(0, nv - 1);
  std::vector<size_t> centres;
  for (int i = 0; i < patches; ++i) centres.push_back(pick(rng));
  p.x.assign(3 * nv, 0.0f);
  for (size_t v = 0; v < nv; ++v) {
    const float* q = &shirt.vertices[3 * v];
    bool free = false;
    for (size_t c : centres) {
      const float* o = &shirt.vertices[3 * c];
      free |= std::hypot(q[0] - o[0], q[1] - o[1], q[2] - o[2]) < radius;
    }
    p.system.fixed[v] = !free;
    if (!free) {
      p.x[3 * v] = 0.03f * std::sin(7 * q[1]);
      p.x[3 * v + 1] = 0.02f * std::cos(5 * q[0]);
      p.x[3 * v + 2] = 0.01f * q[2];
    }
  }
  return p;
}

// The same system in double by a sparse LDLT over the free vertices.
std::vector<double> direct(const Problem& p) { return kernels::solve_direct(p.system, p.x); }

TEST(PoissonJacobi, ConvergesToTheDirectSolveAndNeverMovesDirichletVertices) {
  for (uint32_t seed : {1u, 2u}) {
    Problem p = make_problem(seed, 20, 0.04f);
    const std::vector<float> before = p.x;
    kernels::PoissonJacobiParams params;
    params.tolerance = 1e-8f;
    const kernels::PoissonJacobiReport r = kernels::jacobi_cpu(p.system, p.x, params);
    EXPECT_TRUE(r.converged) << r.sweeps << " sweeps, last change " << r.last_change;
    const std::vector<double> want = direct(p);
    // The reference itself: harmonic at every free vertex (Σ w (x_n − x_v) = 0).
    for (size_t v = 0; v < p.system.num_vertices(); ++v) {
      if (p.system.fixed[v]) continue;
      for (int c = 0; c < 3; ++c) {
        double sum = 0;
        for (uint32_t k = p.system.offsets[v]; k < p.system.offsets[v + 1]; ++k) {
          sum += p.system.weights[k] * (want[3 * p.system.neighbours[k] + size_t(c)] - want[3 * v + size_t(c)]);
        }
        ASSERT_LT(std::abs(sum), 1e-12) << "vertex " << v;
      }
    }
    double worst = 0, scale = 0;
    size_t free = 0;
    for (size_t v = 0; v < p.system.num_vertices(); ++v) {
      for (int c = 0; c < 3; ++c) {
        const size_t i = 3 * v + size_t(c);
        scale = std::max(scale, std::abs(want[i]));
        if (p.system.fixed[v]) {
          EXPECT_EQ(std::memcmp(&p.x[i], &before[i], sizeof(float)), 0) << "vertex " << v;
        } else {
          worst = std::max(worst, std::abs(double(p.x[i]) - want[i]));
        }
      }
      free += !p.system.fixed[v];
    }
    std::printf("seed %u: %zu free vertices, %u sweeps, max |jacobi − direct| %.3g m (field %.3g m)\n",
                seed, free, r.sweeps, worst, scale);
    EXPECT_GT(free, 200u);
    // The stop rule bounds the change per sweep, not the error: the error is the change
    // over (1 − spectral radius); for these 4 cm patches measured 1.3–2.3e-7 m.
    EXPECT_LT(worst, 1e-6);
  }
}

// Cotangent weights have linear precision on a flat mesh: with a linear field on the
// boundary, the harmonic interior is that linear field; uniform weights on the same jittered
// mesh are not. (A jittered triangular lattice: every angle near 60°, so no cotangent
// weight is negative and none is clamped — clamping would break the precision.)
TEST(PoissonJacobi, CotangentWeightsReproduceLinearFieldsOnAFlatMesh) {
  const int n = 24;
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> jitter(-0.15f, 0.15f);
  std::vector<float> v;
  std::vector<uint32_t> f;
  for (int y = 0; y <= n; ++y) {
    for (int x = 0; x <= n; ++x) {
      const bool edge = x == 0 || y == 0 || x == n || y == n;
      const float px = float(x) + 0.5f * float(y % 2), py = float(y) * 0.8660254f;
      v.insert(v.end(), {(px + (edge ? 0 : jitter(rng))) * 0.01f, (py + (edge ? 0 : jitter(rng))) * 0.01f, 0.0f});
    }
  }
  auto id = [&](int x, int y) { return uint32_t(y * (n + 1) + x); };
  for (int y = 0; y < n; ++y) {
    for (int x = 0; x < n; ++x) {
      if (y % 2 == 0) {  // the row above is shifted right by half a cell
        f.insert(f.end(), {id(x, y), id(x + 1, y), id(x, y + 1), id(x + 1, y), id(x + 1, y + 1), id(x, y + 1)});
      } else {
        f.insert(f.end(), {id(x, y), id(x + 1, y), id(x + 1, y + 1), id(x, y), id(x + 1, y + 1), id(x, y + 1)});
      }
    }
  }
  auto linear = [](const float* p, int c) { return 0.3f * p[0] - 0.7f * p[1] + 0.01f * float(c); };
  auto solve = [&](kernels::PoissonJacobiSystem s) {
    std::vector<float> x(v.size(), 0.0f);
    for (size_t i = 0; i < v.size() / 3; ++i) {
      const int gx = int(i % size_t(n + 1)), gy = int(i / size_t(n + 1));
      s.fixed[i] = gx == 0 || gy == 0 || gx == n || gy == n;
      for (int c = 0; c < 3; ++c) x[3 * i + size_t(c)] = s.fixed[i] ? linear(&v[3 * i], c) : 0.0f;
    }
    kernels::PoissonJacobiParams params;
    params.tolerance = 1e-9f;
    EXPECT_TRUE(kernels::jacobi_cpu(s, x, params).converged);
    double worst = 0;
    for (size_t i = 0; i < v.size() / 3; ++i) {
      for (int c = 0; c < 3; ++c) worst = std::max(worst, double(std::abs(x[3 * i + size_t(c)] - linear(&v[3 * i], c))));
    }
    return worst;
  };
  const kernels::PoissonJacobiSystem cot = embed::cotangent_laplacian(v, f, 0.0f);
  size_t boundary_zero = 0;
  for (float w : cot.weights) {
    EXPECT_GE(w, 0.0f);
    boundary_zero += w == 0.0f;
  }
  EXPECT_LT(boundary_zero, cot.weights.size() / 20);  // none clamped but along the border
  for (size_t a = 0; a < cot.num_vertices(); ++a) {  // symmetric
    for (uint32_t k = cot.offsets[a]; k < cot.offsets[a + 1]; ++k) {
      const uint32_t b = cot.neighbours[k];
      const auto first = cot.neighbours.begin() + cot.offsets[b], last = cot.neighbours.begin() + cot.offsets[b + 1];
      EXPECT_EQ(cot.weights[size_t(std::lower_bound(first, last, uint32_t(a)) - cot.neighbours.begin())], cot.weights[k]);
    }
  }
  const double with_cot = solve(cot), with_uniform = solve(embed::uniform_laplacian(f, v.size() / 3));
  std::printf("linear field on a jittered flat lattice: cotangent error %.3g, uniform %.3g\n", with_cot, with_uniform);
  EXPECT_LT(with_cot, 2e-5);
  EXPECT_GT(with_uniform, 20 * with_cot);
}

TEST(PoissonJacobi, AFieldThatIsAlreadyTheSolutionStaysPut) {
  Problem p = make_problem(3, 10, 0.03f);
  const std::vector<double> want = direct(p);
  for (size_t i = 0; i < p.x.size(); ++i) p.x[i] = float(want[i]);
  const std::vector<float> start = p.x;
  kernels::PoissonJacobiParams params;
  params.tolerance = 1e-6f;
  const kernels::PoissonJacobiReport r = kernels::jacobi_cpu(p.system, p.x, params);
  EXPECT_TRUE(r.converged);
  EXPECT_EQ(r.sweeps, params.check_every);  // converged at the first check
  for (size_t i = 0; i < p.x.size(); ++i) EXPECT_NEAR(p.x[i], start[i], 1e-6f);
}

// The CPU backend of the kernel interface (what the stages call) against the independent
// reference, the sparse direct solve, on cotangent weights and other patches than above.
// Its error is bounded by the stopping rule: when the changes of Jacobi's sweeps shrink by a
// factor ρ per sweep (measured from the last two checks), the error left after a change c
// is at most Σ_{k≥1} c·ρ^k = c·ρ / (1 − ρ); the bound is asserted with a factor 2 for the
// estimate of ρ, and is itself small (the test can fail: a kernel that stopped early or
// converged to another field is caught).
TEST(PoissonJacobi, TheCpuKernelMatchesTheDirectSolve) {
  Problem p = make_problem(4, 12, 0.04f);
  p.system = embed::cotangent_laplacian(p.shirt.vertices, p.shirt.triangles);
  const Problem fixed_from = make_problem(4, 12, 0.04f);
  p.system.fixed = fixed_from.system.fixed;
  kernels::PoissonJacobiParams params;
  params.tolerance = 1e-8f;
  auto cpu = kernels::make_jacobi_cpu();
  EXPECT_EQ(cpu->backend_name(), "cpu");
  cpu->set_system(p.system);
  std::vector<float> x = p.x;
  const kernels::PoissonJacobiReport r = cpu->run(x, params);
  ASSERT_TRUE(r.converged) << r.sweeps << " sweeps";
  ASSERT_GT(r.sweeps, 2 * params.check_every);
  EXPECT_GT(cpu->last_device_ms(), 0.0);
  // The change at the check before the last: the same start, check_every sweeps fewer.
  kernels::PoissonJacobiParams shorter = params;
  shorter.max_sweeps = r.sweeps - params.check_every;
  std::vector<float> y = p.x;
  const kernels::PoissonJacobiReport before = cpu->run(y, shorter);
  ASSERT_FALSE(before.converged);
  ASSERT_GT(before.last_change, r.last_change);
  const double rho = std::pow(double(r.last_change) / double(before.last_change), 1.0 / params.check_every);
  ASSERT_LT(rho, 1.0);
  const double bound = 2.0 * double(r.last_change) * rho / (1.0 - rho);
  const std::vector<double> want = direct(p);
  double worst = 0;
  size_t free = 0;
  for (size_t v = 0; v < p.system.num_vertices(); ++v) {
    free += !p.system.fixed[v];
    for (int c = 0; c < 3; ++c) {
      const size_t i = 3 * v + size_t(c);
      if (p.system.fixed[v]) {
        EXPECT_EQ(x[i], p.x[i]) << "fixed vertex " << v << " moved";
      } else {
        worst = std::max(worst, std::abs(double(x[i]) - want[i]));
      }
    }
  }
  std::printf("%zu free vertices, %u sweeps, ρ %.5f, max |kernel − direct| %.3g m, bound %.3g m\n", free,
              r.sweeps, rho, worst, bound);
  EXPECT_GT(free, 100u);
  // Float rounding of the iterate adds ~1e-9 m (2⁻²⁴ of centimetre values) to the bound.
  EXPECT_LT(worst, bound + 1e-8);
  EXPECT_LT(bound, 1e-5);
}

// Every malformed system and parameter set is refused with stage "morph", kind kInput.
TEST(PoissonJacobi, KernelsRejectBadSystemsAndParameters) {
  const uint32_t triangles[] = {0, 1, 2, 1, 3, 2};
  const kernels::PoissonJacobiSystem good = embed::uniform_laplacian(triangles, 4);
  auto expect_input_error = [](auto&& call, const char* what) {
    try {
      call();
      ADD_FAILURE() << what << ": no error";
    } catch (const Error& e) {
      EXPECT_EQ(e.stage(), "morph") << what;
      EXPECT_EQ(e.kind(), ErrorKind::kInput) << what << ": " << e.what();
    }
  };
  auto cpu = kernels::make_jacobi_cpu();
  std::vector<float> x(12, 0.0f);
  expect_input_error([&] { cpu->run(x, {}); }, "run before set_system");
  auto broken = [&](auto change, const char* what) {
    kernels::PoissonJacobiSystem s = good;
    change(s);
    expect_input_error([&] { cpu->set_system(s); }, what);
  };
  broken([](kernels::PoissonJacobiSystem& s) { s.offsets.pop_back(); }, "short offsets");
  broken([](kernels::PoissonJacobiSystem& s) { s.offsets[0] = 1; }, "offsets not from 0");
  broken([](kernels::PoissonJacobiSystem& s) { std::swap(s.offsets[1], s.offsets[2]); },
         "decreasing offsets");
  broken([](kernels::PoissonJacobiSystem& s) { s.neighbours.push_back(0); }, "offsets not to #E");
  broken([](kernels::PoissonJacobiSystem& s) { s.weights.pop_back(); }, "missing weight");
  broken([](kernels::PoissonJacobiSystem& s) { s.neighbours[3] = 4; }, "neighbour out of range");
  broken([](kernels::PoissonJacobiSystem& s) { s.weights[2] = -1.0f; }, "negative weight");
  broken([](kernels::PoissonJacobiSystem& s) { s.weights[2] = std::numeric_limits<float>::quiet_NaN(); },
         "NaN weight");
  broken([](kernels::PoissonJacobiSystem& s) { s.weights[2] = std::numeric_limits<float>::infinity(); },
         "infinite weight");
  cpu->set_system(good);
  std::vector<float> wrong(11, 0.0f);
  expect_input_error([&] { cpu->run(wrong, {}); }, "x of 11 floats");
  for (const auto& [omega, tolerance, check_every] :
       {std::tuple{0.9f, 1e-6f, 0u}, {0.0f, 1e-6f, 8u}, {2.0f, 1e-6f, 8u}, {0.9f, -1.0f, 8u},
        {0.9f, std::numeric_limits<float>::quiet_NaN(), 8u}}) {
    kernels::PoissonJacobiParams params;
    params.omega = omega;
    params.tolerance = tolerance;
    params.check_every = check_every;
    expect_input_error([&] { cpu->run(x, params); }, "bad parameters");
  }
  EXPECT_NO_THROW(cpu->run(x, {}));
}

class PoissonJacobiConformance : public ::testing::Test {
 protected:
  void SetUp() override { KDSM_REQUIRE_VULKAN(); }
  void TearDown() override { test::expect_no_validation_messages(); }
};

// A seeded r×c grid of triangles plus one isolated vertex (no neighbours, free: the w = 0
// branch), #V not a multiple of 32, 64 or 128; symmetric random weights in [0, 2), one in
// ten exactly 0; the boundary and a random 30% fixed at random values, free entries a random
// initial guess.
Problem grid_problem(uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> side(5, 60);
  int rows = 0, cols = 0;
  size_t nv = 0;
  do {
    rows = side(rng);
    cols = side(rng);
    nv = size_t(rows * cols) + 1;
  } while (nv % 32 == 0);
  std::vector<uint32_t> triangles;
  auto id = [&](int r, int c) { return uint32_t(r * cols + c); };
  for (int r = 0; r + 1 < rows; ++r) {
    for (int c = 0; c + 1 < cols; ++c) {
      triangles.insert(triangles.end(), {id(r, c), id(r, c + 1), id(r + 1, c)});
      triangles.insert(triangles.end(), {id(r, c + 1), id(r + 1, c + 1), id(r + 1, c)});
    }
  }
  Problem p;
  p.system = embed::uniform_laplacian(triangles, nv);
  std::uniform_real_distribution<float> weight(0.0f, 2.0f), value(-0.05f, 0.05f), unit(0, 1);
  std::map<std::pair<uint32_t, uint32_t>, float> edge_weight;
  for (size_t v = 0; v < nv; ++v) {
    for (uint32_t k = p.system.offsets[v]; k < p.system.offsets[v + 1]; ++k) {
      const uint32_t n = p.system.neighbours[k];
      const auto key = std::minmax(uint32_t(v), n);
      auto [it, inserted] = edge_weight.try_emplace({key.first, key.second}, 0.0f);
      if (inserted) it->second = unit(rng) < 0.1f ? 0.0f : weight(rng);
      p.system.weights[k] = it->second;
    }
  }
  p.x.resize(3 * nv);
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      const bool boundary = r == 0 || c == 0 || r + 1 == rows || c + 1 == cols;
      p.system.fixed[id(r, c)] = boundary || unit(rng) < 0.3f;
    }
  }
  for (float& v : p.x) v = value(rng);
  return p;
}

// The shirt problem with a seeded random initial guess in its free entries (the same guess
// goes to both backends).
Problem shirt_problem(uint32_t seed) {
  Problem p = make_problem(seed, 20, 0.04f);
  std::mt19937 rng(seed + 1000);
  std::uniform_real_distribution<float> value(-0.03f, 0.03f);
  for (size_t v = 0; v < p.system.num_vertices(); ++v) {
    if (p.system.fixed[v]) continue;
    for (int c = 0; c < 3; ++c) p.x[3 * v + size_t(c)] = value(rng);
  }
  return p;
}

// Submits of a Vulkan run of `batches` sweep batches (each up to a check or max_sweeps):
// 1, 2, 4, … batches up to `most` to a submit, then the copy-only read-back.
uint32_t expected_submits(uint32_t batches, uint32_t most) {
  uint32_t submits = 1;
  for (uint32_t budget = 1; batches > 0; budget = std::min(2 * budget, most), ++submits) {
    batches -= std::min(batches, budget);
  }
  return submits;
}

struct Agreement {
  size_t not_bit_equal = 0;
  double max_relative = 0;  // over free entries
};

// got vs want entry by entry: fixed entries bit-equal to `start`, free ones within
// `relative` of want (relative to max(|want_i|, 1e-3 · the field's largest value), so an
// entry near zero of a field of centimetres is not held to ulps of zero).
Agreement compare(const Problem& p, const std::vector<float>& start, const std::vector<float>& want,
                  const std::vector<float>& got, double relative, const std::string& what) {
  Agreement a;
  double scale = 0;
  for (float v : want) scale = std::max(scale, double(std::abs(v)));
  for (size_t v = 0; v < p.system.num_vertices(); ++v) {
    for (int c = 0; c < 3; ++c) {
      const size_t i = 3 * v + size_t(c);
      if (p.system.fixed[v]) {
        EXPECT_EQ(std::bit_cast<uint32_t>(got[i]), std::bit_cast<uint32_t>(start[i]))
            << what << ": fixed vertex " << v << " moved";
        continue;
      }
      a.not_bit_equal += std::bit_cast<uint32_t>(got[i]) != std::bit_cast<uint32_t>(want[i]);
      const double d = std::abs(double(got[i]) - double(want[i])) /
                       std::max(double(std::abs(want[i])), 1e-3 * scale);
      EXPECT_TRUE(d <= relative) << what << ": vertex " << v << " component " << c << ": "
                                 << got[i] << " vs " << want[i];
      a.max_relative = std::max(a.max_relative, std::isnan(d) ? INFINITY : d);
    }
  }
  return a;
}

// The last bits of the device's division may differ on a GPU (poisson_jacobi.comp); over
// 64 sweeps of a contraction such differences stay at a few ulps (1 ulp = 6e-8 relative).
constexpr double kIterateRelative = 1e-5;

TEST_F(PoissonJacobiConformance, IteratesAfterKSweepsMatchTheCpu) {
  std::vector<Problem> problems;
  for (uint32_t seed : {1u, 2u}) problems.push_back(shirt_problem(seed));
  for (uint32_t seed : {11u, 12u, 13u}) problems.push_back(grid_problem(seed));
  kernels::PoissonJacobiVkOptions narrow;
  narrow.workgroup_size = 32;
  // One kernel per workgroup size for every problem: its buffers hold the last one's data.
  std::unique_ptr<kernels::PoissonJacobiKernel> gpus[] = {kernels::make_jacobi_vk(),
                                                   kernels::make_jacobi_vk(narrow)};
  auto cpu = kernels::make_jacobi_cpu();
  size_t entries = 0, not_bit_equal = 0, runs = 0;
  double max_relative = 0;
  for (size_t n = 0; n < problems.size(); ++n) {
    const Problem& p = problems[n];
    cpu->set_system(p.system);
    for (auto& gpu : gpus) gpu->set_system(p.system);
    for (uint32_t k : {1u, 7u, 64u}) {
      for (uint32_t check_every : {8u, 3u, 1u}) {
        kernels::PoissonJacobiParams params;
        params.tolerance = 0;  // never converges: exactly k sweeps
        params.max_sweeps = k;
        params.check_every = check_every;
        std::vector<float> want = p.x;
        const kernels::PoissonJacobiReport r = cpu->run(want, params);
        ASSERT_EQ(r.sweeps, k);
        for (auto& gpu : gpus) {
          const std::string what = "problem " + std::to_string(n) + " (" +
                                   std::to_string(p.system.num_vertices()) + " vertices), " +
                                   std::to_string(k) + " sweeps, check every " +
                                   std::to_string(check_every);
          std::vector<float> got = p.x;
          kernels::jacobi_vk_fill_iterates(*gpu, std::numeric_limits<float>::quiet_NaN());
          const kernels::PoissonJacobiReport g = gpu->run(got, params);
          EXPECT_EQ(g.sweeps, k) << what;
          EXPECT_FALSE(g.converged) << what;
          // The checked change is one sweep's max over the same iterates.
          EXPECT_NEAR(g.last_change, r.last_change, kIterateRelative * r.last_change) << what;
          const Agreement a = compare(p, p.x, want, got, kIterateRelative, what);
          const kernels::PoissonJacobiVkStats stats = kernels::jacobi_vk_stats(*gpu);
          EXPECT_EQ(stats.submits, expected_submits((k + check_every - 1) / check_every, 8)) << what;
          entries += 3 * p.system.num_vertices();
          not_bit_equal += a.not_bit_equal;
          max_relative = std::max(max_relative, a.max_relative);
          ++runs;
        }
      }
    }
  }
  std::cout << "[ report   ] " << runs << " runs, " << entries << " entries, " << not_bit_equal
            << " free entries not bit-equal, max relative difference " << max_relative << "\n";
  RecordProperty("not_bit_equal", std::to_string(not_bit_equal));
  RecordProperty("max_relative", std::to_string(max_relative));
}

TEST_F(PoissonJacobiConformance, ConvergedRunsTakeTheCpuSweepsAndMatchTheDirectSolve) {
  auto cpu = kernels::make_jacobi_cpu();
  // The stop rule runs on the device, several checks to a submit: any number of them gives
  // the CPU's sweeps and bits, in the submits expected_submits counts.
  for (uint32_t per_submit : {1u, 3u, 8u}) {
    kernels::PoissonJacobiVkOptions options;
    options.checks_per_submit = per_submit;
    auto gpu = kernels::make_jacobi_vk(options);
    EXPECT_EQ(gpu->backend_name(), "vulkan");
    for (uint32_t seed : {1u, 2u}) {
      const Problem p = make_problem(seed, 20, 0.04f);
      kernels::PoissonJacobiParams params;
      params.tolerance = 1e-8f;  // as the CPU test
      cpu->set_system(p.system);
      gpu->set_system(p.system);
      std::vector<float> want = p.x, got = p.x;
      const kernels::PoissonJacobiReport r = cpu->run(want, params);
      kernels::jacobi_vk_fill_iterates(*gpu, std::numeric_limits<float>::quiet_NaN());
      const auto t0 = std::chrono::steady_clock::now();
      const kernels::PoissonJacobiReport g = gpu->run(got, params);
      const double gpu_wall =
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      const std::string what = "seed " + std::to_string(seed) + ", " + std::to_string(per_submit) + " checks a submit";
      EXPECT_TRUE(r.converged) << what;
      EXPECT_TRUE(g.converged) << what;
      EXPECT_EQ(g.sweeps, r.sweeps) << what;
      EXPECT_NEAR(g.last_change, r.last_change, kIterateRelative * r.last_change) << what;
      const Agreement a = compare(p, p.x, want, got, kIterateRelative, what);
      const std::vector<double> exact = direct(p);
      double worst = 0;
      for (size_t i = 0; i < exact.size(); ++i) {
        worst = std::max(worst, std::abs(double(got[i]) - exact[i]));
      }
      EXPECT_LT(worst, 1e-6) << what;  // the CPU test's bound and reason
      const kernels::PoissonJacobiVkStats stats = kernels::jacobi_vk_stats(*gpu);
      const uint32_t checks = r.sweeps / params.check_every;
      EXPECT_EQ(stats.submits, expected_submits(checks, per_submit)) << what;
      std::cout << "[ report   ] " << what << ": " << p.system.num_vertices() << " vertices, "
                << g.sweeps << " sweeps; cpu " << cpu->last_device_ms() << " ms, vulkan "
                << gpu->last_device_ms() << " ms device / " << gpu_wall << " ms wall in "
                << stats.submits << " submits; " << a.not_bit_equal
                << " free entries not bit-equal, max relative " << a.max_relative
                << ", max |vulkan − direct| " << worst << " m\n";
    }
  }
}

// The hybrid sets the same Laplacian with other fixed vertices before every solve: only the
// mask's free vertices go up (a list, what the sweeps visit), with the run's first submit,
// and the solve is the CPU's on the new mask. A system with other weights goes up whole.
TEST_F(PoissonJacobiConformance, ANewMaskOnTheSameLaplacianSendsOnlyItsFreeVertices) {
  auto gpu = kernels::make_jacobi_vk();
  auto cpu = kernels::make_jacobi_cpu();
  Problem p = shirt_problem(31);
  const size_t nv = p.system.num_vertices();
  kernels::PoissonJacobiParams params;
  params.tolerance = 0;
  params.max_sweeps = 24;
  std::mt19937 rng(31);
  for (int round = 0; round < 3; ++round) {
    if (round == 1) {  // other fixed vertices, the same Laplacian
      for (uint8_t& f : p.system.fixed) f = uint8_t(rng() % 3 == 0);
    } else if (round == 2) {  // other weights
      for (float& w : p.system.weights) w *= 1.5f;
    }
    const kernels::KernelTally before = gpu->tally();
    cpu->set_system(p.system);
    gpu->set_system(p.system);
    const uint64_t set_up = gpu->tally().bytes_up - before.bytes_up;
    std::vector<float> want = p.x, got = p.x;
    cpu->run(want, params);
    kernels::jacobi_vk_fill_iterates(*gpu, std::numeric_limits<float>::quiet_NaN());
    const kernels::KernelTally mid = gpu->tally();
    gpu->run(got, params);
    const uint64_t run_up = gpu->tally().bytes_up - mid.bytes_up;
    const uint64_t run_down = gpu->tally().bytes_down - mid.bytes_down;
    const std::string what = "round " + std::to_string(round);
    compare(p, p.x, want, got, kIterateRelative, what);
    // A run sends what its sweeps read of x — the free vertices and their neighbours, each
    // with its index — and its 32-byte state (zeroed, and the sweeps' workgroup counts).
    const uint64_t free = uint64_t(std::count(p.system.fixed.begin(), p.system.fixed.end(), uint8_t(0)));
    ASSERT_GT(free, 0u);
    ASSERT_LT(free, nv);
    std::vector<uint8_t> read(nv, 0);
    for (size_t v = 0; v < nv; ++v) {
      if (p.system.fixed[v]) continue;
      read[v] = 1;
      for (uint32_t k = p.system.offsets[v]; k < p.system.offsets[v + 1]; ++k) read[p.system.neighbours[k]] = 1;
    }
    const uint64_t needed = uint64_t(std::count(read.begin(), read.end(), uint8_t(1)));
    ASSERT_LT(needed, nv);  // less than x
    const uint64_t run_bytes = 16 * needed + 32;
    if (round == 1) {
      EXPECT_EQ(set_up, 0u) << what;                  // deferred to the run
      EXPECT_EQ(run_up, run_bytes + free * 4) << what;  // and the free list
    } else {
      EXPECT_GT(set_up, (nv + 1) * 4 + free * 4) << what;  // offsets, neighbours, weights, free list
      EXPECT_EQ(run_up, run_bytes) << what;
    }
    // Down: the 16-byte state after each sweeping submit, then the free vertices' values.
    EXPECT_EQ(run_down, 16 * (kernels::jacobi_vk_stats(*gpu).submits - 1) + free * 12) << what;
  }
}

// Fields with their own masks solved side by side (run_batch): each field's iterate, sweep
// count and report are those of set_system with its mask and run() on the CPU, though they
// stop at different checks; the wait is per submit for the batch (fewer submits than the
// fields' runs one by one); the kept mask is left as it was.
TEST_F(PoissonJacobiConformance, ABatchOfFieldsStopsEachByItsOwnRule) {
  auto gpu = kernels::make_jacobi_vk();
  auto cpu = kernels::make_jacobi_cpu();
  Problem p = shirt_problem(41);
  const size_t nv = p.system.num_vertices();
  kernels::PoissonJacobiParams params;
  params.tolerance = 1e-6f;
  params.max_sweeps = 400;  // some fields stop at the cap
  std::mt19937 rng(41);
  std::uniform_real_distribution<float> value(-0.03f, 0.03f);
  const int fields = 6;
  std::vector<std::vector<uint8_t>> masks;
  std::vector<std::vector<float>> starts;
  for (int b = 0; b < fields; ++b) {
    Problem q = make_problem(100 + uint32_t(b), 5 + 7 * b, 0.02f + 0.01f * float(b));
    for (size_t v = 0; v < nv; ++v) {
      if (q.system.fixed[v]) continue;
      for (int c = 0; c < 3; ++c) q.x[3 * v + size_t(c)] = value(rng);
    }
    masks.push_back(q.system.fixed);
    starts.push_back(q.x);
  }
  gpu->set_system(p.system);  // the kept mask: p's
  std::vector<std::vector<float>> got = starts;
  kernels::jacobi_vk_fill_iterates(*gpu, std::numeric_limits<float>::quiet_NaN());
  const std::vector<std::span<const uint8_t>> mask_spans(masks.begin(), masks.end());
  std::vector<std::span<float>> field_spans(got.begin(), got.end());
  const kernels::KernelTally before = gpu->tally();
  const std::vector<kernels::PoissonJacobiReport> reports = gpu->run_batch(mask_spans, field_spans, params);
  const kernels::KernelTally batch = gpu->tally() - before;
  ASSERT_EQ(reports.size(), size_t(fields));
  std::set<uint32_t> sweep_counts;
  uint32_t one_by_one = 0;
  for (int b = 0; b < fields; ++b) {
    Problem q = p;
    q.system.fixed = masks[size_t(b)];
    cpu->set_system(q.system);
    std::vector<float> want = starts[size_t(b)];
    const kernels::PoissonJacobiReport r = cpu->run(want, params);
    const std::string what = "field " + std::to_string(b);
    EXPECT_EQ(reports[size_t(b)].sweeps, r.sweeps) << what;
    EXPECT_EQ(reports[size_t(b)].converged, r.converged) << what;
    EXPECT_EQ(std::bit_cast<uint32_t>(reports[size_t(b)].last_change), std::bit_cast<uint32_t>(r.last_change)) << what;
    compare(q, starts[size_t(b)], want, got[size_t(b)], kIterateRelative, what);
    sweep_counts.insert(r.sweeps);
    one_by_one += expected_submits((r.sweeps + params.check_every - 1) / params.check_every, 8);
  }
  EXPECT_GE(sweep_counts.size(), 3u);  // the fields stop at different checks
  EXPECT_EQ(batch.runs, 1u);
  EXPECT_LT(batch.submits, one_by_one);
  // The kept mask is p's still: run() gives the CPU's answer on p.
  std::vector<float> want = p.x, again = p.x;
  cpu->set_system(p.system);
  cpu->run(want, params);
  gpu->run(again, params);
  compare(p, p.x, want, again, kIterateRelative, "the kept mask after a batch");
  // A mask of the wrong size is refused.
  std::vector<uint8_t> short_mask(nv - 1, 0);
  const std::span<const uint8_t> bad[1] = {short_mask};
  EXPECT_THROW(gpu->run_batch(bad, std::span(field_spans).subspan(0, 1), params), Error);
}

TEST_F(PoissonJacobiConformance, EdgeCasesMatchTheCpu) {
  auto gpu = kernels::make_jacobi_vk();
  auto cpu = kernels::make_jacobi_cpu();
  const Problem p = grid_problem(21);
  cpu->set_system(p.system);
  gpu->set_system(p.system);
  // No sweeps: x unchanged. A field that is its own fixed point stops at the first check.
  kernels::PoissonJacobiParams params;
  params.max_sweeps = 0;
  std::vector<float> got = p.x;
  EXPECT_EQ(gpu->run(got, params).sweeps, 0u);
  EXPECT_EQ(got, p.x);
  params = {};
  std::vector<float> want = p.x;
  cpu->run(want, params);  // converged
  got = want;
  std::vector<float> again = want;
  const kernels::PoissonJacobiReport r = cpu->run(again, params);
  const kernels::PoissonJacobiReport g = gpu->run(got, params);
  EXPECT_TRUE(g.converged);
  EXPECT_EQ(g.sweeps, r.sweeps);
  EXPECT_EQ(g.sweeps, params.check_every);
  compare(p, want, again, got, kIterateRelative, "at the solution");
  // An empty system: nothing to sweep, converged at the first check.
  kernels::PoissonJacobiSystem empty;
  empty.offsets = {0};
  gpu->set_system(empty);
  std::vector<float> none;
  const kernels::PoissonJacobiReport e = gpu->run(none, {});
  EXPECT_TRUE(e.converged);
  EXPECT_EQ(e.sweeps, kernels::PoissonJacobiParams{}.check_every);
}

TEST_F(PoissonJacobiConformance, KernelsHaveAJacobiOnEitherBackend) {
  for (kernels::Backend backend : {kernels::Backend::kCpu, kernels::Backend::kVulkan}) {
    kernels::KernelOptions options;
    options.backend = backend;
    const kernels::Kernels k = kernels::make_kernels(options);
    ASSERT_TRUE(k.jacobi);
    EXPECT_EQ(k.jacobi->backend_name(), kernels::to_string(backend));
  }
}

}  // namespace
}  // namespace kdsm
