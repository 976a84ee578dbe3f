#pragma once
// Fabric presets for the cloth simulator (src/sim/cloth_sim.h), SI units.
//
// cotton_jersey(): a single-jersey cotton knit, the usual T-shirt fabric.
//   density    0.18 kg/m²   single jersey is sold at 140–200 g/m² (fabric weight, GSM)
//   stretch    100 N/m      the membrane's 2D Young's modulus at small strain (stress per
//                           unit width per unit strain): knits are soft, their initial
//                           tensile modulus (KES-FB1 tensile tests of cotton knits) is of
//                           the order of 10²–10³ N/m, wovens 10³–10⁴; a 60 cm shirt
//                           hanging from its shoulders stretches by ρgL/(2k) ≈ 0.3 % here
//   strain_limit 0.10       knits extend freely to ~10 % and stiffen sharply beyond
//   bending    2e-6 N·m     KES-FB2 bending rigidity of cotton jersey, 0.01–0.03
//                           gf·cm²/cm (1 gf·cm²/cm = 9.81e-5 N·m)
//   friction   0.4          cotton against skin, Coulomb μ (skin–textile measurements
//                           report 0.3–0.5)
//   thickness  1 mm         cloth–cloth contact distance (GarmentCodeData's setting)
// These are representative values, not a measured sample: a user with a measured fabric
// sets the fields directly.
#include <string>

namespace kdsm::sim {

struct Fabric {
  std::string name;
  double density = 0;       // kg/m²
  double stretch = 0;       // N/m
  double strain_limit = 0;  // largest |principal strain| the limit allows
  double bending = 0;       // N·m
  double friction = 0;      // Coulomb μ against bodies
  double thickness = 0;     // m, cloth–cloth contact distance

  static Fabric cotton_jersey() { return {"cotton jersey", 0.18, 100.0, 0.10, 2e-6, 0.4, 0.001}; }
};

}  // namespace kdsm::sim
