// `kdsm import`: a rest cloth mesh and its ground-truth sequence, checked frame by frame,
// into the arrays later stages load.
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "base/error.h"
#include "cli/commands.h"
#include "cloth/cloth_import.h"
#include "io/atomic_file.h"
#include "io/json_write.h"
#include "io/mesh_io.h"
#include "io/npy.h"
#include "io/ply.h"

namespace kdsm::cli {

const char* const kImportHelp =
    "usage: kdsm import --cloth REST.(obj|ply) --gt DIR --poses POSES.npy --out DIR\n"
    "                   [--on-error skip|stop]\n"
    "\n"
    "Imports cloth training data: the rest cloth mesh and a ground-truth sequence, a folder\n"
    "of OBJ/PLY files with the rest mesh's topology, one per pose. A file's pose is the last\n"
    "run of digits in its name (frame_0007.obj → pose 7). POSES.npy holds N×J×4 float32\n"
    "unit quaternions (w, x, y, z); every pose 0..N−1 needs exactly one file.\n"
    "\n"
    "  --cloth FILE         the rest mesh (.obj or .ply); checked for finite vertices,\n"
    "                       indices in range, no zero-area triangle, and a surface OpenMesh\n"
    "                       takes (no edge in 3 triangles, consistently oriented)\n"
    "  --gt DIR             the ground-truth frames (every *.obj and *.ply in DIR)\n"
    "  --poses FILE         the poses the frames belong to (.npy, N×J×4)\n"
    "  --out DIR            where to write (created)\n"
    "  --on-error skip|stop a bad frame (missing, wrong vertex count, different triangles,\n"
    "                       NaN or inf, malformed) stops the run (default) or is skipped\n"
    "\n"
    "Writes DIR/gt.npy (K×V×3 float32, the kept frames' positions), DIR/poses.npy (the K\n"
    "kept pose indices, uint32), DIR/rest.ply and DIR/import.json (counts, problems,\n"
    "settings). Exit code 3 for bad input, and with skip when no pose is kept.\n";


int run_import(Args& args) {
  const std::optional<std::string> cloth_file = args.value("--cloth");
  const std::optional<std::string> gt_dir = args.value("--gt");
  const std::optional<std::string> poses_file = args.value("--poses");
  const std::optional<std::string> out_dir = args.value("--out");
  const std::string on_error_text = args.text("--on-error", "stop");
  args.finish();
  if (!cloth_file || !gt_dir || !poses_file || !out_dir) {
    throw Error("cli", ErrorKind::kUsage, "kdsm import needs --cloth FILE, --gt DIR, --poses FILE and --out DIR");
  }
  if (on_error_text != "skip" && on_error_text != "stop") {
    throw Error("cli", ErrorKind::kUsage, "--on-error " + on_error_text + ": expected skip or stop");
  }
  const cloth::OnError on_error = on_error_text == "skip" ? cloth::OnError::kSkip : cloth::OnError::kStop;

  const io::TriMesh rest = io::read_mesh(*cloth_file);
  cloth::check_rest_mesh(rest, *cloth_file);
  const size_t n = cloth::read_pose_count(*poses_file);
  const size_t nv = rest.vertices.size() / 3, nf = rest.triangles.size() / 3;
  std::fprintf(stderr, "kdsm import: rest mesh %s: %zu vertices, %zu triangles; %zu poses\n",
               cloth_file->c_str(), nv, nf, n);

  // About ten progress lines, whatever N.
  const size_t step = std::max<size_t>(1, n / 10);
  const cloth::ClothSequence seq = cloth::import_cloth_sequence(
      rest, *gt_dir, n, on_error, [&](size_t done, size_t total) {
        if (done % step == 0 || done == total) std::fprintf(stderr, "  frames read %zu/%zu\n", done, total);
      });
  for (const std::string& p : seq.problems) std::fprintf(stderr, "  problem: %s\n", p.c_str());
  const size_t kept = seq.poses.size();

  const std::filesystem::path dir(*out_dir);
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw Error("io", ErrorKind::kIo, "cannot create " + dir.string() + ": " + ec.message());
  const size_t gt_shape[3] = {kept, nv, 3};
  io::write_npy(dir / "gt.npy", seq.positions, gt_shape);
  const size_t pose_shape[1] = {kept};
  io::write_npy(dir / "poses.npy", seq.poses, pose_shape);
  io::write_ply_mesh(dir / "rest.ply", rest.vertices, rest.triangles);
  io::Json json;
  json["settings"] = {{"cloth", *cloth_file}, {"gt", *gt_dir}, {"poses", *poses_file}, {"on_error", on_error_text}};
  json["counts"] = {{"poses", n}, {"kept", kept},        {"skipped", n - kept},
                    {"vertices", nv}, {"triangles", nf}, {"problems", seq.problems.size()}};
  json["kept_poses"] = std::vector<uint32_t>(seq.poses.begin(), seq.poses.begin() + std::ptrdiff_t(kept));
  json["problems"] = seq.problems;
  const std::string text = io::json_text(json, 2) + "\n";
  io::write_atomically(dir / "import.json", [&](std::ostream& out) { out << text; });

  std::printf("kdsm import: kept %zu of %zu poses, %zu skipped (%zu vertices each)\n", kept, n,
              n - kept, nv);
  std::printf("  wrote gt.npy, poses.npy, rest.ply, import.json to %s\n", dir.string().c_str());
  if (kept == 0) {
    throw Error("import", ErrorKind::kInput,
                "no pose was kept: every one of the " + std::to_string(n) + " poses had a problem (see " +
                    (dir / "import.json").string() + ")");
  }
  return 0;
}

}  // namespace kdsm::cli
