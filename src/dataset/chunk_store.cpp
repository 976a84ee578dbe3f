// The run's store: arrays, chunk records, resume (chunk_store.h).
#include "dataset/chunk_store.h"


#include <algorithm>
#include <fstream>
#include <iterator>
#include <map>

#include "base/checksum.h"
#include "base/error.h"
#include "io/atomic_file.h"

namespace kdsm::dataset {
namespace fs = std::filesystem;

namespace {

[[noreturn]] void fail(ErrorKind kind, const std::string& what) { throw Error("generate", kind, what); }

void write_text(const fs::path& path, const std::string& text) {
  io::write_atomically(path, [&](std::ostream& o) { o << text; });
}

std::string record_head(size_t global_first, size_t count) {
  return "kdsm-chunk 1 " + std::to_string(global_first) + " " + std::to_string(count);
}

}  // namespace

void check_output_folder(const fs::path& out, bool resume) {
  if (fs::exists(out / "manifest.json")) {
    fail(ErrorKind::kUsage, out.string() + " already holds a finished dataset (manifest.json): remove it or choose another --out");
  }
  if (!resume && fs::exists(out / "run.txt")) {
    fail(ErrorKind::kUsage, out.string() + " holds an unfinished run: pass --resume to continue it, or choose another --out");
  }
}


DatasetArray::DatasetArray(const fs::path& path, size_t rows, std::vector<size_t> row_shape, bool half, bool resume)
    : name_(path.filename().string()),
      row_shape_(row_shape),
      half_(half),
      file_(path, rows, std::move(row_shape), half ? io::NpyPartFile::Dtype::kFloat16 : io::NpyPartFile::Dtype::kFloat32,
            resume) {}

uint32_t DatasetArray::write_rows(size_t first, std::span<const float> values) {
  const std::vector<uint8_t> bytes = file_.write_rows(first, values);
  const uint32_t crc = crc32_of(bytes);
  count(crc, bytes.size());
  return crc;
}

void DatasetArray::write_bytes(size_t first, std::span<const uint8_t> bytes) {
  file_.write_bytes(first, bytes);
  count(crc32_of(bytes), bytes.size());
}

void DatasetArray::count(uint32_t crc, size_t bytes) {
  data_crc_ = crc32_join(data_crc_, crc, bytes);
  data_bytes_ += bytes;
}

DatasetMeta::File DatasetArray::finish(size_t rows) {
  const std::string& h = file_.header_bytes();
  const uint32_t head = crc32_of({reinterpret_cast<const uint8_t*>(h.data()), h.size()});
  std::vector<size_t> shape{rows};
  shape.insert(shape.end(), row_shape_.begin(), row_shape_.end());
  file_.finish();
  return {name_, dtype(), shape, crc32_join(head, data_crc_, data_bytes_)};
}

ChunkStore::ChunkStore(const fs::path& out, const std::string& run_key, size_t rows, const std::vector<Array>& arrays,
                       bool resume)
    : out_(out), chunks_(out / "chunks"), run_file_(out / "run.txt"), rows_(rows) {
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec) fail(ErrorKind::kIo, "cannot create " + out.string() + ": " + ec.message());
  check_output_folder(out, resume);
  if (fs::exists(run_file_)) {
    std::ifstream in(run_file_);
    const std::string have((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (have != run_key) {
      fail(ErrorKind::kUsage, out.string() + ": the unfinished run there has other settings or inputs:\n" + have +
                                  "this run:\n" + run_key);
    }
  } else {
    resume = false;  // nothing to resume: a fresh run
    fs::remove_all(chunks_, ec);
    write_text(run_file_, run_key);
  }
  fs::create_directories(chunks_, ec);
  bool all_reopened = true;
  for (const Array& a : arrays) {
    arrays_.push_back(std::make_unique<DatasetArray>(out / a.name, rows, a.row_shape, a.half, resume));
    all_reopened &= arrays_.back()->reopened();
  }
  if (resume && !all_reopened) {  // a .part is gone or changed: no record can be trusted
    fs::remove_all(chunks_, ec);
    fs::create_directories(chunks_, ec);
  }
}

ChunkStore::~ChunkStore() {
  if (writer_.valid()) writer_.wait();
}

fs::path ChunkStore::record_path(size_t c) const {
  char name[32];
  std::snprintf(name, sizeof(name), "chunk_%06zu.txt", c);
  return chunks_ / name;
}

std::optional<ChunkRecord> ChunkStore::finished(size_t c, size_t first, size_t global_first, size_t count) {
  const fs::path record = record_path(c);
  if (!fs::exists(record)) return std::nullopt;
  wait();  // the arrays' running CRCs stay in chunk order
  std::ifstream in(record);
  std::string line, head;
  std::getline(in, head);
  std::map<std::string, uint32_t> crcs;
  ChunkRecord r;
  bool ok = head == record_head(global_first, count);
  bool ended = false;
  while (ok && !ended && std::getline(in, line)) {
    try {  // a damaged record (a number that does not parse) means: redo the chunk
      if (line.rfind("crc ", 0) == 0) {
        const size_t sp = line.rfind(' ');
        crcs[line.substr(4, sp - 4)] = uint32_t(std::stoul(line.substr(sp + 1), nullptr, 16));
      } else if (line.rfind("row ", 0) == 0) {
        r.rows.push_back(line.substr(4));
      } else if (line.rfind("table ", 0) == 0) {
        r.table = embed::Table1::parse(line.substr(6));
      } else if (line.rfind("fail ", 0) == 0) {
        const size_t sp = line.find(' ', 5);
        r.failures.emplace_back(std::stoul(line.substr(5, sp - 5)), line.substr(sp + 1));
      } else if (line == "end") {
        ended = true;
      } else {
        ok = false;
      }
    } catch (const std::exception&) {
      ok = false;
    }
  }
  ok &= ended && r.rows.size() == count && crcs.size() == arrays_.size();
  std::vector<uint32_t> chunk_crc(arrays_.size());
  for (size_t a = 0; ok && a < arrays_.size(); ++a) {
    chunk_crc[a] = crc32_of(arrays_[a]->read_rows(first, count));
    ok = crcs.count(arrays_[a]->name()) && crcs[arrays_[a]->name()] == chunk_crc[a];
  }
  if (!ok) {
    ++redone_;
    std::error_code ec;
    fs::remove(record, ec);
    return std::nullopt;
  }
  for (size_t a = 0; a < arrays_.size(); ++a) arrays_[a]->count(chunk_crc[a], count * arrays_[a]->row_bytes());
  return r;
}

void ChunkStore::write(size_t c, size_t first, size_t global_first, size_t count, std::vector<std::vector<float>> values,
                       const ChunkRecord& record) {
  std::string tail = "table " + record.table.serialize() + "\n";
  for (const auto& [p, why] : record.failures) tail += "fail " + std::to_string(p) + ' ' + one_line(why) + "\n";
  for (const std::string& row : record.rows) tail += "row " + row + "\n";
  tail += "end\n";
  wait();
  writer_ = std::async(std::launch::async, [this, values = std::move(values), tail = std::move(tail),
                                            path = record_path(c), first, head = record_head(global_first, count)]() {
    std::string rec = head + "\n";
    for (size_t a = 0; a < arrays_.size(); ++a) {
      rec += "crc " + arrays_[a]->name() + ' ' + hex(arrays_[a]->write_rows(first, values[a])) + "\n";
    }
    for (const auto& a : arrays_) a->sync();
    write_text(path, rec + tail);
  });
}

void ChunkStore::wait() {
  if (writer_.valid()) writer_.get();
}

std::vector<DatasetMeta::File> ChunkStore::finish() {
  wait();
  std::vector<DatasetMeta::File> files;
  for (const auto& a : arrays_) files.push_back(a->finish(rows_));
  return files;
}

void ChunkStore::close() {
  std::error_code ec;
  fs::remove_all(chunks_, ec);
  fs::remove(run_file_, ec);
}

}  // namespace kdsm::dataset
