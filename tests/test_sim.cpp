// The cloth simulator (src/sim/cloth_sim.h) against physics a reader can check by hand, and
// its data-parallel global step (kernels/pd_chebyshev.h) against a direct solve.
#include <gtest/gtest.h>
#include <omp.h>

#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <map>
#include <random>

#include "base/error.h"
#include "kernels/pd_chebyshev.h"
#include "sim/cloth_sim.h"
#include "sim/piercing.h"
#include "sim/self_collision.h"
#include "sim/sparse_ldlt.h"

namespace kdsm {
namespace {

constexpr double kPi = 3.14159265358979323846;

// A rectangular sheet of nx × ny vertices, `width` × `height` metres, in the plane spanned
// by `u` (along x indices) and `v` (along y indices) from `origin`, alternating diagonals.
struct Sheet {
  std::vector<float> vertices;
  std::vector<uint32_t> triangles;
  int nx = 0, ny = 0;
  uint32_t id(int i, int j) const { return uint32_t(j * nx + i); }
};

Sheet make_sheet(int nx, int ny, double width, double height, const Eigen::Vector3d& origin,
                 const Eigen::Vector3d& u, const Eigen::Vector3d& v) {
  Sheet s;
  s.nx = nx;
  s.ny = ny;
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const Eigen::Vector3d p = origin + u * (width * i / (nx - 1)) + v * (height * j / (ny - 1));
      for (int c = 0; c < 3; ++c) s.vertices.push_back(float(p[c]));
    }
  }
  for (int j = 0; j + 1 < ny; ++j) {
    for (int i = 0; i + 1 < nx; ++i) {
      const uint32_t a = s.id(i, j), b = s.id(i + 1, j), c = s.id(i + 1, j + 1), d = s.id(i, j + 1);
      if ((i + j) % 2 == 0) {
        s.triangles.insert(s.triangles.end(), {a, b, c, a, c, d});
      } else {
        s.triangles.insert(s.triangles.end(), {a, b, d, b, c, d});
      }
    }
  }
  return s;
}

Eigen::Vector3d position(const sim::ClothSim& s, size_t v) {
  const auto x = s.positions();
  return {x[3 * v], x[3 * v + 1], x[3 * v + 2]};
}

// GarmentCodeData's settle rule: at most 1.5 % of vertices moved more than 0.3 mm in the
// last frame.
bool settled(const sim::ClothSim& s, const std::vector<double>& before) {
  size_t moving = 0;
  for (size_t v = 0; v < s.num_vertices(); ++v) {
    const Eigen::Vector3d d(s.positions()[3 * v] - before[3 * v], s.positions()[3 * v + 1] - before[3 * v + 1],
                            s.positions()[3 * v + 2] - before[3 * v + 2]);
    moving += d.norm() > 3e-4;
  }
  return double(moving) <= 0.015 * double(s.num_vertices());
}

// The Chebyshev global step against the direct (sparse LDLT, double) solution of the same
// system, with and without a contact diagonal. Chebyshev's theorem bounds the error in the
// energy norm: ‖e_k‖_A ≤ 2 c^k ‖e_0‖_A, c = (√κ − 1)/(√κ + 1), κ = upper / lower, for every
// k, given that the interval holds the spectrum; the float iterate adds ~1e-7 relative.
TEST(PdChebyshev, MeetsChebyshevsBoundAndConvergesToTheDirectSolve) {
  const Sheet sheet = make_sheet(23, 17, 0.5, 0.4, {0, 0, 0}, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY());
  const sim::ClothSim cloth(sheet.vertices, sheet.triangles);
  const kernels::PdChebyshevSystem& s = cloth.system();
  ASSERT_NO_THROW(kernels::validate_pd_system(s));
  const size_t n = s.num_vertices();
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<float> b(3 * n), extra(n, 0.0f);
  for (float& x : b) x = u(rng);
  for (size_t i = 0; i < n; i += 7) extra[i] = 100 * s.diagonal[i];  // contacts
  const double kappa = s.upper / s.lower, c = (std::sqrt(kappa) - 1) / (std::sqrt(kappa) + 1);
  for (const bool with_extra : {false, true}) {
    const std::span<const float> e = with_extra ? std::span<const float>(extra) : std::span<const float>();
    std::vector<Eigen::Triplet<double>> t;
    for (size_t i = 0; i < n; ++i) {
      t.emplace_back(int(i), int(i), double(s.diagonal[i]) + (with_extra ? double(extra[i]) : 0.0));
      for (uint32_t k = s.offsets[i]; k < s.offsets[i + 1]; ++k) t.emplace_back(int(i), int(s.neighbours[k]), double(s.values[k]));
    }
    const Eigen::Index dim = Eigen::Index(n);
    Eigen::SparseMatrix<double> a(dim, dim);
    a.setFromTriplets(t.begin(), t.end());
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(a);
    ASSERT_EQ(ldlt.info(), Eigen::Success);
    Eigen::MatrixXd want(dim, 3);
    for (int k = 0; k < 3; ++k) {
      Eigen::VectorXd rhs(dim);
      for (size_t i = 0; i < n; ++i) rhs[Eigen::Index(i)] = b[3 * i + size_t(k)];
      want.col(k) = ldlt.solve(rhs);
    }
    auto energy = [&](const Eigen::MatrixXd& err) { return std::sqrt((err.transpose() * (a * err)).trace()); };
    const double e0 = energy(want);  // from x = 0
    for (const uint32_t iterations : {8u, 32u, 128u, 512u, 2048u}) {
      std::vector<float> x(3 * n, 0.0f);
      kernels::pd_chebyshev_cpu(s, e, b, x, iterations);
      Eigen::MatrixXd err(dim, 3);
      double worst = 0;
      for (size_t i = 0; i < n; ++i) {
        for (int k = 0; k < 3; ++k) {
          err(Eigen::Index(i), k) = double(x[3 * i + size_t(k)]) - want(Eigen::Index(i), k);
          worst = std::max(worst, std::abs(err(Eigen::Index(i), k)));
        }
      }
      const double ek = energy(err), bound = 2 * std::pow(c, iterations);
      std::printf("%s, %4u Chebyshev steps: ‖e‖_A / ‖e₀‖_A = %.3g, bound %.3g; max |x − direct| / max |direct| = %.3g\n",
                  with_extra ? "with contacts" : "free", iterations, ek / e0, bound, worst / want.cwiseAbs().maxCoeff());
      EXPECT_LE(ek / e0, bound + 1e-6) << iterations;
      if (iterations == 2048) {
        EXPECT_LT(worst / want.cwiseAbs().maxCoeff(), 1e-5);
      }
    }
  }
}

// The direct solve's interleaved sweeps give Eigen's own solve, column by column, on a
// sheet's matrix with random contact diagonals.
TEST(SparseLdlt3, SolvesAsEigensLdltDoes) {
  const Sheet sheet = make_sheet(24, 17, 0.5, 0.35, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY());
  const sim::ClothSim cloth(sheet.vertices, sheet.triangles);
  const kernels::PdChebyshevSystem& s = cloth.system();
  const size_t n = s.num_vertices();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1, 1), pick(0, 1);
  std::vector<Eigen::Triplet<double>> t;
  for (size_t i = 0; i < n; ++i) {
    const double extra = pick(rng) < 0.2 ? 100 * double(s.diagonal[i]) : 0.0;
    t.emplace_back(int(i), int(i), double(s.diagonal[i]) + extra);
    for (uint32_t k = s.offsets[i]; k < s.offsets[i + 1]; ++k) t.emplace_back(int(i), int(s.neighbours[k]), double(s.values[k]));
  }
  Eigen::SparseMatrix<double> a{Eigen::Index(n), Eigen::Index(n)};
  a.setFromTriplets(t.begin(), t.end());
  const sim::SparseLdlt3 mine(a);
  EXPECT_EQ(mine.size(), n);
  EXPECT_GT(mine.nonzeros(), s.neighbours.size() / 2);  // at least A's lower half
  const Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> eigen(a);
  ASSERT_EQ(eigen.info(), Eigen::Success);
  std::vector<double> x(3 * n, std::nan("")), work;
  Eigen::MatrixXd rhs(Eigen::Index(n), 3);
  for (size_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) x[3 * i + size_t(c)] = rhs(Eigen::Index(i), c) = u(rng);
  }
  mine.solve(x, work);
  double worst = 0, scale = 0;
  for (int c = 0; c < 3; ++c) {
    const Eigen::VectorXd want = eigen.solve(Eigen::VectorXd(rhs.col(c)));
    for (size_t i = 0; i < n; ++i) {
      worst = std::max(worst, std::abs(x[3 * i + size_t(c)] - want[Eigen::Index(i)]));
      scale = std::max(scale, std::abs(want[Eigen::Index(i)]));
    }
  }
  EXPECT_LT(worst, 1e-12 * scale);
  // And it solves the system: the residual of A x = b.
  Eigen::MatrixXd sol(Eigen::Index(n), 3);
  for (size_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) sol(Eigen::Index(i), c) = x[3 * i + size_t(c)];
  }
  EXPECT_LT((a * sol - rhs).cwiseAbs().maxCoeff(), 1e-9 * rhs.cwiseAbs().maxCoeff() * double(s.upper));
  std::vector<double> wrong(3 * n - 3);
  EXPECT_THROW(mine.solve(wrong, work), Error);
}

// Past 65 536 unknowns the factor keeps its rows as 32-bit indices (below, as 16-bit ones,
// as in the test above): the same solve. A chain with random long links, diagonally
// dominant, of 70 001 unknowns.
TEST(SparseLdlt3, SolvesAsEigensLdltDoesPastSixteenBitRows) {
  const int n = 70001;
  std::mt19937 rng(12);
  std::uniform_real_distribution<double> u(-1, 1);
  std::uniform_int_distribution<int> any(0, n - 1);
  std::vector<Eigen::Triplet<double>> t;
  std::vector<double> diagonal(size_t(n), 1.0);
  auto link = [&](int i, int j, double w) {
    t.emplace_back(i, j, -w);
    t.emplace_back(j, i, -w);
    diagonal[size_t(i)] += w;
    diagonal[size_t(j)] += w;
  };
  for (int i = 0; i + 1 < n; ++i) link(i, i + 1, 1 + 0.5 * u(rng));
  for (int k = 0; k < 200; ++k) {
    const int i = any(rng), j = any(rng);
    if (std::abs(i - j) > 1) link(i, j, 0.3);
  }
  for (int i = 0; i < n; ++i) t.emplace_back(i, i, diagonal[size_t(i)]);
  Eigen::SparseMatrix<double> a{n, n};
  a.setFromTriplets(t.begin(), t.end());
  const sim::SparseLdlt3 mine(a);
  const Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> eigen(a);
  ASSERT_EQ(eigen.info(), Eigen::Success);
  std::vector<double> x(3 * size_t(n)), work;
  Eigen::MatrixXd rhs(n, 3);
  for (int i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) x[3 * size_t(i) + size_t(c)] = rhs(i, c) = u(rng);
  }
  mine.solve(x, work);
  double worst = 0, scale = 0;
  for (int c = 0; c < 3; ++c) {
    const Eigen::VectorXd want = eigen.solve(Eigen::VectorXd(rhs.col(c)));
    for (int i = 0; i < n; ++i) {
      worst = std::max(worst, std::abs(x[3 * size_t(i) + size_t(c)] - want[i]));
      scale = std::max(scale, std::abs(want[i]));
    }
  }
  EXPECT_GT(scale, 0.1);
  EXPECT_LT(worst, 1e-12 * scale);
}

TEST(PdChebyshev, RejectsABrokenSystem) {
  const Sheet sheet = make_sheet(4, 4, 0.1, 0.1, {0, 0, 0}, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY());
  const sim::ClothSim cloth(sheet.vertices, sheet.triangles);
  kernels::PdChebyshevSystem s = cloth.system();
  s.diagonal[3] = -1;
  EXPECT_THROW(kernels::validate_pd_system(s), Error);
  s = cloth.system();
  s.neighbours[0] = 0;  // vertex 0's own column in the off-diagonal list
  EXPECT_THROW(kernels::validate_pd_system(s), Error);
  s = cloth.system();
  s.lower = 2;
  EXPECT_THROW(kernels::validate_pd_system(s), Error);
}

// A sheet pinned along its top edge hangs under its own weight. The membrane's stress is
// k·ε (no Poisson coupling), and the tension at a height s above the bottom carries the
// weight below it, ρ g s per unit width: ε(s) = ρ g s / k, so the sheet lengthens by
// ∫ ε = ρ g L² / (2k). Lumped masses give the same sum exactly (a midpoint rule), so what
// remains is the triangulation (its diagonals shear a little): 3 %.
TEST(ClothSim, HangingSheetStretchesAsThePresetPredicts) {
  const double width = 0.3, length = 0.4;
  const Sheet sheet = make_sheet(13, 17, width, length, {0, -length, 0}, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY());
  sim::SimConfig config;
  config.fabric.stretch = 20;  // soft, so the stretch is centimetres-scale: 7 mm
  config.damping = 2.0;
  sim::ClothSim cloth(sheet.vertices, sheet.triangles, config);
  for (int i = 0; i < sheet.nx; ++i) {
    const uint32_t v = sheet.id(i, sheet.ny - 1);
    cloth.pin(v, position(cloth, v));
  }
  double peak = 0, last = 0;
  for (int f = 0; f < 240; ++f) {
    cloth.frame();
    peak = std::max(peak, cloth.kinetic_energy());
    last = cloth.kinetic_energy();
  }
  double extension = 0;
  for (int i = 0; i < sheet.nx; ++i) extension += -length - position(cloth, sheet.id(i, 0)).y();
  extension /= sheet.nx;
  const double rho = config.fabric.density, g = 9.81, k = config.fabric.stretch;
  const double want = rho * g * length * length / (2 * k);
  const sim::StrainStats strain = cloth.strain();
  std::printf("hanging sheet: bottom edge lowered %.3f mm, predicted %.3f mm (%.2f %%); top strain %.3f (predicted "
              "%.3f); kinetic energy peak %.3g J, after 4 s %.3g J\n",
              1e3 * extension, 1e3 * want, 100 * (extension / want - 1), strain.max, rho * g * length / k, peak, last);
  EXPECT_NEAR(extension, want, 0.03 * want);
  EXPECT_NEAR(strain.max, rho * g * length / k, 0.1 * rho * g * length / k);
  EXPECT_GT(peak, 0.0);
  EXPECT_LT(last, 1e-6 * peak);  // the kinetic energy has decayed
  for (int i = 0; i < sheet.nx; ++i) {  // pins hold
    const uint32_t v = sheet.id(i, sheet.ny - 1);
    EXPECT_NEAR(position(cloth, v).y(), 0.0, 1e-5);
  }
}

// The strain limit: a sheet so soft (k = 1 N/m) that its weight would stretch its top by
// ρgL/k = 71 % hangs with every principal stretch within the fabric's limit ℓ. Where the
// weight below asks for more than ℓ' = ℓ − strain_margin, the limit holds the strain at ℓ',
// so ε(s) = min(ρ g s / k, ℓ') and the bottom lowers by ∫ ε = ℓ'L − ℓ'² k / (2ρg) (35.4 mm
// here, against 141 mm without the limit); 3 % for the triangulation, as above. Without the
// limit's passes the same sheet is over it (the test can fail).
TEST(ClothSim, HangingSheetIsHeldAtTheStrainLimit) {
  const double width = 0.3, length = 0.4;
  const Sheet sheet = make_sheet(13, 17, width, length, {0, -length, 0}, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY());
  auto hang = [&](int passes) {
    sim::SimConfig config;
    config.fabric.stretch = 1;
    config.damping = 2.0;
    config.strain_passes = passes;
    sim::ClothSim cloth(sheet.vertices, sheet.triangles, config);
    for (int i = 0; i < sheet.nx; ++i) {
      const uint32_t v = sheet.id(i, sheet.ny - 1);
      cloth.pin(v, position(cloth, v));
    }
    for (int f = 0; f < 240; ++f) cloth.frame();
    double extension = 0;
    for (int i = 0; i < sheet.nx; ++i) extension += -length - position(cloth, sheet.id(i, 0)).y();
    return std::pair(extension / sheet.nx, cloth.strain());
  };
  const sim::SimConfig defaults;
  const double limit = defaults.fabric.strain_limit, aim = limit - defaults.strain_margin;
  const double rho = defaults.fabric.density, g = 9.81, k = 1;
  const double want = aim * length - aim * aim * k / (2 * rho * g);
  const auto [extension, strain] = hang(defaults.strain_passes);
  const auto [free_extension, free_strain] = hang(0);
  std::printf("strain-limited sheet: bottom lowered %.2f mm, predicted %.2f mm; strain %.4f … %.4f (p99 |ε| %.4f); "
              "without the passes %.2f mm, strain max %.3f\n",
              1e3 * extension, 1e3 * want, strain.min, strain.max, strain.p99_abs, 1e3 * free_extension, free_strain.max);
  EXPECT_GT(defaults.strain_passes, 0) << "on by default";
  EXPECT_LE(strain.max, limit);
  EXPECT_GE(strain.min, -limit);
  EXPECT_NEAR(extension, want, 0.03 * want);
  EXPECT_GT(free_strain.max, limit + 0.05);
}

// A sheet dropped on a sphere and on a box drapes over it: nothing inside, the middle rests
// on top at the contact distance, the corners hang below the top, and it settles.
TEST(ClothSim, SheetDrapesOverASphereAndABox) {
  const sim::SphereCollider sphere({0, 0, 0}, 0.15);
  const sim::BoxCollider box({0, -0.1, 0}, {0.1, 0.1, 0.1});
  const sim::PlaneCollider floor({0, -0.4, 0}, {0, 1, 0});
  for (const sim::Collider* shape : std::initializer_list<const sim::Collider*>{&sphere, &box}) {
    const bool is_sphere = shape == &sphere;
    const double top = is_sphere ? 0.15 : 0.0;
    const Sheet sheet = make_sheet(25, 25, 0.6, 0.6, {-0.3, top + 0.05, 0.3}, Eigen::Vector3d::UnitX(), -Eigen::Vector3d::UnitZ());
    sim::SimConfig config;
    config.damping = 2.0;
    sim::ClothSim cloth(sheet.vertices, sheet.triangles, config);
    cloth.add_collider(shape);
    cloth.add_collider(&floor);
    int frames = 0;
    double deepest = 0;
    bool done = false;
    for (int f = 0; f < 480 && !done; ++f) {
      const std::vector<double> before(cloth.positions().begin(), cloth.positions().end());
      cloth.frame();
      deepest = std::max(deepest, cloth.deepest_penetration());
      done = f > 30 && settled(cloth, before);
      frames = f + 1;
    }
    const Eigen::Vector3d middle = position(cloth, sheet.id(12, 12)), corner = position(cloth, sheet.id(0, 0));
    const sim::StrainStats strain = cloth.strain();
    std::printf("%s: settled after %d frames; middle at y %.4f m (top %.2f + %.3f), corner at y %.3f; deepest "
                "inside %.3g m; strain %.3f … %.3f (p99 |ε| %.3f)\n",
                is_sphere ? "sphere" : "box", frames, middle.y(), top, config.contact_thickness, corner.y(), deepest,
                strain.min, strain.max, strain.p99_abs);
    EXPECT_TRUE(done) << "not settled in 8 s";
    EXPECT_EQ(deepest, 0.0);
    EXPECT_NEAR(middle.y(), top + config.contact_thickness, 2e-3);
    EXPECT_NEAR(middle.x(), 0.0, 5e-3);
    EXPECT_LT(corner.y(), top - 0.1);  // hangs down
    // Over the sphere and over the box's edges alike, the strain stays within the limit
    // (without the strain limit's passes the box's edges took p99 to ~10 %, max ~15 %).
    EXPECT_LT(strain.p99_abs, config.fabric.strain_limit);
    EXPECT_LE(strain.max, config.fabric.strain_limit);
  }
}

// Friction: a sheet lying on a plane tilted by θ stays put while tan θ < μ and slides
// otherwise with the acceleration g (sin θ − μ cos θ) (no air damping here).
TEST(ClothSim, FrictionHoldsBelowTheAngleOfReposeAndSlidesAbove) {
  const double mu = sim::Fabric::cotton_jersey().friction;  // 0.4: repose at 21.8°
  for (const double degrees : {15.0, 30.0}) {
    const double theta = degrees * kPi / 180;
    const Eigen::Vector3d normal(0, std::cos(theta), std::sin(theta)), down_slope(0, -std::sin(theta), std::cos(theta));
    const sim::PlaneCollider plane({0, 0, 0}, normal);
    sim::SimConfig config;
    config.damping = 0;
    const Eigen::Vector3d origin = -0.1 * down_slope - 0.1 * Eigen::Vector3d::UnitX() + config.contact_thickness * normal;
    const Sheet sheet = make_sheet(11, 11, 0.2, 0.2, origin, Eigen::Vector3d::UnitX(), down_slope);
    sim::ClothSim cloth(sheet.vertices, sheet.triangles, config);
    cloth.add_collider(&plane);
    const double seconds = 0.5;
    auto centroid = [&] {
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      for (size_t v = 0; v < cloth.num_vertices(); ++v) c += position(cloth, v);
      return Eigen::Vector3d(c / double(cloth.num_vertices()));
    };
    const Eigen::Vector3d start = centroid();
    for (int f = 0; f < int(seconds * config.frame_rate); ++f) cloth.frame();
    const double slid = (centroid() - start).dot(down_slope);
    const double want = std::tan(theta) < mu ? 0.0 : 0.5 * 9.81 * (std::sin(theta) - mu * std::cos(theta)) * seconds * seconds;
    std::printf("tilted %.0f° (tan %.3f, μ %.2f): slid %.4f m in %.1f s, Coulomb predicts %.4f m\n", degrees,
                std::tan(theta), mu, slid, seconds, want);
    if (want == 0) {
      EXPECT_LT(std::abs(slid), 1e-3);
    } else {
      EXPECT_NEAR(slid, want, 0.05 * want);
    }
    EXPECT_EQ(cloth.deepest_penetration(), 0.0);
  }
}

// A closed mesh: the icosahedron subdivided `levels` times onto the sphere (centre, radius).
struct Mesh {
  std::vector<float> vertices;
  std::vector<uint32_t> triangles;
};

Mesh icosphere(const Eigen::Vector3d& centre, double radius, int levels) {
  const double t = (1 + std::sqrt(5.0)) / 2;
  std::vector<Eigen::Vector3d> v = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                                    {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  std::vector<uint32_t> f = {0, 11, 5, 0, 5, 1, 0, 1, 7, 0, 7, 10, 0, 10, 11, 1, 5, 9, 5, 11, 4, 11, 10, 2, 10, 7, 6, 7, 1, 8,
                             3, 9, 4, 3, 4, 2, 3, 2, 6, 3, 6, 8, 3, 8, 9, 4, 9, 5, 2, 4, 11, 6, 2, 10, 8, 6, 7, 9, 8, 1};
  for (auto& p : v) p.normalize();
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<uint32_t, uint32_t>, uint32_t> mid;
    auto middle = [&](uint32_t a, uint32_t b) {
      const auto key = std::minmax(a, b);
      const auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      v.push_back((v[a] + v[b]).normalized());
      return mid[key] = uint32_t(v.size() - 1);
    };
    std::vector<uint32_t> g;
    for (size_t i = 0; i < f.size(); i += 3) {
      const uint32_t a = f[i], b = f[i + 1], c = f[i + 2], ab = middle(a, b), bc = middle(b, c), ca = middle(c, a);
      g.insert(g.end(), {a, ab, ca, b, bc, ab, c, ca, bc, ab, bc, ca});
    }
    f = g;
  }
  Mesh m;
  for (const auto& p : v) {
    for (int c = 0; c < 3; ++c) m.vertices.push_back(float(centre[c] + radius * p[c]));
  }
  m.triangles = f;
  return m;
}

// An axis-aligned box as 12 triangles, counter-clockwise seen from outside.
Mesh box_mesh(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  Mesh m;
  for (int i = 0; i < 8; ++i) {
    m.vertices.push_back(float(i & 1 ? hi.x() : lo.x()));
    m.vertices.push_back(float(i & 2 ? hi.y() : lo.y()));
    m.vertices.push_back(float(i & 4 ? hi.z() : lo.z()));
  }
  m.triangles = {0, 2, 3, 0, 3, 1, 4, 5, 7, 4, 7, 6, 0, 1, 5, 0, 5, 4, 2, 6, 7, 2, 7, 3, 0, 4, 6, 0, 6, 2, 1, 3, 7, 1, 7, 5};
  return m;
}

// The mesh collider on a sphere's mesh agrees with the sphere: the sign of every point
// outside the gap between the mesh and the sphere (its largest distance to the sphere, the
// sagitta), and the distance within the sagitta; points just off vertices and edges (where
// only the pseudo-normal decides the side) included.
TEST(MeshCollider, AgreesWithTheSphereItApproximates) {
  const double radius = 0.2;
  const Mesh m = icosphere({0.1, 0.2, -0.1}, radius, 3);
  const sim::MeshCollider mesh(m.vertices, m.triangles);
  const sim::SphereCollider sphere({0.1, 0.2, -0.1}, radius);
  // The gap: the centroid of a face is the mesh point farthest inside the sphere.
  double sagitta = 0;
  for (size_t f = 0; f < m.triangles.size(); f += 3) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) c += Eigen::Vector3f(&m.vertices[3 * m.triangles[f + size_t(k)]]).cast<double>() / 3;
    sagitta = std::max(sagitta, radius - (c - Eigen::Vector3d(0.1, 0.2, -0.1)).norm());
  }
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 2000; ++i) points.emplace_back(0.1 + u(rng), 0.2 + u(rng), -0.1 + u(rng));
  for (size_t v = 0; v < m.vertices.size() / 3; v += 7) {  // just off vertices, both sides
    const Eigen::Vector3d p = Eigen::Vector3f(&m.vertices[3 * v]).cast<double>(), d = p - Eigen::Vector3d(0.1, 0.2, -0.1);
    points.push_back(p + 0.02 * d);
    points.push_back(p - 0.02 * d);
  }
  size_t checked = 0;
  for (const Eigen::Vector3d& p : points) {
    const sim::SurfaceContact a = mesh.query(p, 1.0), b = sphere.query(p, 1.0);
    EXPECT_NEAR(a.distance, b.distance, sagitta + 1e-6) << p.transpose();
    if (std::abs(b.distance) > sagitta + 1e-6) {
      EXPECT_EQ(a.distance > 0, b.distance > 0) << p.transpose();
      EXPECT_GT(a.normal.dot(b.normal), 0.9) << p.transpose();
      ++checked;
    }
  }
  EXPECT_GT(checked, 1500u);
  // A query beyond its reach reports no contact.
  EXPECT_GE(mesh.query({1.5, 0.2, -0.1}, 0.05).distance, 0.05);
}

// The shortcuts a moving body takes give the answers a collider built afresh gives: the
// grid binned once for a sweep (and refitted at each position along it), the query hinted
// by the triangle an earlier one found (right, stale or absent), and the step bound per
// region. A sphere's mesh swept along a bent path in 5 straight moves, 2000 random points.
TEST(MeshCollider, SweptGridAndHintsAnswerAsAFreshGrid) {
  const Mesh m = icosphere({0, 0, 0}, 0.2, 3);
  sim::MeshCollider swept(m.vertices, m.triangles);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-0.35, 0.35);
  std::uniform_int_distribution<uint32_t> any_tri(0, uint32_t(m.triangles.size() / 3 - 1));
  std::vector<float> start = m.vertices, end = m.vertices;
  size_t hinted = 0;
  for (int leg = 0; leg < 2; ++leg) {
    // Each vertex moves its own way (a squash and a shift), so the sweep's boxes differ.
    for (size_t i = 0; i < end.size(); i += 3) {
      end[i] = start[i] * (leg ? 0.7f : 1.2f) + 0.05f;
      end[i + 1] = start[i + 1] + (leg ? -0.03f : 0.04f) * float(i % 7);
      end[i + 2] = start[i + 2];
    }
    swept.sweep_to(end);
    for (int k = 1; k <= 5; ++k) {
      std::vector<float> x(start.size());
      for (size_t i = 0; i < x.size(); ++i) x[i] = start[i] + float(k) / 5 * (end[i] - start[i]);
      swept.move_to(x, 0.01);
      const sim::MeshCollider fresh(x, m.triangles);
      double fastest = 0;
      for (int q = 0; q < 400; ++q) {
        const Eigen::Vector3d p(u(rng), u(rng), u(rng));
        const sim::SurfaceContact a = fresh.query(p, 0.05), b = swept.query(p, 0.05);
        ASSERT_EQ(a.distance, b.distance) << p.transpose();
        if (a.distance < 0.05) {
          ASSERT_EQ(a.feature, b.feature);
          ASSERT_EQ(a.normal, b.normal);
          // Hinted by the right triangle, a wrong one, none: the same answer.
          for (uint32_t hint : {a.feature, any_tri(rng), sim::SurfaceContact::kNoFeature}) {
            const sim::SurfaceContact c = swept.query(p, 0.05, hint);
            ASSERT_EQ(c.distance, a.distance);
            ASSERT_EQ(c.normal, a.normal);
            ++hinted;
          }
        }
        // The step bound near p covers every vertex within kStepReach of it.
        fastest = 0;
        for (size_t i = 0; i < x.size(); i += 3) {
          const Eigen::Vector3d v(x[i], x[i + 1], x[i + 2]);
          if ((v - p).norm() > sim::Collider::kStepReach) continue;
          const Eigen::Vector3d before = v - Eigen::Vector3d((end[i] - start[i]) / 5, (end[i + 1] - start[i + 1]) / 5, (end[i + 2] - start[i + 2]) / 5);
          fastest = std::max(fastest, (v - before).norm());
        }
        ASSERT_GE(swept.last_step_near(p), fastest * (1 - 1e-5)) << p.transpose();
        ASSERT_LE(swept.last_step_near(p), swept.last_step());
      }
    }
    start = end;
  }
  EXPECT_GT(hinted, 300u);
  // A move outside the sweep (back to the start) rebuilds: still the fresh answers.
  swept.move_to(m.vertices, 0.01);
  const sim::MeshCollider fresh(m.vertices, m.triangles);
  for (int q = 0; q < 200; ++q) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    ASSERT_EQ(fresh.query(p, 0.05).distance, swept.query(p, 0.05).distance);
  }
}

// A sheet resting on a mesh box that rises at 0.5 m/s rides up with it (static friction,
// the surface's velocity), never inside.
TEST(MeshCollider, AMovingMeshCarriesTheClothAndNothingEntersIt) {
  Mesh floor = box_mesh({-0.5, -0.1, -0.5}, {0.5, 0.0, 0.5});
  sim::MeshCollider mesh(floor.vertices, floor.triangles);
  sim::SimConfig config;
  const Sheet sheet = make_sheet(11, 11, 0.3, 0.3, {-0.15, config.contact_thickness, 0.15}, Eigen::Vector3d::UnitX(),
                                 -Eigen::Vector3d::UnitZ());
  sim::ClothSim cloth(sheet.vertices, sheet.triangles, config);
  cloth.add_collider(&mesh);
  const double speed = 0.5, h = config.substep();
  double lift = 0, deepest = 0;
  for (int step = 0; step < int(0.3 / h); ++step) {
    lift += speed * h;
    std::vector<float> moved = floor.vertices;
    for (size_t i = 1; i < moved.size(); i += 3) moved[i] += float(lift);
    mesh.move_to(moved, h);
    cloth.substep();
    deepest = std::max(deepest, cloth.deepest_penetration());
  }
  double mean_y = 0;
  for (size_t v = 0; v < cloth.num_vertices(); ++v) mean_y += position(cloth, v).y() / double(cloth.num_vertices());
  std::printf("floor lifted %.3f m; sheet at %.4f m above the start; deepest inside %.3g m\n", lift,
              mean_y - config.contact_thickness, deepest);
  EXPECT_EQ(deepest, 0.0);
  EXPECT_NEAR(mean_y - config.contact_thickness, lift, 2e-3);
}

// One thread or two: the same bytes (a sheet big enough for the loops to run in parallel).
// Self-collision: a sheet dropped 2.6 cm onto another lying on the floor stays a layer's
// thickness above it (Fabric::thickness, 1 mm; the check allows half of it, the correction
// being made once a substep while gravity pulls). Without self-collision it falls through
// to the floor, which the same check sees.
TEST(ClothSim, ASheetDroppedOnASheetStaysOnTop) {
  const sim::PlaneCollider floor({0, 0, 0}, {0, 1, 0});
  const Sheet lower = make_sheet(21, 21, 0.3, 0.3, {-0.15, 0.003, 0.15}, Eigen::Vector3d::UnitX(), -Eigen::Vector3d::UnitZ());
  const Sheet upper = make_sheet(21, 21, 0.3, 0.3, {-0.143, 0.03, 0.155}, Eigen::Vector3d::UnitX(), -Eigen::Vector3d::UnitZ());
  std::vector<float> vertices = lower.vertices;
  vertices.insert(vertices.end(), upper.vertices.begin(), upper.vertices.end());
  std::vector<uint32_t> triangles = lower.triangles;
  const uint32_t nl = uint32_t(lower.vertices.size() / 3);
  for (uint32_t t : upper.triangles) triangles.push_back(t + nl);
  for (bool self : {true, false}) {
    sim::SimConfig config;
    config.self_collision = self;
    sim::ClothSim cloth(vertices, triangles, config);
    cloth.add_collider(&floor);
    uint32_t most = 0;
    for (int f = 0; f < 30; ++f) {
      for (int k = 0; k < config.substeps; ++k) {
        cloth.substep();
        most = std::max(most, cloth.self_contacts());
      }
    }
    // The lower sheet lies flat at the floor's contact distance; every upper vertex over its
    // interior is compared with the lower sheet's highest point.
    double lower_top = 0, upper_low = 1;
    for (uint32_t v = 0; v < nl; ++v) lower_top = std::max(lower_top, position(cloth, v).y());
    for (uint32_t v = nl; v < cloth.num_vertices(); ++v) {
      const Eigen::Vector3d p = position(cloth, v);
      if (std::abs(p.x()) < 0.13 && std::abs(p.z()) < 0.13) upper_low = std::min(upper_low, p.y());
    }
    std::printf("self-collision %s: lower sheet's top %.4f m, upper sheet's lowest %.4f m, at most %u contacts a substep\n",
                self ? "on" : "off", lower_top, upper_low, most);
    EXPECT_NEAR(lower_top, config.contact_thickness, 1e-3);
    if (self) {
      EXPECT_GT(upper_low - lower_top, 0.5 * config.fabric.thickness);
      EXPECT_LT(upper_low - lower_top, 4 * config.fabric.thickness) << "it should rest on the lower sheet";
      EXPECT_GT(most, 100u);
    } else {
      EXPECT_LT(upper_low - lower_top, 0.5 * config.fabric.thickness) << "the check must see a sheet fall through";
      EXPECT_EQ(most, 0u);
    }
  }
}

// Two ribbons crossing at right angles on a floor, the upper one dropped across the lower:
// no vertex of either lies over the other's triangles, so only edge–edge contact keeps
// them apart. With it the crossing edges end at least half the cloth thickness apart and no
// edge pierces a triangle at any frame; with vertex–triangle contact alone the upper ribbon
// settles into the lower one (the check can fail).
TEST(ClothSim, ARibbonDroppedAcrossARibbonLiesOnItByEdgeContact) {
  const sim::PlaneCollider floor({0, 0, 0}, {0, 1, 0});
  // Lower along x (z within ±1 cm) at the floor's contact distance, upper along z (x within
  // ±1 cm) 1 cm above; vertices 5 cm apart, offset by 2.5 cm so none is over the crossing.
  const Sheet lower = make_sheet(12, 2, 0.55, 0.02, {-0.275, 0.003, -0.01}, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitZ());
  const Sheet upper = make_sheet(12, 2, 0.55, 0.02, {-0.01, 0.013, -0.275}, Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitX());
  std::vector<float> vertices = lower.vertices;
  vertices.insert(vertices.end(), upper.vertices.begin(), upper.vertices.end());
  std::vector<uint32_t> triangles = lower.triangles;
  const uint32_t nl = uint32_t(lower.vertices.size() / 3);
  for (uint32_t t : upper.triangles) triangles.push_back(t + nl);
  for (size_t v = 0; v < vertices.size() / 3; ++v) {
    const double x = vertices[3 * v], z = vertices[3 * v + 2];
    ASSERT_FALSE(std::abs(x) <= 0.0101 && std::abs(z) <= 0.0101) << "a vertex over the crossing";
  }
  const std::vector<uint32_t> edges = sim::mesh_edges(triangles);
  // The least distance between an edge of the lower ribbon and one of the upper.
  auto closest = [&](const sim::ClothSim& cloth) {
    double best = 1e9;
    for (size_t i = 0; i < edges.size(); i += 2) {
      if (edges[i] >= nl) continue;
      for (size_t j = 0; j < edges.size(); j += 2) {
        if (edges[j] < nl) continue;
        const Eigen::Vector3d a = position(cloth, edges[i]), b = position(cloth, edges[i + 1]);
        const Eigen::Vector3d c = position(cloth, edges[j]), d = position(cloth, edges[j + 1]);
        for (int k = 0; k <= 200; ++k) {  // sampled: fine enough for a millimetre's check
          const Eigen::Vector3d p = a + (b - a) * (k / 200.0);
          const Eigen::Vector3d cd = d - c;
          const double t = std::clamp((p - c).dot(cd) / cd.squaredNorm(), 0.0, 1.0);
          best = std::min(best, (p - (c + t * cd)).norm());
        }
      }
    }
    return best;
  };
  for (const bool edge_contact : {true, false}) {
    sim::SimConfig config;
    config.self_collision = true;
    config.self_edges = edge_contact;
    sim::ClothSim cloth(vertices, triangles, config);
    cloth.add_collider(&floor);
    uint32_t most_piercing = 0;
    for (int f = 0; f < 30; ++f) {
      cloth.frame();
      const std::vector<double> x(cloth.positions().begin(), cloth.positions().end());
      most_piercing = std::max(most_piercing, sim::count_piercing_edges(x, edges, x, triangles, true));
    }
    const double gap = closest(cloth);
    std::printf("edge contact %s: at most %u piercing edges in a frame, the ribbons' edges %.2f mm apart at the end\n",
                edge_contact ? "on" : "off", most_piercing, 1e3 * gap);
    if (edge_contact) {
      EXPECT_EQ(most_piercing, 0u);
      EXPECT_GT(gap, 0.5 * config.fabric.thickness);
    } else {
      EXPECT_LT(gap, 0.2 * config.fabric.thickness) << "the check must see the ribbons meet";
    }
  }
}

// A sheet folded onto itself on a floor: the lower half flat at the floor's contact
// distance, a half-turn of radius 1 cm, the upper half 2 cm above going back. Gravity lays
// the upper half down on the lower. With self-collision no cloth edge pierces a cloth
// triangle at any frame and the upper half ends on top (at least half the cloth thickness
// above the lower); without it the upper half falls through to the floor, which the same
// height check sees.
TEST(ClothSim, ASheetFoldedOntoItselfNeverPiercesItself) {
  const sim::PlaneCollider floor({0, 0, 0}, {0, 1, 0});
  const int nx = 21, ny = 41;
  const double width = 0.2, length = 0.4, h = length / (ny - 1), r = 0.01;
  const Sheet sheet = make_sheet(nx, ny, width, length, {0, 0, 0}, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitZ());
  sim::SimConfig base;
  // Folded along the sheet's length s: flat for s < s0, a half-turn, flat back above.
  const double s0 = 0.5 * (length - kPi * r);
  std::vector<double> folded(sheet.vertices.size());
  std::vector<int> layer(sheet.vertices.size() / 3);  // 0 lower, 1 upper, 2 the turn
  for (int j = 0; j < ny; ++j) {
    const double s = j * h;
    double y, z;
    int which;
    if (s <= s0) {
      y = 0, z = s, which = 0;
    } else if (s <= s0 + kPi * r) {
      const double a = (s - s0) / r;
      y = r - r * std::cos(a), z = s0 + r * std::sin(a), which = 2;
    } else {
      y = 2 * r, z = s0 - (s - s0 - kPi * r), which = 1;
    }
    for (int i = 0; i < nx; ++i) {
      const uint32_t v = sheet.id(i, j);
      folded[3 * v] = sheet.vertices[3 * v];
      folded[3 * v + 1] = base.contact_thickness + y;
      folded[3 * v + 2] = z;
      layer[v] = which;
    }
  }
  const std::vector<uint32_t> edges = sim::mesh_edges(sheet.triangles);
  for (const bool self : {true, false}) {
    sim::SimConfig config;
    config.self_collision = self;
    sim::ClothSim cloth(sheet.vertices, sheet.triangles, config);
    cloth.set_positions(folded);
    cloth.add_collider(&floor);
    uint32_t most_piercing = 0;
    for (int f = 0; f < 45; ++f) {
      cloth.frame();
      const std::vector<double> x(cloth.positions().begin(), cloth.positions().end());
      most_piercing = std::max(most_piercing, sim::count_piercing_edges(x, edges, x, sheet.triangles, true));
    }
    // Over the layers' common interior, away from the turn and the sides.
    double lower_top = 0, upper_low = 1;
    for (uint32_t v = 0; v < cloth.num_vertices(); ++v) {
      const Eigen::Vector3d p = position(cloth, v);
      if (layer[v] == 2 || std::abs(p.x() - 0.5 * width) > 0.08 || p.z() < 0.03 || p.z() > s0 - 0.03) continue;
      if (layer[v] == 0) lower_top = std::max(lower_top, p.y());
      if (layer[v] == 1) upper_low = std::min(upper_low, p.y());
    }
    std::printf("folded sheet, self-collision %s: at most %u self-piercing edges in a frame; lower layer's top %.4f m, "
                "upper layer's lowest %.4f m\n", self ? "on" : "off", most_piercing, lower_top, upper_low);
    if (self) {
      EXPECT_EQ(most_piercing, 0u);
      EXPECT_GT(upper_low - lower_top, 0.5 * config.fabric.thickness);
      EXPECT_LT(upper_low - lower_top, 4 * config.fabric.thickness) << "it should lie on the lower layer";
    } else {
      EXPECT_LT(upper_low - lower_top, 0.5 * config.fabric.thickness) << "the check must see the layers pass";
    }
  }
}

// A tube (radius 4 cm, 30 cm long, open ends) lying on a floor, squeezed flat by a plate
// that comes down at 0.2 m/s to 7.5 mm above the floor and stays: two body contact
// distances and 1.5 cloth thicknesses, so the tube's top and bottom must lie on each other,
// pressed, and its sides fold sharply. With self-collision no cloth edge pierces a cloth
// triangle at any frame, and along the middle the top stays above the bottom; without it
// the top sags through (the same checks fail).
TEST(ClothSim, ATubeSqueezedFlatNeverPiercesItself) {
  const int around = 32, along = 31;
  const double radius = 0.04, length = 0.3;
  sim::SimConfig base;
  std::vector<float> vertices;
  std::vector<uint32_t> triangles;
  auto id = [&](int i, int j) { return uint32_t(j * around + (i % around)); };
  for (int j = 0; j < along; ++j) {
    for (int i = 0; i < around; ++i) {
      const double a = 2 * kPi * i / around;
      vertices.insert(vertices.end(), {float(length * j / (along - 1) - 0.5 * length),
                                       float(base.contact_thickness + radius - radius * std::cos(a)),
                                       float(radius * std::sin(a))});
    }
  }
  for (int j = 0; j + 1 < along; ++j) {
    for (int i = 0; i < around; ++i) {
      const uint32_t a = id(i, j), b = id(i + 1, j), c = id(i + 1, j + 1), d = id(i, j + 1);
      triangles.insert(triangles.end(), {a, c, b, a, d, c});
    }
  }
  const std::vector<uint32_t> edges = sim::mesh_edges(triangles);
  const sim::PlaneCollider floor({0, 0, 0}, {0, 1, 0});
  const double gap = 2 * base.contact_thickness + 1.5 * base.fabric.thickness, speed = 0.2;
  Mesh plate = box_mesh({-0.3, 0, -0.3}, {0.3, 0.1, 0.3});
  for (const bool self : {true, false}) {
    sim::SimConfig config;
    config.self_collision = self;
    sim::ClothSim cloth(vertices, triangles, config);
    const double hstep = config.substep();
    double height = 2 * radius + 2 * base.contact_thickness + 0.005;  // the plate's underside
    std::vector<float> at = plate.vertices;
    for (size_t k = 1; k < at.size(); k += 3) at[k] += float(height);
    sim::MeshCollider press(at, plate.triangles);
    cloth.add_collider(&floor);
    cloth.add_collider(&press);
    uint32_t most_piercing = 0;
    for (int f = 0; f < 60; ++f) {
      for (int k = 0; k < config.substeps; ++k) {
        const double next = std::max(gap, height - speed * hstep);
        at = plate.vertices;
        for (size_t q = 1; q < at.size(); q += 3) at[q] += float(next);
        press.move_to(at, hstep);
        height = next;
        cloth.substep();
      }
      const std::vector<double> x(cloth.positions().begin(), cloth.positions().end());
      most_piercing = std::max(most_piercing, sim::count_piercing_edges(x, edges, x, triangles, true));
    }
    ASSERT_EQ(height, gap);
    // The middle third of the length, across the middle: the top ring's vertices (around
    // the half-turn, cos a < −0.7) against the bottom's (cos a > 0.7).
    double bottom_top = 0, top_low = 1, highest = 0;
    for (int j = along / 3; j < 2 * along / 3; ++j) {
      for (int i = 0; i < around; ++i) {
        const double c = std::cos(2 * kPi * i / around);
        const Eigen::Vector3d p = position(cloth, id(i, j));
        highest = std::max(highest, p.y());
        if (c > 0.7) bottom_top = std::max(bottom_top, p.y());
        if (c < -0.7) top_low = std::min(top_low, p.y());
      }
    }
    std::printf("squeezed tube, self-collision %s: at most %u self-piercing edges in a frame; bottom's top %.4f m, "
                "top's lowest %.4f m, highest vertex %.4f m (plate at %.4f m)\n",
                self ? "on" : "off", most_piercing, bottom_top, top_low, highest, height);
    EXPECT_LE(highest, gap) << "the plate must have flattened it";
    if (self) {
      EXPECT_EQ(most_piercing, 0u);
      EXPECT_GT(top_low - bottom_top, 0.5 * config.fabric.thickness);
    } else {
      EXPECT_TRUE(most_piercing > 0 || top_low - bottom_top < 0.5 * config.fabric.thickness) << "the checks must see the layers meet";
    }
  }
}

// The self-collision's candidate lists (self_collision.h) change when the broad phase
// runs, never what it finds: with no slack (the lists made afresh whenever a vertex has
// moved), the default 4 mm and 3 cm, the folded sheet falls through the same contacts to
// the same bytes. A list that missed a pair within reach would change them.
// Two edges one ring apart on the mesh (opposite sides of a quad, a–b and c–d, b next to
// c), crossed over in a substep as where a collar buckles at the scale of its edges: ab
// starts 0.6 mm above cd and ends 0.6 mm below it. Edge–edge contact with no rings left out
// (the default) puts ab back above cd, the thickness apart; with two rings left out (the
// vertex–triangle rule's) the pair is not a contact and the crossing stays.
TEST(SelfCollision, EdgesOneRingApartAreTakenBackAcross) {
  const std::vector<double> rest = {0, 0, 0, 0.01, 0, 0, 0, 0, 0.01, 0.01, 0, 0.01};  // a, b, c, d: a flat quad
  const std::vector<uint32_t> triangles = {0, 1, 2, 1, 3, 2};
  // ab along x, cd along z, crossing over the origin seen from above.
  auto crossed = [](double y_ab, double y_cd) {
    return std::vector<double>{-0.005, y_ab, 0, 0.005, y_ab, 0, 0, y_cd, -0.005, 0, y_cd, 0.005};
  };
  const std::vector<double> before = crossed(0.0003, -0.0003), after = crossed(-0.0003, 0.0003);
  const std::vector<double> inv_mass(4, 1.0);
  const sim::SelfContactConfig config;
  for (const int edge_rings : {0, 2}) {
    sim::SelfCollision self(rest, triangles, 2, edge_rings);
    std::vector<double> x = after;
    const uint32_t contacts = self.resolve(x, before, inv_mass, config);
    const double gap = 0.5 * (x[1] + x[4]) - 0.5 * (x[7] + x[10]);  // ab's height over cd's
    std::printf("edge rings left out %d: %u contacts, ab %.2f mm over cd\n", edge_rings, contacts, 1e3 * gap);
    if (edge_rings == 0) {
      EXPECT_EQ(contacts, 1u);
      EXPECT_NEAR(gap, config.thickness, 1e-6) << "back on its side, the thickness apart";
    } else {
      EXPECT_EQ(contacts, 0u);
      EXPECT_EQ(x, after);
    }
  }
}

// The same quad made with ab and cd 0.5 mm apart (a seam's sliver): the rest shape holds
// them nearer than the thickness, so at rest they are no contact; moved 0.5 mm nearer
// still they are no contact either, while the quad made flat pushes them apart.
TEST(SelfCollision, EdgesTheRestShapeHoldsNearAreNoContact) {
  auto crossed = [](double y_ab, double y_cd) {
    return std::vector<double>{-0.005, y_ab, 0, 0.005, y_ab, 0, 0, y_cd, -0.005, 0, y_cd, 0.005};
  };
  const std::vector<uint32_t> triangles = {0, 1, 2, 1, 3, 2};
  const std::vector<double> sliver = crossed(0.00025, -0.00025), nearer = crossed(0.0001, -0.0001);
  const std::vector<double> flat = {0, 0, 0, 0.01, 0, 0, 0, 0, 0.01, 0.01, 0, 0.01};
  const std::vector<double> inv_mass(4, 1.0);
  const sim::SelfContactConfig config;
  for (const bool made_as_sliver : {true, false}) {
    sim::SelfCollision self(made_as_sliver ? sliver : flat, triangles);
    std::vector<double> x = nearer;
    const uint32_t contacts = self.resolve(x, sliver, inv_mass, config);
    EXPECT_EQ(contacts, made_as_sliver ? 0u : 1u) << (made_as_sliver ? "made as a sliver" : "made flat");
    if (made_as_sliver) EXPECT_EQ(x, nearer);
  }
}

TEST(ClothSim, SelfCollisionCandidatesFindWhatAFreshSearchFinds) {
  const sim::PlaneCollider floor({0, 0, 0}, {0, 1, 0});
  const Sheet sheet = make_sheet(15, 31, 0.14, 0.3, {0, 0, 0}, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitZ());
  // The upper half over the lower, 1 cm up, the two joined by a steep ramp.
  std::vector<double> folded(sheet.vertices.begin(), sheet.vertices.end());
  for (int j = 0; j < sheet.ny; ++j) {
    for (int i = 0; i < sheet.nx; ++i) {
      const uint32_t v = sheet.id(i, j);
      const int back = j - sheet.ny / 2;
      folded[3 * v + 1] = 0.003 + (back > 0 ? 0.01 : 0.0);
      folded[3 * v + 2] = back > 0 ? 0.15 - 0.01 * back + 0.005 : 0.01 * j;
    }
  }
  std::vector<double> result[3];
  uint64_t rebuilds[3] = {};
  const double margins[3] = {0.0, 0.004, 0.03};
  for (int m = 0; m < 3; ++m) {
    sim::SimConfig config;
    config.self_collision = true;
    config.self_margin = margins[m];
    sim::ClothSim cloth(sheet.vertices, sheet.triangles, config);
    cloth.set_positions(folded);
    cloth.add_collider(&floor);
    uint32_t contacts = 0;
    for (int f = 0; f < 20; ++f) {
      for (int k = 0; k < config.substeps; ++k) {
        cloth.substep();
        contacts = std::max(contacts, cloth.self_contacts());
      }
    }
    result[m].assign(cloth.positions().begin(), cloth.positions().end());
    rebuilds[m] = cloth.self_rebuilds();
    std::printf("margin %.3f m: candidate lists made %llu times in %d substeps; at most %u contacts a substep\n", margins[m],
                static_cast<unsigned long long>(rebuilds[m]), 20 * config.substeps, contacts);
    EXPECT_GT(contacts, 50u);
  }
  EXPECT_GT(rebuilds[0], rebuilds[1]);
  EXPECT_GT(rebuilds[1], rebuilds[2]);
  for (int m = 1; m < 3; ++m) {
    ASSERT_EQ(result[m].size(), result[0].size());
    EXPECT_EQ(std::memcmp(result[m].data(), result[0].data(), result[0].size() * sizeof(double)), 0) << margins[m];
  }
}

TEST(ClothSim, SameBytesForAnyThreadCount) {
  const sim::SphereCollider sphere({0, 0, 0}, 0.1);
  const Sheet sheet = make_sheet(65, 65, 0.4, 0.4, {-0.2, 0.12, 0.2}, Eigen::Vector3d::UnitX(), -Eigen::Vector3d::UnitZ());
  ASSERT_GE(sheet.vertices.size() / 3, kernels::kPdParallelVertices);
  for (bool self : {false, true}) {  // self-collision's passes run on every thread too
    sim::SimConfig config;
    config.self_collision = self;
    std::vector<double> result[2];
    for (int threads : {1, 2}) {
      omp_set_num_threads(threads);
      sim::ClothSim cloth(sheet.vertices, sheet.triangles, config);
      cloth.add_collider(&sphere);
      for (int f = 0; f < 3; ++f) cloth.frame();
      result[threads - 1].assign(cloth.positions().begin(), cloth.positions().end());
    }
    omp_set_num_threads(omp_get_num_procs());
    ASSERT_EQ(result[0].size(), result[1].size());
    EXPECT_EQ(std::memcmp(result[0].data(), result[1].data(), result[0].size() * sizeof(double)), 0) << self;
  }
}

TEST(ClothSim, RejectsBadInput) {
  const Sheet sheet = make_sheet(3, 3, 0.1, 0.1, {0, 0, 0}, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY());
  std::vector<uint32_t> bad = sheet.triangles;
  bad[4] = 99;
  EXPECT_THROW(sim::ClothSim(sheet.vertices, bad), Error);
  std::vector<float> nan = sheet.vertices;
  nan[2] = NAN;
  EXPECT_THROW(sim::ClothSim(nan, sheet.triangles), Error);
  std::vector<float> flat = sheet.vertices;
  for (size_t i = 0; i < flat.size(); i += 3) flat[i] = 0;  // every triangle degenerate
  EXPECT_THROW(sim::ClothSim(flat, sheet.triangles), Error);
  // Settings out of range, one at a time, each named by what it sets.
  const std::vector<std::pair<const char*, std::function<void(sim::SimConfig&)>>> wrong = {
      {"substeps 0", [](sim::SimConfig& c) { c.substeps = 0; }},
      {"self_margin < 0", [](sim::SimConfig& c) { c.self_margin = -1e-3; }},
      {"strain_passes < 0", [](sim::SimConfig& c) { c.strain_passes = -1; }},
      {"strain_passes > 64", [](sim::SimConfig& c) { c.strain_passes = 65; }},
      {"strain_relaxation 0", [](sim::SimConfig& c) { c.strain_relaxation = 0; }},
      {"strain_relaxation 2", [](sim::SimConfig& c) { c.strain_relaxation = 2; }},
      {"strain_margin < 0", [](sim::SimConfig& c) { c.strain_margin = -0.01; }},
      {"strain_margin at the limit", [](sim::SimConfig& c) { c.strain_margin = c.fabric.strain_limit; }},
  };
  for (const auto& [what, set] : wrong) {
    sim::SimConfig config;
    set(config);
    EXPECT_THROW(sim::ClothSim(sheet.vertices, sheet.triangles, config), Error) << what;
  }
  sim::SimConfig none;
  none.strain_passes = 0;  // no strain limiting: allowed
  EXPECT_NO_THROW(sim::ClothSim(sheet.vertices, sheet.triangles, none));
}

}  // namespace
}  // namespace kdsm
