// `kdsm body`: load a body (glTF), print what was read, optionally write it for a look.
#include <cstdio>
#include <filesystem>

#include "base/error.h"
#include "body/gltf_import.h"
#include "cli/commands.h"
#include "embed/method2.h"
#include "io/ply.h"
#include "kernels/kernels.h"

namespace kdsm::cli {

const char* const kBodyHelp =
    "usage: kdsm body FILE.glb|FILE.gltf [--out DIR] [--animation NAME] [--frame N]\n"
    "\n"
    "Loads a skinned glTF 2.0 character as kdsm reads it — skeleton (joint names kept),\n"
    "T-pose mesh skinned at the bind pose (metres, Y up), up to 8 influences per vertex,\n"
    "animations as poses — and prints a summary.\n"
    "\n"
    "  --out DIR         write DIR/rest.ply (the rest mesh) and, with --animation,\n"
    "                    DIR/posed.ply (the mesh skinned to that frame)\n"
    "  --animation NAME  an animation of the file (see the summary)\n"
    "  --frame N         frame of that animation (default 0)\n";

int run_body(Args& args) {
  const std::optional<std::string> out_dir = args.value("--out");
  const std::optional<std::string> animation = args.value("--animation");
  const uint64_t frame = args.integer("--frame", 0, 0, 1'000'000);
  const std::vector<std::string> files = args.positional();
  args.finish();
  if (files.size() != 1) throw Error("cli", ErrorKind::kUsage, "kdsm body takes one FILE (see --help)");

  const body::Body b = body::load_gltf(files[0]);
  const auto box = body::bounds(b.mesh);
  std::printf("%s: %zu joints, %zu vertices, %zu triangles in %zu pieces\n", b.source.c_str(),
              b.skeleton.size(), b.mesh.num_vertices(), b.mesh.num_triangles(), b.pieces.size());
  for (const body::BodyPiece& p : b.pieces) {
    std::printf("  piece %-24s %7u vertices %7u triangles\n", p.name.c_str(), p.num_vertices,
                p.num_triangles);
  }
  std::printf("  bounds (m): x [%.3f, %.3f]  y [%.3f, %.3f]  z [%.3f, %.3f]  height %.3f\n",
              box[0], box[3], box[1], box[4], box[2], box[5], box[4] - box[1]);
  std::printf("  root joint %s; animations:", b.skeleton.names[0].c_str());
  for (const body::Animation& a : b.animations) {
    std::printf(" %s (%zu frames, %.2f s)", a.name.c_str(), a.frames.size(),
                a.times.empty() ? 0.0 : a.times.back() - a.times.front());
  }
  std::printf("%s\n", b.animations.empty() ? " none" : "");

  const body::Animation* chosen = nullptr;
  if (animation) {
    for (const body::Animation& a : b.animations) {
      if (a.name == *animation) chosen = &a;
    }
    if (!chosen) throw Error("cli", ErrorKind::kUsage, "no animation " + *animation + " in " + b.source);
    if (frame >= chosen->frames.size()) {
      throw Error("cli", ErrorKind::kUsage, "--frame " + std::to_string(frame) + ": " + chosen->name +
                                                " has " + std::to_string(chosen->frames.size()) + " frames");
    }
  }
  if (out_dir) {
    const std::filesystem::path dir(*out_dir);
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (ec) throw Error("io", ErrorKind::kIo, "cannot create " + dir.string() + ": " + ec.message());
    io::write_ply_mesh(dir / "rest.ply", b.mesh.vertices, b.mesh.triangles);
    std::printf("  wrote %s\n", (dir / "rest.ply").string().c_str());
    if (chosen) {
      const std::vector<float> posed =
          embed::BodyPoser(b, kernels::make_kernels({kernels::Backend::kCpu}))(chosen->frames[frame]);
      io::write_ply_mesh(dir / "posed.ply", posed, b.mesh.triangles);
      std::printf("  wrote %s (%s frame %llu)\n", (dir / "posed.ply").string().c_str(),
                  chosen->name.c_str(), (unsigned long long)frame);
    }
  }
  return 0;
}

}  // namespace kdsm::cli
