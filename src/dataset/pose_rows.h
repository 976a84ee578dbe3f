#pragma once
// One pose's rows of the dataset (generate.h has the arrays): the computation `kdsm
// generate` runs per pose, apart from the run around it (chunks, workers, the store), so a
// test can call it on one pose.
//   compute_row    checks the pose's ground truth, runs the three methods (MethodsRunner),
//                  takes the requested d's (Method 1's undefined vertices: Method 2's
//                  value), rasterises their pixel images, writes the previews, formats the
//                  pose's stats.csv line; in two parts, run_pose_methods (the check and the
//                  runner: its kernels, one pose at a time) and finish_row (the rest, on
//                  the host alone, so any number of poses at once);
//   chunk_values   a chunk's rows laid out as the store's arrays (dataset_arrays' order),
//                  NaN for a failed pose.
#include <cstddef>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "cloth/pixel_map.h"
#include "dataset/chunk_store.h"
#include "dataset/generate.h"
#include "embed/methods.h"

namespace kdsm::dataset {

// What one pose produced.
struct PoseRow {
  std::string error;                          // why the pose failed; empty: it did not
  std::vector<std::vector<float>> d, images;  // per requested method (#V×3, 6×R×R)
  embed::Table1 table;                        // its terms of Table 1
  std::string csv;                            // its stats.csv line
  double ms[5] = {0, 0, 0, 0, 0};             // method1, method2, hybrid, table, images
};

// What every pose's row reads, the same for the whole run.
struct RowInputs {
  const GenerateJob& job;
  const GenerateSettings& settings;
  const cloth::PixelMap& map;                // the cloth's pixel map at the image size
  std::filesystem::path previews;            // PNGs of the first settings.previews poses
};

// The arrays of a run, in order: inputs, rotations, d_<m> per method, images_<m> per
// method, gt (when generated).
std::vector<ChunkStore::Array> dataset_arrays(const GenerateJob& job, const GenerateSettings& settings);

// stats.csv's header for the job's ground-truth columns.
std::string stats_header(const GenerateJob& job);

// Pose `pose`'s row (pose: a global index into job.poses) from its ground truth (gt: #V×3,
// or gt_error saying why there is none; gt_csv: the loader's stats fields). A failure of
// the pose — bad ground truth, a method's error — is the row's error, and its csv the
// failed line. A device failure (kdsm::Error kDevice) is rethrown: not the pose's fault.
PoseRow compute_row(embed::MethodsRunner& runner, const RowInputs& in, size_t pose, std::span<const float> gt,
                    const std::string& gt_error, const std::string& gt_csv);

// compute_row's first part: the ground truth's check and the three methods.
struct PoseMethodsRow {
  std::string error;  // why the pose failed; empty: it did not
  bool evaluated = false;  // Table 1's vertex errors measured on this pose
  embed::PoseMethods methods;
};
PoseMethodsRow run_pose_methods(embed::MethodsRunner& runner, const RowInputs& in, size_t pose,
                                std::span<const float> gt, const std::string& gt_error);
// Its second part: the row from the methods' results. Reads only its arguments and writes
// only its own preview files, so poses may be finished in parallel.
PoseRow finish_row(const RowInputs& in, size_t pose, PoseMethodsRow&& methods, const std::string& gt_csv);

// The rows of poses [global_first, global_first + rows.size()) as the arrays' values,
// moving the rows' d's and images out. gt: the chunk's ground truth (written when the job
// generated it; a pose without: NaN).
std::vector<std::vector<float>> chunk_values(const RowInputs& in, size_t global_first, std::vector<PoseRow>& rows,
                                             const std::vector<std::vector<float>>& gt);

}  // namespace kdsm::dataset
