// `kdsm methods`: Method 1, Method 2 and the Hybrid on the sample's ground truth, the
// paper's Table 1 for our data, and pictures of one pose.
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "base/error.h"
#include "cli/commands.h"
#include "cli/ground_truth_source.h"
#include "cli/progress.h"
#include "cloth/pixel_image.h"
#include "cloth/pixel_map.h"
#include "dataset/pose_sampler.h"
#include "embed/methods.h"
#include "io/atomic_file.h"
#include "io/bitmap_font.h"
#include "io/mesh_render.h"
#include "io/png.h"
#include "kdsm/build.h"
#include "sample/mannequin.h"
#include "sample/tshirt.h"
#include "sample/pose_limits.h"

namespace kdsm::cli {

const char* const kMethodsHelp =
    "usage: kdsm methods --out DIR [--kdsm FILE.kdsm] [--poses N] [--seed S] [--threshold CM]\n"
    "                    [--validation parent-near-morph|morph-near-method2] [--no-guard]\n"
    "                    [--backend cpu|vulkan|auto] [--device N] [--quiet]\n"
    "\n"
    "Runs the paper's three ways of turning ground-truth cloth into material-space\n"
    "displacements d(θ) on the built-in sample: N random poses (default 20, --seed), their\n"
    "simulated ground truth of the sample T-shirt, then per pose Method 1 (a random parent among\n"
    "the pruned candidates), Method 2 (UVN offsets from the body surface) and the Hybrid\n"
    "(Method 1 where unambiguous, Poisson morph of Method 2 elsewhere; --threshold, default\n"
    "1 cm; --validation, as for kdsm generate). The KDSM is built at default settings unless --kdsm gives one built from the\n"
    "mannequin. Writes DIR/table1.md and table1.json (max and mean vertex error after\n"
    "skinning and max and mean ‖Δd‖ over cloth edges, cm; the hybrid's vertex shares),\n"
    "DIR/d_pose0.png (d of pose 0 as front|back pixel images, the three methods one above\n"
    "the other, one colour scale) and DIR/hybrid_pose0.png (pose 0's cloth coloured by the\n"
    "hybrid's vertex state: grey single parent, blue chosen, green validated, red morphed).\n";

namespace {

// The three methods' d of one pose as pixel images, stacked, one scale, labelled.
void write_d_views(const std::filesystem::path& path, const cloth::PixelMap& map,
                   const sample::Tshirt& shirt, const embed::PoseMethods& m) {
  const std::vector<float>* d[3] = {&m.method1.d, &m.method2.d, &m.hybrid.d};
  const char* names[3] = {"method 1", "method 2", "hybrid"};
  float range = 0;
  for (float x : m.method2.d) range = std::max(range, std::abs(x));
  std::vector<std::vector<uint8_t>> images;
  uint32_t width = 0, height = 0;
  for (int k = 0; k < 3; ++k) {
    std::vector<float> values = *d[k];
    for (float& x : values) x = std::isnan(x) ? 0.0f : x;  // Method 1's undefined: 0
    uint32_t w = 0, h = 0;
    images.push_back(cloth::render_pixel_preview(
        cloth::encode_pixels(map, shirt.vertices, shirt.triangles, values), range, 3, &w, &h, "m"));
    width = std::max(width, w);
    height = h;
  }
  const uint32_t label = 24, total_h = 3 * (height + label);
  std::vector<uint8_t> rgb(size_t(width) * total_h * 3, 255);
  for (int k = 0; k < 3; ++k) {
    const uint32_t y0 = uint32_t(k) * (height + label);
    io::draw_text(rgb, width, total_h, 8, int(y0 + 6), names[k], {0, 0, 0}, 2);
    const uint32_t w = uint32_t(images[size_t(k)].size() / 3 / height);
    for (uint32_t y = 0; y < height; ++y) {
      std::copy_n(&images[size_t(k)][3 * size_t(y) * w], 3 * size_t(w),
                  &rgb[3 * ((size_t(y0) + label + y) * width)]);
    }
  }
  io::write_png(path, width, total_h, rgb);
}

// The cloth coloured by hybrid state, front and back, with a legend of the four colours.
void write_state_views(const std::filesystem::path& path, std::span<const float> cloth,
                       const sample::Tshirt& shirt, std::span<const float> colours,
                       const float (&palette)[4][3]) {
  const io::RenderMesh mesh[] = {{cloth, shirt.triangles, {200, 200, 200}, colours}};
  uint32_t w[2], h[2];
  std::vector<uint8_t> view[2] = {io::render_meshes(mesh, io::View::kFront, {}, &w[0], &h[0]),
                                  io::render_meshes(mesh, io::View::kBack, {}, &w[1], &h[1])};
  const uint32_t legend = 30, width = w[0] + w[1], height = std::max(h[0], h[1]) + legend;
  std::vector<uint8_t> rgb(size_t(width) * height * 3, 255);
  for (int k = 0; k < 2; ++k) {
    for (uint32_t y = 0; y < h[k]; ++y) {
      std::copy_n(&view[k][3 * size_t(y) * w[k]], 3 * size_t(w[k]),
                  &rgb[3 * (size_t(y) * width + (k ? w[0] : 0))]);
    }
  }
  int x = 8;
  const char* names[4] = {"single parent", "chosen", "validated", "morphed"};
  for (int s = 0; s < 4; ++s) {
    const std::array<uint8_t, 3> c = {uint8_t(255 * palette[s][0]), uint8_t(255 * palette[s][1]),
                                      uint8_t(255 * palette[s][2])};
    io::draw_text(rgb, width, height, x, int(height - legend + 8), "#", c, 2);  // a swatch
    x += io::text_width("# ", 2);
    io::draw_text(rgb, width, height, x, int(height - legend + 8), names[s], {0, 0, 0}, 2);
    x += io::text_width(names[s], 2) + 24;
  }
  io::write_png(path, width, height, rgb);
}

}  // namespace

int run_methods(Args& args) {
  const std::optional<std::string> out_arg = args.value("--out");
  const std::optional<std::string> kdsm_file = args.value("--kdsm");
  const size_t num_poses = size_t(args.integer("--poses", 20, 1, 1'000'000));
  const uint64_t seed = args.integer("--seed", sample::kPoseSeed, 0, UINT64_MAX);
  const bool quiet = args.flag("--quiet");
  embed::HybridConfig hybrid;
  hybrid.threshold = float(args.real("--threshold", 100.0 * hybrid.threshold, 0.0, 100.0) / 100);
  hybrid.validation = embed::parse_validation(args.text("--validation", "parent-near-morph"));
  hybrid.guard = !args.flag("--no-guard");
  const kernels::KernelOptions options = read_backend_options(args);
  const GroundTruthOptions gt_options = read_ground_truth_options(args);
  args.finish();
  if (!out_arg) throw Error("cli", ErrorKind::kUsage, "kdsm methods needs --out DIR");
  std::error_code ec;
  std::filesystem::create_directories(*out_arg, ec);
  if (ec) throw Error("io", ErrorKind::kIo, "cannot create " + *out_arg + ": " + ec.message());
  const std::filesystem::path out = *out_arg;

  kernels::Kernels kernels = kernels::make_kernels(options);
  if (!kernels.notice.empty() && !quiet) std::fprintf(stderr, "%s\n", kernels.notice.c_str());
  const build::Kdsm kdsm = kdsm_file ? build::read_kdsm(*kdsm_file)
                                     : build::run_build(build::BuildConfig::defaults(),
                                                        sample::make_mannequin(), nullptr);
  if (kdsm.body.source != "mannequin") {
    throw Error("methods", ErrorKind::kUnsupported,
                (kdsm_file ? *kdsm_file : std::string("the KDSM")) +
                    ": kdsm methods runs on the sample (a KDSM built from the mannequin); this "
                    "one was built from " + kdsm.body.source);
  }
  const sample::Tshirt shirt = sample::make_tshirt_cached({}, kdsm.body, sample::shirt_cache_dir());
  const cloth::PixelMap map = cloth::make_pixel_map(shirt.vertices, shirt.triangles, 128);
  dataset::PoseSampler sampler(kdsm.body.skeleton, seed);
  std::vector<body::Pose> poses;
  for (size_t i = 0; i < num_poses; ++i) poses.push_back(sampler.next().pose);
  std::vector<std::vector<float>> gt(num_poses);
  {
    // Simulated (src/sim/ground_truth.h); an implausible pose is used all the same here
    // (`kdsm generate` rejects it).
    const GroundTruthSource source(gt_options, kdsm, shirt.vertices, shirt.triangles);
    source.note_backend(options.backend);
    Progress progress("ground truth", num_poses, quiet);
    size_t done = 0;
    source.run(poses, 0, [&](size_t i, sim::GroundTruthResult&& r) {
      if (!r.error.empty()) throw Error("methods", ErrorKind::kInternal, "pose " + std::to_string(i) + ": " + r.error);
      gt[i] = std::move(r.positions);  // empty: rejected on its body alone, not simulated
      progress.update(++done);
    });
    progress.finish();
  }
  size_t unsimulated = 0;
  for (const std::vector<float>& g : gt) unsimulated += g.empty() ? 1 : 0;
  if (unsimulated && !quiet) {
    std::fprintf(stderr, "kdsm methods: %zu of %zu poses left out: the body intersects itself under the cloth (not simulated)\n",
                 unsimulated, num_poses);
  }
  bool first = true;
  embed::MethodsRunner runner(kdsm, shirt.vertices, shirt.triangles, kernels, seed, hybrid);
  Progress progress("methods", num_poses, quiet);
  for (size_t i = 0; i < num_poses; ++i) {
    if (gt[i].empty()) {
      progress.update(i + 1);
      continue;
    }
    const embed::PoseMethods m = runner.run(poses[i], gt[i], i);
    if (first) {
      first = false;
      write_d_views(out / "d_pose0.png", map, shirt, m);
      std::vector<float> colours(shirt.vertices.size());
      const float palette[4][3] = {{0.75f, 0.75f, 0.75f}, {0.2f, 0.4f, 0.9f}, {0.1f, 0.7f, 0.2f}, {0.9f, 0.15f, 0.1f}};
      for (size_t p = 0; p < m.hybrid.state.size(); ++p) {
        std::copy_n(palette[int(m.hybrid.state[p])], 3, &colours[3 * p]);
      }
      write_state_views(out / "hybrid_pose0.png", gt[i], shirt, colours, palette);
    }
    progress.update(i + 1);
  }
  progress.finish();
  embed::Table1 t = runner.table();
  t.describe(hybrid);
  io::write_atomically(out / "table1.md", [&](std::ostream& o) { o << t.markdown(); });
  io::write_atomically(out / "table1.json", [&](std::ostream& o) { o << t.json(); });
  std::printf("kdsm methods: %zu poses of the sample on the %s backend (%s)\n\n%s\nwrote "
              "table1.md, table1.json, d_pose0.png, hybrid_pose0.png to %s\n",
              num_poses, kernels::to_string(kernels.backend), kernels.device_name.c_str(),
              t.markdown().c_str(), out.string().c_str());
  return 0;
}

}  // namespace kdsm::cli
