#pragma once
// Import of cloth training data: a rest cloth mesh and a ground-truth sequence — a folder
// of OBJ/PLY files, one per pose, with the rest mesh's topology — checked frame by frame.
//
// A frame's pose index is the last run of digits in its file stem (frame_0007.obj → 7).
// Problems (a pose without a file, two files for one pose, a file for a pose that does not
// exist, a file whose name has no digits, a wrong vertex count, different triangles,
// non-finite coordinates, an unreadable or malformed file) are reported with the file name
// and the numbers. With OnError::kStop the first one throws kdsm::Error (stage "import");
// with kSkip it is recorded in ClothSequence::problems and the frame is left out.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "io/mesh_io.h"

namespace kdsm::cloth {

enum class OnError { kSkip, kStop };

struct ClothSequence {
  std::vector<uint32_t> poses;        // pose index of each kept frame, increasing
  std::vector<float> positions;       // kept × #V × 3, the files' units (metres)
  std::vector<std::string> problems;  // one line each: file names first, then by pose
};

// The number of poses N in a poses .npy: float32 of shape N×J×4, unit quaternions
// (w, x, y, z) per joint. Throws kdsm::Error (stage "import", kInput; kIo when unreadable)
// naming the file and, for a bad value, the first bad pose and joint: rank ≠ 3, last
// dimension ≠ 4, N or J = 0, a non-finite value, or | |q| − 1 | > 1e-3.
size_t read_pose_count(const std::filesystem::path& poses_npy);

// Sanity of a rest mesh: at least one triangle, finite vertices, indices in range, no
// zero-area triangle (|e1 × e2| ≤ 1e-12 × longest edge², which includes repeated
// indices), a manifold surface (mesh/topology.h: no edge of three triangles, consistently
// oriented triangles, each vertex's triangles in fans). `name` (the file) starts
// the message of the kdsm::Error (stage "import", kInput) thrown for the first failure.
void check_rest_mesh(const io::TriMesh& rest, const std::string& name);

// Reads every *.obj / *.ply (any case) in `gt_dir`, sorted by name, as frames of poses
// 0..pose_count−1 and checks each against `rest` (same #V, identical triangles, finite
// coordinates). `progress(done, total)` is called after each pose is handled.
// Throws kdsm::Error (kIo) when gt_dir cannot be listed, whatever `on_error` says.
ClothSequence import_cloth_sequence(const io::TriMesh& rest, const std::filesystem::path& gt_dir,
                                    size_t pose_count, OnError on_error,
                                    const std::function<void(size_t done, size_t total)>& progress = {});

}  // namespace kdsm::cloth
