// One pose's rows (pose_rows.h).
#include "dataset/pose_rows.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <sstream>

#include "base/error.h"
#include "cloth/pixel_image.h"
#include "dataset/pose_sampler.h"

namespace kdsm::dataset {
namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

// stats.csv's columns, less the ground truth's (GenerateJob::gt_columns) and the last, error.
// coverage: the share of the cloth's vertices with a candidate tet (1 − candidates_0 / V).
const char* const kCsvColumns =
    "pose,ok,inverted_tets,candidates_0,candidates_1,candidates_many,coverage,parents_0,parents_1,"
    "parents_many,largest_list,hybrid_single,hybrid_chosen,hybrid_validated,hybrid_morphed,"
    "hybrid_rounds,evaluated,error_method1_cm,error_method2_cm,error_hybrid_cm,ms_method1,"
    "ms_method2,ms_hybrid,ms_table,ms_images";

// The ground-truth fields of a row, each followed by its comma: the loader's values, or as
// many empty fields as the columns when it gave none.
std::string gt_fields(const std::string& gt_columns, const std::string& values) {
  if (gt_columns.empty()) return "";
  if (!values.empty()) return values + ",";
  return std::string(size_t(std::count(gt_columns.begin(), gt_columns.end(), ',')) + 1, ',');
}

// Table 1's vertex errors on about settings.table_poses poses, spread evenly.
bool evaluated(size_t pose, size_t total, size_t table_poses) {
  if (table_poses == 0) return true;
  return pose % std::max<size_t>(1, total / table_poses) == 0;
}

void check_gt(std::span<const float> g, const std::string& gt_error, size_t nv) {
  if (!gt_error.empty()) throw Error("gt", ErrorKind::kInput, gt_error);
  if (g.size() != 3 * nv) {
    throw Error("gt", ErrorKind::kInput,
                "ground truth has " + std::to_string(g.size() / 3) + " vertices, the cloth " + std::to_string(nv));
  }
  for (size_t i = 0; i < g.size(); ++i) {
    if (!std::isfinite(g[i])) {
      throw Error("gt", ErrorKind::kInput, "ground truth vertex " + std::to_string(i / 3) + " is not finite");
    }
  }
}

// The d of method gm from the three methods' results.
std::vector<float> method_d(GenMethod gm, const embed::PoseMethods& m) {
  switch (gm) {
    case GenMethod::kMethod1: {
      std::vector<float> d = m.method1.d;  // undefined vertices (no candidate) take Method 2's value
      for (size_t i = 0; i < d.size(); ++i) d[i] = std::isnan(d[i]) ? m.method2.d[i] : d[i];
      return d;
    }
    case GenMethod::kMethod2: return m.method2.d;
    case GenMethod::kHybrid: return m.hybrid.d;
    case GenMethod::kUvn: return m.method2.offsets;
  }
  return {};
}

double coverage(const embed::PoseStats& s) {
  const size_t n = s.candidates[0] + s.candidates[1] + s.candidates[2];
  return n ? 1.0 - double(s.candidates[0]) / double(n) : 1.0;
}

std::string stats_line(size_t p, bool eval, const embed::PoseMethods& m, const double (&ms)[5]) {
  const embed::PoseStats& s = m.method1.stats;
  std::ostringstream r;
  r.precision(6);
  r << p << ",1," << s.inverted_tets << ',' << s.candidates[0] << ',' << s.candidates[1] << ',' << s.candidates[2]
    << ',' << coverage(s) << ',' << s.parents[0] << ',' << s.parents[1] << ',' << s.parents[2] << ',' << s.largest_list << ','
    << m.hybrid.single << ',' << m.hybrid.chosen << ',' << m.hybrid.validated << ',' << m.hybrid.morphed << ','
    << m.hybrid.rounds << ',' << (eval ? 1 : 0) << ',';
  for (const embed::MethodStats* ms_ : {&m.table.method1, &m.table.method2, &m.table.hybrid}) {
    if (eval) r << 1e2 * ms_->mean_error();
    r << ',';
  }
  for (double x : ms) r << x << ',';
  return r.str();
}

}  // namespace

std::vector<ChunkStore::Array> dataset_arrays(const GenerateJob& job, const GenerateSettings& settings) {
  const size_t nv = job.rest_cloth.size() / 3, nj = job.kdsm->body.skeleton.size(), r = settings.image_size;
  std::vector<ChunkStore::Array> arrays{{"inputs.npy", {90}, false}, {"rotations.npy", {nj, 4}, false}};
  for (GenMethod m : settings.methods) arrays.push_back({std::string("d_") + method_name(m) + ".npy", {nv, 3}, false});
  for (GenMethod m : settings.methods) {
    arrays.push_back({std::string("images_") + method_name(m) + ".npy", {6, r, r}, settings.float16});
  }
  if (job.gt_generated) arrays.push_back({"gt.npy", {nv, 3}, false});
  return arrays;
}

std::string stats_header(const GenerateJob& job) {
  return std::string(kCsvColumns) + (job.gt_columns.empty() ? "" : "," + job.gt_columns) + ",error\n";
}

PoseMethodsRow run_pose_methods(embed::MethodsRunner& runner, const RowInputs& in, size_t p,
                                std::span<const float> gt, const std::string& gt_error) {
  PoseMethodsRow r;
  try {
    check_gt(gt, gt_error, in.job.rest_cloth.size() / 3);
    r.evaluated = evaluated(p, in.job.poses.size(), in.settings.table_poses);
    r.methods = runner.run(in.job.poses[p], gt, p, r.evaluated);
  } catch (const Error& e) {
    if (e.kind() == ErrorKind::kDevice) throw;
    r = PoseMethodsRow{};
    r.error = e.what();
  } catch (const std::exception& e) {
    r = PoseMethodsRow{};
    r.error = e.what();
  }
  return r;
}

PoseRow finish_row(const RowInputs& in, size_t p, PoseMethodsRow&& methods, const std::string& gt_csv) {
  const GenerateJob& job = in.job;
  const GenerateSettings& settings = in.settings;
  PoseRow o;
  o.error = std::move(methods.error);
  if (o.error.empty()) {
    try {
      const embed::PoseMethods& m = methods.methods;
      o.table = m.table;
      o.ms[0] = m.ms_method1;
      o.ms[1] = m.ms_method2;
      o.ms[2] = m.ms_hybrid;
      o.ms[3] = m.ms_table;
      const auto t_img = Clock::now();
      for (GenMethod gm : settings.methods) {
        std::vector<float> d = method_d(gm, m);
        cloth::PixelImage image = cloth::encode_pixels(in.map, job.rest_cloth, job.triangles, d);
        if (!in.previews.empty() && p - job.begin < settings.previews) {
          char png[64];
          std::snprintf(png, sizeof(png), "pose_%06zu_%s.png", p, method_name(gm));
          cloth::write_pixel_preview(in.previews / png, image);
        }
        o.d.push_back(std::move(d));
        o.images.push_back(std::move(image.data));
      }
      o.ms[4] = ms_since(t_img);
      o.csv = stats_line(p, methods.evaluated, m, o.ms) + gt_fields(job.gt_columns, gt_csv);
    } catch (const std::exception& e) {
      o = PoseRow{};
      o.error = e.what();
    }
  }
  if (!o.error.empty()) {
    // pose, ok = 0, and every other column of kCsvColumns empty.
    const std::string empty(size_t(std::count(kCsvColumns, kCsvColumns + std::strlen(kCsvColumns), ',')) - 1, ',');
    o.csv = std::to_string(p) + ",0," + empty + gt_fields(job.gt_columns, gt_csv) + one_line(o.error);
  }
  return o;
}

PoseRow compute_row(embed::MethodsRunner& runner, const RowInputs& in, size_t p, std::span<const float> gt,
                    const std::string& gt_error, const std::string& gt_csv) {
  return finish_row(in, p, run_pose_methods(runner, in, p, gt, gt_error), gt_csv);
}

std::vector<std::vector<float>> chunk_values(const RowInputs& in, size_t global_first, std::vector<PoseRow>& rows,
                                             const std::vector<std::vector<float>>& gt) {
  const GenerateJob& job = in.job;
  const size_t nv = job.rest_cloth.size() / 3, methods = in.settings.methods.size();
  const size_t image_values = size_t(6) * in.settings.image_size * in.settings.image_size;
  const size_t first_d = 2, first_image = 2 + methods, gt_array = first_image + methods;
  std::vector<std::vector<float>> values(gt_array + (job.gt_generated ? 1 : 0));
  const size_t n = rows.size();  // each array at its full size up front: no regrowth, no copies
  values[0].reserve(90 * n);
  values[1].reserve(4 * job.kdsm->body.skeleton.size() * n);
  for (size_t mi = 0; mi < methods; ++mi) {
    values[first_d + mi].reserve(3 * nv * n);
    values[first_image + mi].reserve(image_values * n);
  }
  if (job.gt_generated) values[gt_array].reserve(3 * nv * n);
  for (size_t k = 0; k < rows.size(); ++k) {
    const size_t p = global_first + k;
    PoseRow& o = rows[k];
    const std::array<float, 90> input = network_input(job.kdsm->body.skeleton, job.poses[p]);
    values[0].insert(values[0].end(), input.begin(), input.end());
    for (const Eigen::Quaterniond& q : job.poses[p].local_rotations) {
      for (double x : {q.w(), q.x(), q.y(), q.z()}) values[1].push_back(float(x));
    }
    for (size_t mi = 0; mi < methods; ++mi) {
      std::vector<float>& dv = values[first_d + mi];
      std::vector<float>& iv = values[first_image + mi];
      if (o.error.empty()) {
        dv.insert(dv.end(), o.d[mi].begin(), o.d[mi].end());
        iv.insert(iv.end(), o.images[mi].begin(), o.images[mi].end());
        std::vector<float>().swap(o.d[mi]);  // one copy of the chunk in memory at a time
        std::vector<float>().swap(o.images[mi]);
      } else {
        dv.insert(dv.end(), 3 * nv, NAN);
        iv.insert(iv.end(), image_values, NAN);
      }
    }
    if (job.gt_generated) {
      std::vector<float>& gv = values[gt_array];
      if (gt[k].size() == 3 * nv) gv.insert(gv.end(), gt[k].begin(), gt[k].end());
      else gv.insert(gv.end(), 3 * nv, NAN);
    }
  }
  return values;
}

}  // namespace kdsm::dataset
