#include "net/training_data.h"

#include <nlohmann/json.hpp>

#include <fstream>

#include "base/error.h"
#include "io/json_number.h"
#include "io/mesh_io.h"
#include "sample/tshirt.h"

namespace kdsm::net {
namespace {

namespace fs = std::filesystem;

[[noreturn]] void fail(ErrorKind kind, const std::string& what) { throw Error("data", kind, what); }

std::string dims(const std::vector<size_t>& s) {
  std::string out;
  for (size_t d : s) out += (out.empty() ? "" : "×") + std::to_string(d);
  return out;
}

}  // namespace

TrainingData::TrainingData(const fs::path& dir, const std::string& target) : dir_(dir), target_(target) {
  if (target != "hybrid" && target != "method1" && target != "method2" && target != "uvn") {
    fail(ErrorKind::kUsage, "--target " + target + ": expected hybrid, method1, method2 or uvn");
  }
  if (!fs::is_directory(dir)) fail(ErrorKind::kIo, dir.string() + ": not a directory");
  if (!fs::exists(dir / "manifest.json")) {
    fail(ErrorKind::kInput, dir.string() + ": no manifest.json: not a finished dataset (run kdsm generate, or --resume it)");
  }
  const fs::path images = dir / ("images_" + target + ".npy");
  if (!fs::exists(images)) {
    fail(ErrorKind::kInput, images.string() + " is missing: the dataset was generated without --methods " + target);
  }
  inputs_ = std::make_unique<io::NpyRowReader>(dir / "inputs.npy");
  images_ = std::make_unique<io::NpyRowReader>(images);
  rows_ = inputs_->rows();
  const std::vector<size_t>& is = inputs_->shape();
  if (is.size() != 2 || is[1] != 90) fail(ErrorKind::kInput, (dir / "inputs.npy").string() + ": shape " + dims(is) + ", expected N×90");
  const std::vector<size_t>& s = images_->shape();
  if (s.size() != 4 || s[1] != 6 || s[2] != s[3] || s[0] != rows_) {
    fail(ErrorKind::kInput, images.string() + ": shape " + dims(s) + ", expected " + std::to_string(rows_) + "×6×R×R");
  }
  resolution_ = uint32_t(s[2]);
  const io::NpyArray mask = io::read_npy_f32(dir / "mask.npy");
  if (mask.shape != std::vector<size_t>{2, s[2], s[2]}) {
    fail(ErrorKind::kInput, (dir / "mask.npy").string() + ": shape " + dims(mask.shape) + ", expected 2×" +
                                std::to_string(s[2]) + "×" + std::to_string(s[2]));
  }
  mask_ = mask.data;
  std::ifstream in(dir / "split.json");
  if (!in) fail(ErrorKind::kIo, (dir / "split.json").string() + ": cannot open");
  try {
    const nlohmann::json j = nlohmann::json::parse(in);
    for (auto [name, part] : {std::pair{"train", &train_}, {"val", &val_}, {"test", &test_}}) {
      const std::optional<std::vector<uint64_t>> rows = io::json_unsigned_array(j.at(name), UINT64_MAX);
      if (!rows) fail(ErrorKind::kInput, (dir / "split.json").string() + ": \"" + name + "\" is not a list of row numbers");
      part->assign(rows->begin(), rows->end());
    }
  } catch (const nlohmann::json::exception& e) {
    fail(ErrorKind::kInput, (dir / "split.json").string() + ": " + e.what());
  }
  for (const std::vector<size_t>* part : {&train_, &val_, &test_}) {
    for (size_t r : *part) {
      if (r >= rows_) {
        fail(ErrorKind::kInput, (dir / "split.json").string() + ": row " + std::to_string(r) + " past the " +
                                    std::to_string(rows_) + " rows of inputs.npy");
      }
    }
  }
}

const std::vector<size_t>& TrainingData::part(const std::string& name) const {
  if (name == "train") return train_;
  if (name == "val") return val_;
  if (name == "test") return test_;
  fail(ErrorKind::kUsage, "--split " + name + ": expected train, val or test");
}

void TrainingData::read(std::span<const size_t> rows, std::vector<float>* inputs, std::vector<float>* images) const {
  if (inputs) inputs->resize(rows.size() * 90);
  if (images) images->resize(rows.size() * image_size());
  for (size_t k = 0; k < rows.size(); ++k) {
    if (inputs) {
      const std::vector<float> x = inputs_->read_rows(rows[k], 1);
      std::copy(x.begin(), x.end(), inputs->begin() + std::ptrdiff_t(k * 90));
    }
    if (images) {
      const std::vector<float> y = images_->read_rows(rows[k], 1);
      std::copy(y.begin(), y.end(), images->begin() + std::ptrdiff_t(k * image_size()));
    }
  }
}

DatasetWorld load_world(const fs::path& dir) {
  DatasetWorld w;
  const fs::path kdsm = dir / "model.kdsm";
  if (!fs::exists(kdsm)) fail(ErrorKind::kInput, kdsm.string() + " is missing: the dataset holds no KDSM");
  w.kdsm = build::read_kdsm(kdsm.string());
  if (fs::exists(dir / "cloth.ply")) {
    const io::TriMesh cloth = io::read_mesh(dir / "cloth.ply");
    w.rest_cloth = cloth.vertices;
    w.triangles = cloth.triangles;
  } else {
    const sample::Tshirt shirt = sample::make_tshirt_cached({}, w.kdsm.body, sample::shirt_cache_dir());
    w.rest_cloth = shirt.vertices;
    w.triangles = shirt.triangles;
  }
  if (fs::exists(dir / "mask.npy")) {
    w.mask_file = (dir / "mask.npy").string();
    const io::NpyArray m = io::read_npy_f32(dir / "mask.npy");
    if (m.shape.size() != 3 || m.shape[0] != 2 || m.shape[1] != m.shape[2] || m.shape[1] == 0 || m.shape[1] > 65536) {
      fail(ErrorKind::kInput, w.mask_file + ": shape " + dims(m.shape) + ", expected 2×R×R");
    }
    w.mask_resolution = uint32_t(m.shape[1]);
    w.mask.reserve(m.data.size());
    for (float v : m.data) {
      if (v != 0.0f && v != 1.0f) fail(ErrorKind::kInput, w.mask_file + ": a value " + std::to_string(v) + ", expected 0 or 1");
      w.mask.push_back(uint8_t(v));
    }
  }
  return w;
}

}  // namespace kdsm::net
