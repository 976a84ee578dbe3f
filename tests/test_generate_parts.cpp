// The parts `kdsm generate` is made of (issue 19, item 5), each called alone:
//   compute_row   one pose's rows against the methods it ran, and a bad ground truth
//                 failing that pose alone;
//   chunk_values  the rows laid out as the arrays, NaN for a failed pose;
//   ChunkStore    chunks written, a resume that keeps the whole ones and redoes a damaged
//                 one, the finished arrays' CRC-32 equal to zlib's over the file.
#include <gtest/gtest.h>
#include <zlib.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>

#include <unistd.h>

#include "base/error.h"
#include "cloth/drape.h"
#include "cloth/pixel_image.h"
#include "dataset/chunk_store.h"
#include "dataset/pose_rows.h"
#include "dataset/pose_sampler.h"
#include "embed/methods.h"
#include "io/npy.h"
#include "kernels/kernels.h"
#include "sample/tshirt.h"
#include "tests/kdsm_fixture.h"

namespace kdsm {
namespace {
namespace fs = std::filesystem;

struct World {
  const build::Kdsm& k = test::mannequin_kdsm_model();
  const sample::Tshirt shirt = [&] {
    sample::TshirtConfig c;
    c.hem_ease = c.sleeve_ease = 0;  // the old drape's shirt (tests/test_drape.cpp)
    return sample::make_tshirt(c, k.body);
  }();
  dataset::GenerateJob job;
  std::vector<std::vector<float>> gt;
  World() {
    job.kdsm = &k;
    job.rest_cloth = shirt.vertices;
    job.triangles = shirt.triangles;
    dataset::PoseSampler sampler(k.body.skeleton, 21);
    for (int i = 0; i < 3; ++i) job.poses.push_back(sampler.next().pose);
    job.begin = 0;
    job.end = job.poses.size();
    const cloth::DrapeRig drape(k, shirt.vertices, shirt.triangles);
    gt.resize(job.poses.size());
    cloth::run_drape(drape, {}, job.poses, 0, [&](size_t i, cloth::DrapeResult&& r) { gt[i] = r.positions; });
  }
};

const World& world() {
  static const World w;
  return w;
}

dataset::GenerateSettings all_methods() {
  dataset::GenerateSettings s;
  s.methods = {dataset::GenMethod::kHybrid, dataset::GenMethod::kMethod1, dataset::GenMethod::kMethod2,
               dataset::GenMethod::kUvn};
  s.image_size = 32;
  s.table_poses = 0;
  s.previews = 0;
  return s;
}

std::vector<std::string> fields(const std::string& csv) {
  std::vector<std::string> out(1);
  for (char c : csv) {
    if (c == ',') out.emplace_back();
    else out.back() += c;
  }
  return out;
}

TEST(PoseRows, ARowHoldsWhatTheMethodsGave) {
  const World& w = world();
  const dataset::GenerateSettings settings = all_methods();
  const cloth::PixelMap map = cloth::make_pixel_map(w.job.rest_cloth, w.job.triangles, settings.image_size);
  const dataset::RowInputs in{w.job, settings, map, {}};
  kernels::Kernels a = kernels::make_kernels({kernels::Backend::kCpu}), b = kernels::make_kernels({kernels::Backend::kCpu});
  embed::MethodsRunner runner(*w.job.kdsm, w.job.rest_cloth, w.job.triangles, a, settings.seed, settings.hybrid);
  embed::MethodsRunner oracle(*w.job.kdsm, w.job.rest_cloth, w.job.triangles, b, settings.seed, settings.hybrid);
  const size_t p = 1;
  const dataset::PoseRow row = dataset::compute_row(runner, in, p, w.gt[p], "", "");
  const embed::PoseMethods m = oracle.run(w.job.poses[p], w.gt[p], p, true);
  ASSERT_TRUE(row.error.empty()) << row.error;
  ASSERT_EQ(row.d.size(), 4u);
  ASSERT_EQ(row.images.size(), 4u);
  EXPECT_EQ(row.d[0], m.hybrid.d);
  EXPECT_EQ(row.d[2], m.method2.d);
  EXPECT_EQ(row.d[3], m.method2.offsets);
  size_t undefined = 0;
  for (size_t i = 0; i < row.d[1].size(); ++i) {  // Method 1: Method 2's value where undefined
    const bool nan = std::isnan(m.method1.d[i]);
    undefined += nan;
    EXPECT_EQ(row.d[1][i], nan ? m.method2.d[i] : m.method1.d[i]) << i;
  }
  EXPECT_EQ(undefined, 3 * m.method1.stats.parents[0]);
  // Each image is its d rasterised.
  const cloth::PixelImage image = cloth::encode_pixels(map, w.job.rest_cloth, w.job.triangles, m.hybrid.d);
  EXPECT_EQ(row.images[0], image.data);
  // The stats line: the pose, ok, the Method 1 and hybrid counts, evaluated (table_poses 0).
  const std::vector<std::string> f = fields(row.csv);
  ASSERT_EQ(f.size(), 26u);  // stats_header's columns (no ground-truth ones), `error` empty
  EXPECT_EQ(f.size(), fields(dataset::stats_header(w.job)).size());
  EXPECT_EQ(f[25], "");
  EXPECT_EQ(f[0], "1");
  EXPECT_EQ(f[1], "1");
  EXPECT_EQ(f[2], std::to_string(m.method1.stats.inverted_tets));
  EXPECT_EQ(f[3], std::to_string(m.method1.stats.candidates[0]));
  // coverage: the share of the cloth's vertices with a candidate, to the row's 6 digits.
  const double nv = double(w.job.rest_cloth.size() / 3);
  EXPECT_NEAR(std::stod(f[6]), 1.0 - double(m.method1.stats.candidates[0]) / nv, 1e-6);
  EXPECT_EQ(f[7], std::to_string(m.method1.stats.parents[0]));
  EXPECT_EQ(f[14], std::to_string(m.hybrid.morphed));
  EXPECT_EQ(f[16], "1");
  EXPECT_EQ(row.table.poses, 1u);
  EXPECT_EQ(row.table.evaluated, 1u);
}

TEST(PoseRows, ABadGroundTruthFailsThatPoseAlone) {
  const World& w = world();
  const dataset::GenerateSettings settings = all_methods();
  const cloth::PixelMap map = cloth::make_pixel_map(w.job.rest_cloth, w.job.triangles, settings.image_size);
  const dataset::RowInputs in{w.job, settings, map, {}};
  kernels::Kernels k = kernels::make_kernels({kernels::Backend::kCpu});
  embed::MethodsRunner runner(*w.job.kdsm, w.job.rest_cloth, w.job.triangles, k, settings.seed, settings.hybrid);
  std::vector<float> nan_gt = w.gt[0];
  nan_gt[3 * 17 + 1] = NAN;
  const std::vector<float> short_gt(w.gt[0].begin(), w.gt[0].end() - 3);
  std::vector<dataset::PoseRow> rows;
  rows.push_back(dataset::compute_row(runner, in, 0, nan_gt, "", ""));
  rows.push_back(dataset::compute_row(runner, in, 1, w.gt[1], "", ""));
  rows.push_back(dataset::compute_row(runner, in, 2, short_gt, "", ""));
  const dataset::PoseRow missing = dataset::compute_row(runner, in, 2, {}, "no frame for pose 2", "");
  EXPECT_NE(rows[0].error.find("vertex 17 is not finite"), std::string::npos) << rows[0].error;
  EXPECT_TRUE(rows[1].error.empty()) << rows[1].error;
  EXPECT_NE(rows[2].error.find("vertices, the cloth"), std::string::npos) << rows[2].error;
  EXPECT_NE(missing.error.find("no frame for pose 2"), std::string::npos) << missing.error;
  const std::vector<const dataset::PoseRow*> failed{&rows[0], &rows[2], &missing};
  for (const dataset::PoseRow* r : failed) {
    EXPECT_TRUE(r->d.empty() && r->images.empty());
    EXPECT_EQ(fields(r->csv)[1], "0") << r->csv;
  }
  // chunk_values: the failed poses' rows are NaN, the good one's its d and image.
  const std::vector<float> d1 = rows[1].d[0], image1 = rows[1].images[0];
  const std::vector<std::vector<float>> values = dataset::chunk_values(in, 0, rows, w.gt);
  ASSERT_EQ(values.size(), dataset::dataset_arrays(w.job, settings).size());
  const size_t nv = w.job.rest_cloth.size() / 3, image = 6 * 32 * 32;
  ASSERT_EQ(values[2].size(), 3 * 3 * nv);  // d_hybrid
  ASSERT_EQ(values[6].size(), 3 * image);   // images_hybrid
  for (size_t i = 0; i < 3 * nv; ++i) {
    ASSERT_TRUE(std::isnan(values[2][i]) && std::isnan(values[2][6 * nv + i])) << i;
    ASSERT_EQ(values[2][3 * nv + i], d1[i]) << i;
  }
  EXPECT_TRUE(std::equal(image1.begin(), image1.end(), values[6].begin() + std::ptrdiff_t(image)));
  EXPECT_TRUE(std::isnan(values[6][0]) && std::isnan(values[6][2 * image]));
}

uint32_t file_crc(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return uint32_t(crc32(0, reinterpret_cast<const Bytef*>(bytes.data()), uInt(bytes.size())));
}

TEST(ChunkStore, ResumeKeepsWholeChunksAndRedoesADamagedOne) {
  const fs::path out = fs::temp_directory_path() / ("kdsm_chunk_store_" + std::to_string(::getpid()));
  fs::remove_all(out);
  const std::vector<dataset::ChunkStore::Array> arrays{{"a.npy", {3}, false}, {"b.npy", {2, 2}, true}};
  const std::string key = "settings x\ninputs y\nrange 0 6 6\n";
  auto values = [](size_t chunk) {
    std::vector<std::vector<float>> v(2);
    for (size_t i = 0; i < 6; ++i) v[0].push_back(float(100 * chunk + i));
    for (size_t i = 0; i < 8; ++i) v[1].push_back(float(chunk) + 0.25f * float(i));
    return v;
  };
  {
    dataset::ChunkStore store(out, key, 6, arrays, false);
    for (size_t c = 0; c < 3; ++c) {
      dataset::ChunkRecord r;
      r.rows = {"row" + std::to_string(2 * c), "row" + std::to_string(2 * c + 1)};
      r.table.poses = 2;
      if (c == 2) r.failures.emplace_back(5, "a reason, with a comma");
      store.write(c, 2 * c, 2 * c, 2, values(c), r);
    }
    store.wait();
  }  // killed here: no finish()
  EXPECT_THROW(dataset::ChunkStore(out, key, 6, arrays, false), Error);  // unfinished: needs resume
  EXPECT_THROW(dataset::ChunkStore(out, "settings other\n", 6, arrays, true), Error);
  {  // damage chunk 1's rows of a.npy: one byte of row 2
    std::fstream f(out / "a.npy.part", std::ios::in | std::ios::out | std::ios::binary);
    f.seekg(0, std::ios::end);
    const std::streamoff size = f.tellg();
    f.seekp(size - 4 * 4 * 3 + 1);  // row 2 of 6 rows of 3 floats
    f.put('\x7f');
  }
  // The run resumed, its chunks in order (the arrays' CRC-32s combine chunk by chunk).
  dataset::ChunkStore store(out, key, 6, arrays, true);
  const std::optional<dataset::ChunkRecord> r0 = store.finished(0, 0, 0, 2);
  ASSERT_TRUE(r0.has_value());
  EXPECT_EQ(r0->rows, (std::vector<std::string>{"row0", "row1"}));
  EXPECT_EQ(r0->table.poses, 2u);
  EXPECT_FALSE(store.finished(1, 2, 2, 2).has_value());  // damaged: redo
  EXPECT_EQ(store.redone_chunks(), 1u);
  EXPECT_FALSE(fs::exists(out / "chunks" / "chunk_000001.txt"));
  dataset::ChunkRecord redo;
  redo.rows = {"row2", "row3"};
  store.write(1, 2, 2, 2, values(1), redo);
  const std::optional<dataset::ChunkRecord> r2 = store.finished(2, 4, 4, 2);
  ASSERT_TRUE(r2.has_value());
  EXPECT_EQ(r2->rows, (std::vector<std::string>{"row4", "row5"}));
  ASSERT_EQ(r2->failures.size(), 1u);
  EXPECT_EQ(r2->failures[0].first, 5u);
  EXPECT_EQ(r2->failures[0].second, "a reason; with a comma");  // one CSV/record field
  EXPECT_FALSE(store.finished(2, 4, 0, 2).has_value());  // a record of other poses: redo
  const std::vector<dataset::DatasetMeta::File> files = store.finish();
  store.close();
  ASSERT_EQ(files.size(), 2u);
  EXPECT_EQ(files[0].shape, (std::vector<size_t>{6, 3}));
  EXPECT_EQ(files[1].shape, (std::vector<size_t>{6, 2, 2}));
  EXPECT_EQ(files[1].dtype, "float16");
  for (const auto& f : files) EXPECT_EQ(f.crc, file_crc(out / f.name)) << f.name;
  const std::vector<float> a = io::read_npy_f32(out / "a.npy").data;
  for (size_t c = 0; c < 3; ++c) {
    for (size_t i = 0; i < 6; ++i) EXPECT_EQ(a[6 * c + i], float(100 * c + i));
  }
  EXPECT_FALSE(fs::exists(out / "run.txt") || fs::exists(out / "chunks"));
  fs::remove_all(out);
}

}  // namespace
}  // namespace kdsm
