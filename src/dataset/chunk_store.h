#pragma once
// Where `kdsm generate` keeps a run while it works, and what `kdsm merge` shares of it
// (generate.h has the folder's layout):
//   DatasetArray  one array of the dataset: its .part file and the CRC-32 of its rows so
//                 far, combined chunk by chunk, so the finished file's CRC-32 needs no
//                 second read (merge writes its arrays through it too);
//   ChunkStore    the run: run.txt (the run key: settings, inputs, range — a resume with
//                 others is refused), the arrays, and one record per finished chunk
//                 (chunks/chunk_NNNNNN.txt: its rows' CRC-32 per array, its stats lines,
//                 its Table 1 terms, its failures), written by a writer thread after the
//                 rows are synced, so a kill at any moment leaves either a whole record or
//                 none. On resume, finished() re-reads a record and checks its rows'
//                 CRC-32 in the .part files; a chunk that does not match is redone.
#include <cstdint>
#include <filesystem>
#include <future>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "dataset/manifest.h"
#include "embed/methods.h"
#include "io/npy.h"

namespace kdsm::dataset {

// Throws kdsm::Error (kUsage) when `out` holds a finished dataset, or an unfinished run and
// not resume: what the store checks first, for a caller to check before it loads inputs.
void check_output_folder(const std::filesystem::path& out, bool resume);

class DatasetArray {
 public:
  // path: the array's final name ("…/d_hybrid.npy"); its rows are written to path.part.
  DatasetArray(const std::filesystem::path& path, size_t rows, std::vector<size_t> row_shape, bool half,
               bool resume);
  const std::string& name() const { return name_; }
  const std::vector<size_t>& row_shape() const { return row_shape_; }
  std::string dtype() const { return half_ ? "float16" : "float32"; }
  size_t row_values() const { return file_.row_values(); }
  size_t row_bytes() const { return file_.row_bytes(); }
  bool reopened() const { return file_.reopened(); }
  // Writes rows from float32 values; returns the CRC-32 of the bytes written. Rows must come
  // in order for the whole-file CRC-32 (count() adds a chunk resume found whole).
  uint32_t write_rows(size_t first, std::span<const float> values);
  void write_bytes(size_t first, std::span<const uint8_t> bytes);  // rows already in the dtype
  // Counts rows an earlier run wrote (bytes of them, their CRC-32) into the file's CRC-32.
  void count(uint32_t crc, size_t bytes);
  std::vector<uint8_t> read_rows(size_t first, size_t count) const { return file_.read_rows(first, count); }
  void sync() { file_.sync(); }
  // Renames the .part into place; the manifest's entry (shape with `rows` first, CRC-32).
  DatasetMeta::File finish(size_t rows);

 private:
  std::string name_;
  std::vector<size_t> row_shape_;
  bool half_;
  io::NpyPartFile file_;
  uint32_t data_crc_ = 0;
  size_t data_bytes_ = 0;
};

// What a chunk's record holds beside its rows' CRC-32s.
struct ChunkRecord {
  std::vector<std::string> rows;  // stats.csv lines, one per pose
  embed::Table1 table;
  std::vector<std::pair<size_t, std::string>> failures;  // global pose, reason
};

class ChunkStore {
 public:
  struct Array {
    std::string name;
    std::vector<size_t> row_shape;
    bool half = false;
  };
  // Opens the run in `out` (created): refuses a finished dataset, an unfinished run
  // without resume, or one whose run key differs; with resume, reopens the .part arrays
  // (any of them missing or changed: every record is dropped). rows: the run's rows.
  // Throws kdsm::Error (stage "generate": kUsage, kIo).
  ChunkStore(const std::filesystem::path& out, const std::string& run_key, size_t rows,
             const std::vector<Array>& arrays, bool resume);
  ~ChunkStore();
  ChunkStore(const ChunkStore&) = delete;
  ChunkStore& operator=(const ChunkStore&) = delete;

  size_t num_arrays() const { return arrays_.size(); }
  size_t row_values(size_t array) const { return arrays_[array]->row_values(); }

  // Chunk c (rows [first, first + count), global poses from global_first), when an earlier
  // run finished it and its rows match its record: the record (its rows counted into the
  // arrays' CRC-32s). Otherwise nothing (a damaged record is removed and counted).
  std::optional<ChunkRecord> finished(size_t c, size_t first, size_t global_first, size_t count);
  size_t redone_chunks() const { return redone_; }

  // Hands chunk c's rows (values[a]: array a's rows in order) and record to the writer
  // thread, after the previous chunk's writing finished: it writes, checksums and syncs
  // the rows, then renames the record into place. Rethrows a writing error of an earlier
  // chunk.
  void write(size_t c, size_t first, size_t global_first, size_t count, std::vector<std::vector<float>> values,
             const ChunkRecord& record);
  void wait();  // the writer's last chunk is on disk (rethrows its error)

  // Every chunk written: renames the arrays into place and returns their manifest entries;
  // close() then removes the records and run.txt.
  std::vector<DatasetMeta::File> finish();
  void close();

 private:
  std::filesystem::path out_, chunks_, run_file_;
  size_t rows_;
  std::vector<std::unique_ptr<DatasetArray>> arrays_;
  std::future<void> writer_;
  size_t redone_ = 0;
  std::filesystem::path record_path(size_t c) const;
};

}  // namespace kdsm::dataset
