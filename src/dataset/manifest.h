#pragma once
// The record of a finished dataset (DIR/dataset.txt, which `generate --resume`, `merge`,
// `train` and `eval` read back) and the manifest.json written from it. Split from
// generate.cpp so that the manifest's reader links without the pipeline (fuzz/).
#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "embed/methods.h"

namespace kdsm::dataset {

// The facts of a finished dataset and what the manifest prints of them.
struct DatasetMeta {
  std::string settings_key, inputs_key, inputs_json, backend;
  size_t begin = 0, end = 0, total = 0, shard_index = 0, shard_count = 1, vertices = 0;
  uint64_t seed = 1;
  struct File {
    std::string name, dtype;
    std::vector<size_t> shape;
    uint32_t crc = 0;
  };
  std::vector<File> files;
  embed::Table1 table;
  std::vector<std::pair<size_t, std::string>> failures;
  // Coverage (issue 20): the poses with cloth vertices in no deformed tet, with how many,
  // of `coverage_poses` computed poses. From stats.csv (coverage_from_csv); in
  // manifest.json, not in dataset.txt (a merge counts its merged stats.csv again).
  std::vector<std::pair<size_t, size_t>> uncovered;
  size_t coverage_poses = 0;
  std::string timings_json;  // a JSON object's text
  // The run's per-stage table (stage_table.h: a JSON array), or empty (a merge). Not in
  // dataset.txt: it describes the run that wrote the manifest, not the data.
  std::string stages_json;
};

// A pose whose simulated ground truth failed the plausibility filters fails with a reason
// holding this; the manifest counts them as "rejected".
inline constexpr const char* kRejectedPrefix = "implausible ground truth: ";
size_t rejected_poses(const std::vector<std::pair<size_t, std::string>>& failures);

// Fills m.uncovered and m.coverage_poses from stats.csv's text (its header names the
// columns pose, ok and candidates_0; a failed pose, ok = 0, is not counted).
void coverage_from_csv(const std::string& csv, DatasetMeta& m);

// Writes DIR/dataset.txt and DIR/manifest.json, each atomically.
void write_dataset_meta(const std::filesystem::path& out, const DatasetMeta& m);
// Reads DIR/dataset.txt; kdsm::Error (stage "generate", kInput) naming the file for a
// missing or malformed record.
DatasetMeta read_dataset_meta(const std::filesystem::path& dir);

// The pose count of a finished dataset, read from DIR/dataset.txt with every check merge
// applies to it (kdsm::Error kInput naming the file otherwise); the manifest fuzzer's entry.
size_t dataset_poses(const std::filesystem::path& dir);

// Text helpers shared with generate.cpp: 8 hex digits; newlines and commas made ';' (one
// CSV/record field).
std::string hex(uint32_t v);
std::string one_line(std::string s);

}  // namespace kdsm::dataset
