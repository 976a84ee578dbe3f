#pragma once
// A dataset directory made by `kdsm generate` (dataset/generate.h), read for training and
// evaluation: the split, the network inputs, one method's images and the coverage mask,
// rows read on demand (nothing loaded whole), and the world the data was made in (the KDSM
// and the rest cloth) for inference.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "io/npy.h"
#include "kdsm/kdsm.h"

namespace kdsm::net {

class TrainingData {
 public:
  // target: hybrid, method1, method2 or uvn (images_<target>.npy). Throws kdsm::Error
  // (stage "data", kInput/kIo) naming the file: a missing file (with the --methods that
  // would make it), shapes that disagree, a split row out of range.
  TrainingData(const std::filesystem::path& dir, const std::string& target);

  const std::filesystem::path& dir() const { return dir_; }
  const std::string& target() const { return target_; }
  size_t rows() const { return rows_; }
  uint32_t resolution() const { return resolution_; }
  size_t input_size() const { return 90; }
  size_t image_size() const { return 6 * size_t(resolution_) * resolution_; }
  // Rows of each part of the split (split.json).
  const std::vector<size_t>& train() const { return train_; }
  const std::vector<size_t>& val() const { return val_; }
  const std::vector<size_t>& test() const { return test_; }
  const std::vector<size_t>& part(const std::string& name) const;  // "train", "val", "test"
  // 2×R×R: 1 where the front / back image is covered.
  const std::vector<float>& mask() const { return mask_; }

  // The inputs (rows.size() × 90) and images (rows.size() × 6×R×R) of some rows.
  void read(std::span<const size_t> rows, std::vector<float>* inputs, std::vector<float>* images) const;

 private:
  std::filesystem::path dir_;
  std::string target_;
  size_t rows_ = 0;
  uint32_t resolution_ = 0;
  std::vector<size_t> train_, val_, test_;
  std::vector<float> mask_;
  std::unique_ptr<io::NpyRowReader> inputs_, images_;
};

// The world a dataset was made in: DIR/model.kdsm and DIR/cloth.ply (written by generate;
// a dataset of the built-in sample made before cloth.ply existed gets the sample shirt).
// DIR/mask.npy, where it exists, is the images' coverage the networks were trained on.
struct DatasetWorld {
  build::Kdsm kdsm;
  std::vector<float> rest_cloth;    // #V×3 u^{m_o}
  std::vector<uint32_t> triangles;  // #F×3
  std::vector<uint8_t> mask;        // 2×R×R from mask.npy; empty: the folder has none
  uint32_t mask_resolution = 0;     // its R
  std::string mask_file;            // its path, for messages
};
DatasetWorld load_world(const std::filesystem::path& dir);

}  // namespace kdsm::net
