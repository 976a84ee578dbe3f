// `kdsm shirt`: the sample T-shirt of a body, as OBJ with its front/back pixel coordinates.
#include <cstdio>
#include <filesystem>

#include "base/error.h"
#include "body/gltf_import.h"
#include "cli/commands.h"
#include "cloth/pixel_image.h"
#include "cloth/pixel_map.h"
#include "io/mesh_io.h"
#include "sample/mannequin.h"
#include "sample/tshirt.h"

namespace kdsm::cli {

const char* const kShirtHelp =
    "usage: kdsm shirt (--sample | --body FILE.glb) --out DIR [--offset CM] [--spacing CM]\n"
    "                  [--hem-ease CM] [--sleeve-ease CM] [--resolution N]\n"
    "\n"
    "Makes the sample T-shirt: the surface 2 cm (--offset) off the torso and upper arms,\n"
    "with ease — 2 cm more at the waist (--hem-ease, growing from nothing at shoulder\n"
    "height) and 1.5 cm more at the sleeve ends (--sleeve-ease, from nothing at the\n"
    "shoulder joint), so it hangs and folds; 0 for both gives the plain offset surface —\n"
    "cut at the neck, waist and mid upper arms (four openings), relaxed to well-shaped\n"
    "triangles. --spacing (default 2 cm) sets the resolution (~7k vertices on the\n"
    "mannequin). Writes DIR/tshirt.obj with texture coordinates in a front|back atlas of\n"
    "two N×N pixel images (default 128): u = (side + column/N)/2, v = 1 − row/N, and\n"
    "DIR/tshirt_pixels.png, the rest positions encoded as the front|back pixel images.\n";

int run_shirt(Args& args) {
  const bool sample = args.flag("--sample");
  const std::optional<std::string> body_file = args.value("--body");
  const std::optional<std::string> out_dir = args.value("--out");
  sample::TshirtConfig config;
  auto centimetres = [&](const char* name, double fallback) {
    const std::optional<std::string> v = args.value(name);
    if (!v) return fallback;
    char* end = nullptr;
    const double x = std::strtod(v->c_str(), &end);
    if (end == v->c_str() || *end || !(x > 0 && x < 10)) {
      throw Error("cli", ErrorKind::kUsage, std::string(name) + " " + *v + ": expected centimetres in (0, 10)");
    }
    return x / 100.0;
  };
  config.offset = centimetres("--offset", config.offset);
  config.spacing = centimetres("--spacing", config.spacing);
  auto ease = [&](const char* name, double fallback) {
    const std::optional<std::string> v = args.value(name);
    if (!v) return fallback;
    char* end = nullptr;
    const double x = std::strtod(v->c_str(), &end);
    if (end == v->c_str() || *end || !(x >= 0 && x <= 10)) {
      throw Error("cli", ErrorKind::kUsage, std::string(name) + " " + *v + ": expected centimetres in [0, 10]");
    }
    return x / 100.0;
  };
  config.hem_ease = ease("--hem-ease", config.hem_ease);
  config.sleeve_ease = ease("--sleeve-ease", config.sleeve_ease);
  const auto resolution = uint32_t(args.integer("--resolution", 128, 16, 4096));
  args.finish();
  if (sample == bool(body_file)) throw Error("cli", ErrorKind::kUsage, "kdsm shirt needs exactly one of --sample and --body FILE");
  if (!out_dir) throw Error("cli", ErrorKind::kUsage, "kdsm shirt needs --out DIR");
  const body::Body body = sample ? sample::make_mannequin() : body::load_gltf(*body_file);
  const sample::Tshirt shirt = sample::make_tshirt(config, body);
  const cloth::PixelMap map = cloth::make_pixel_map(shirt.vertices, shirt.triangles, resolution);
  std::error_code ec;
  std::filesystem::create_directories(*out_dir, ec);
  if (ec) throw Error("io", ErrorKind::kIo, "cannot create " + *out_dir + ": " + ec.message());
  const std::string path = (std::filesystem::path(*out_dir) / "tshirt.obj").string();
  io::write_obj(path, shirt.vertices, shirt.triangles, cloth::atlas_uv(map));
  // A look at the mapping: the rest positions about the shirt's centre, as pixel images.
  std::vector<float> centred = shirt.vertices;
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (size_t v = 0; v < centred.size() / 3; ++v) centre += Eigen::Map<const Eigen::Vector3f>(&centred[3 * v]).cast<double>();
  centre /= double(centred.size() / 3);
  for (size_t v = 0; v < centred.size() / 3; ++v) {
    for (int c = 0; c < 3; ++c) centred[3 * v + size_t(c)] -= float(centre[c]);
  }
  const std::string png = (std::filesystem::path(*out_dir) / "tshirt_pixels.png").string();
  cloth::write_pixel_preview(png, cloth::encode_pixels(map, shirt.vertices, shirt.triangles, centred));
  size_t front = 0;
  for (uint8_t s : map.side) front += s == 0;
  std::printf("kdsm shirt: %s → %zu vertices (%zu front, %zu back), %zu triangles, %zu openings\n",
              body.source.c_str(), shirt.vertices.size() / 3, front, map.side.size() - front,
              shirt.triangles.size() / 3, shirt.boundary_loops.size());
  std::printf("  wrote %s and %s (rest positions about the centre as front|back pixel images)\n",
              path.c_str(), png.c_str());
  return 0;
}

}  // namespace kdsm::cli
