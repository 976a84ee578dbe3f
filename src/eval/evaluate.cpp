#include "eval/evaluate.h"

#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "base/error.h"
#include "dataset/pose_sampler.h"
#include "dataset/stage_table.h"
#include "eval/volume.h"
#include "io/atomic_file.h"
#include "io/bitmap_font.h"
#include "io/json_write.h"
#include "io/mesh_render.h"
#include "io/npy.h"
#include "io/plot.h"
#include "io/png.h"
#include "net/infer.h"
#include "net/model_file.h"

namespace kdsm::eval {
namespace {

namespace fs = std::filesystem;

[[noreturn]] void fail(ErrorKind kind, const std::string& what) { throw Error("eval", kind, what); }

// The poses of a dataset's rows (rotations.npy), exactly as generate wrote them.
std::vector<body::Pose> dataset_poses(const fs::path& dir, const body::Skeleton& skeleton) {
  std::vector<std::string> errors;
  std::vector<body::Pose> poses = dataset::read_pose_rotations(dir / "rotations.npy", skeleton, errors);
  for (const std::string& e : errors) {
    if (!e.empty()) fail(ErrorKind::kInput, (dir / "rotations.npy").string() + ": " + e);
  }
  return poses;
}

std::unique_ptr<io::NpyRowReader> open_gt(const fs::path& dir, size_t rows, size_t nv) {
  const fs::path path = dir / "gt.npy";
  if (!fs::exists(path)) {
    fail(ErrorKind::kInput, path.string() + " is missing: evaluation needs the dataset's ground truth (generate drapes it)");
  }
  auto gt = std::make_unique<io::NpyRowReader>(path);
  if (gt->shape() != std::vector<size_t>{rows, nv, 3}) {
    fail(ErrorKind::kInput, path.string() + ": not " + std::to_string(rows) + "×" + std::to_string(nv) + "×3");
  }
  return gt;
}

std::pair<double, double> mean_std(const std::vector<double>& v) {
  if (v.empty()) return {0, 0};
  double m = 0, s = 0;
  for (double x : v) m += x;
  m /= double(v.size());
  for (double x : v) s += (x - m) * (x - m);
  return {m, std::sqrt(s / double(v.size()))};
}

std::vector<float> vertex_errors_cm(std::span<const float> a, std::span<const float> b) {
  std::vector<float> e(a.size() / 3);
  for (size_t i = 0; i < e.size(); ++i) {
    e[i] = float(100.0 * std::hypot(a[3 * i] - b[3 * i], a[3 * i + 1] - b[3 * i + 1], a[3 * i + 2] - b[3 * i + 2]));
  }
  return e;
}

// Mean over vertices and inner frames of ‖x_{t+1} − 2x_t + x_{t−1}‖ (cm).
double jitter_cm(const std::vector<std::vector<float>>& frames) {
  double sum = 0;
  size_t n = 0;
  for (size_t t = 1; t + 1 < frames.size(); ++t) {
    for (size_t i = 0; i < frames[t].size(); i += 3) {
      double s = 0;
      for (size_t a = 0; a < 3; ++a) {
        const double d = double(frames[t + 1][i + a]) - 2.0 * frames[t][i + a] + frames[t - 1][i + a];
        s += d * d;
      }
      sum += 100.0 * std::sqrt(s);
      ++n;
    }
  }
  return n ? sum / double(n) : 0.0;
}

// Ground truth and each model's prediction side by side (panels 0.9 m apart), front above
// back, coloured by per-vertex error; names under the panels.
void write_render(const fs::path& path, const std::vector<std::vector<float>>& meshes,
                  const std::vector<std::string>& names, std::span<const uint32_t> triangles,
                  const std::vector<float>& gt, float range_cm) {
  std::vector<std::vector<float>> colours(meshes.size());
  for (size_t k = 1; k < meshes.size(); ++k) colours[k] = io::colour_map(vertex_errors_cm(meshes[k], gt), 0.0f, range_cm);
  io::RenderSettings s;
  s.height = 300;
  // The back view looks along +Z, so its panels are shifted the other way to keep the order.
  auto scene = [&](float sign, std::vector<std::vector<float>>& shifted) {
    shifted.assign(meshes.begin(), meshes.end());
    std::vector<io::RenderMesh> render;
    for (size_t k = 0; k < meshes.size(); ++k) {
      for (size_t i = 0; i < shifted[k].size(); i += 3) shifted[k][i] += sign * 0.9f * float(k);
      io::RenderMesh m{shifted[k], triangles, {190, 190, 190}, {}};
      if (k > 0) m.vertex_colours = colours[k];
      render.push_back(m);
    }
    return render;
  };
  std::vector<std::vector<float>> front_meshes, back_meshes;
  const std::vector<io::RenderMesh> front = scene(1.0f, front_meshes), back = scene(-1.0f, back_meshes);
  uint32_t w[2] = {0, 0}, h[2] = {0, 0};
  const std::vector<uint8_t> views[2] = {io::render_meshes(front, io::View::kFront, s, &w[0], &h[0]),
                                         io::render_meshes(back, io::View::kBack, s, &w[1], &h[1])};
  const std::vector<io::RenderMesh>& render = front;
  const uint32_t label = 20, legend = 24, height = h[0] + h[1] + label + legend;
  const uint32_t width = std::max({w[0], w[1], 360u});
  std::vector<uint8_t> rgb(size_t(width) * height * 3, 255);
  for (int v = 0; v < 2; ++v) {
    for (uint32_t y = 0; y < h[v]; ++y) {
      std::copy_n(&views[v][size_t(y) * w[v] * 3], size_t(w[v]) * 3, &rgb[(size_t(v ? h[0] : 0) + y) * width * 3]);
    }
  }
  const io::RenderFrame frame = io::render_frame(render, io::View::kFront, s);
  for (size_t k = 0; k < names.size(); ++k) {
    std::array<float, 3> c{0.9f * float(k), 0, 0};
    const int x = int(frame.to_pixel(c)[0]) - io::text_width(names[k], 2) / 2;
    io::draw_text(rgb, width, height, x, int(h[0] + h[1] + 3), names[k], {0, 0, 0}, 2);
  }
  // The colour scale.
  const int y0 = int(height - legend + 4), x0 = 10, bar = 200;
  for (int i = 0; i < bar; ++i) {
    const float t = range_cm * float(i) / float(bar - 1);
    const std::vector<float> col = io::colour_map(std::span(&t, 1), 0.0f, range_cm);
    for (int y = y0; y < y0 + 8; ++y) {
      for (int a = 0; a < 3; ++a) rgb[(size_t(y) * width + size_t(x0 + i)) * 3 + size_t(a)] = uint8_t(255 * col[size_t(a)]);
    }
  }
  char text[64];
  std::snprintf(text, sizeof text, "error 0 .. %.1f cm", double(range_cm));
  io::draw_text(rgb, width, height, x0 + bar + 8, y0, text, {0, 0, 0}, 1);
  io::write_png(path, width, height, rgb);
}

}  // namespace

std::string EvalReport::markdown() const {
  std::ostringstream o;
  char line[256];
  o << "Table 2 — mean vertex error over " << examples << " " << split << " examples (cm)\n\n";
  o << "| network | target | mean ± std (cm) |\n|---|---|---|\n";
  for (const ModelResult& m : models) {
    std::snprintf(line, sizeof line, "| %s | %s | %.3f ± %.3f |\n", m.name.c_str(), m.target.c_str(), m.mean_cm, m.std_cm);
    o << line;
  }
  std::snprintf(line, sizeof line, "\nTable 3 — enclosed volume error, neck, waist and sleeves capped (cm³; ground truth %.0f cm³ on average)\n\n",
                gt_volume_cm3);
  o << line << "| network | mean ± std (cm³) |\n|---|---|\n";
  for (const ModelResult& m : models) {
    std::snprintf(line, sizeof line, "| %s | %.1f ± %.1f |\n", m.name.c_str(), m.volume_mean, m.volume_std);
    o << line;
  }
  if (gt_jitter_cm >= 0) {
    std::snprintf(line, sizeof line, "\nJitter over the motion, mean ‖x(t+1) − 2x(t) + x(t−1)‖ (cm; ground truth %.4f)\n\n",
                  gt_jitter_cm);
    o << line << "| network | jitter (cm) | × ground truth |\n|---|---|---|\n";
    for (const ModelResult& m : models) {
      std::snprintf(line, sizeof line, "| %s | %.4f | %.2f |\n", m.name.c_str(), m.jitter_cm,
                    gt_jitter_cm > 0 ? m.jitter_cm / gt_jitter_cm : 0.0);
      o << line;
    }
  }
  return o.str();
}

std::string EvalReport::json() const {
  nlohmann::json j;
  j["split"] = split;
  j["examples"] = examples;
  j["gt_volume_cm3"] = gt_volume_cm3;
  j["gt_jitter_cm"] = gt_jitter_cm;
  for (const ModelResult& m : models) {
    j["models"].push_back({{"name", m.name}, {"target", m.target}, {"path", m.path}, {"mean_cm", m.mean_cm},
                           {"std_cm", m.std_cm}, {"volume_mean_cm3", m.volume_mean}, {"volume_std_cm3", m.volume_std},
                           {"jitter_cm", m.jitter_cm}, {"seconds", m.seconds}, {"error_cm", m.error_cm},
                           {"volume_error_cm3", m.volume_cm3},
                           {"stages", nlohmann::json::parse(dataset::stage_table_json(m.stages, m.poses, m.batches))}});
  }
  return io::json_text(j, 1) + "\n";
}

EvalReport run_eval(const EvalConfig& config, const fs::path& data, const std::vector<fs::path>& models,
                    const fs::path& out, kernels::Kernels& kernels, const std::function<void(const std::string&)>& say) {
  if (models.empty()) fail(ErrorKind::kUsage, "no model to evaluate");
  const net::DatasetWorld world = net::load_world(data);
  const size_t nv = world.rest_cloth.size() / 3;
  const std::vector<body::Pose> poses = dataset_poses(data, world.kdsm.body.skeleton);
  const std::unique_ptr<io::NpyRowReader> gt = open_gt(data, poses.size(), nv);
  const CappedVolume volume(world.triangles);

  // The rows: the split part of any model's target (the split does not depend on it).
  std::vector<size_t> rows;
  {
    const net::Network first = net::read_model(models.front());
    const auto t = first.info.find("target");
    rows = net::TrainingData(data, t == first.info.end() ? "hybrid" : t->second).part(config.split);
  }
  if (config.max_examples && rows.size() > config.max_examples) rows.resize(config.max_examples);
  if (rows.empty()) fail(ErrorKind::kInput, data.string() + ": the " + config.split + " split is empty");
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec) fail(ErrorKind::kIo, "cannot create " + out.string() + ": " + ec.message());

  EvalReport report;
  report.split = config.split;
  report.examples = rows.size();
  std::vector<double> gt_volume(rows.size());
  std::vector<size_t> render_at;
  for (size_t k = 0; k < config.renders && k < rows.size(); ++k) render_at.push_back(k * rows.size() / std::min(config.renders, rows.size()));
  std::vector<std::vector<std::vector<float>>> renders(render_at.size());  // [example][gt, models…]
  for (size_t k = 0; k < render_at.size(); ++k) renders[k].push_back(gt->read_rows(rows[render_at[k]], 1));
  for (size_t r = 0; r < rows.size(); ++r) gt_volume[r] = volume(gt->read_rows(rows[r], 1)) * 1e6;
  report.gt_volume_cm3 = mean_std(gt_volume).first;

  // The motion dataset, if any.
  std::vector<body::Pose> motion;
  std::unique_ptr<io::NpyRowReader> motion_gt;
  if (!config.motion_data.empty()) {
    const net::DatasetWorld w2 = net::load_world(config.motion_data);
    if (w2.rest_cloth.size() != world.rest_cloth.size() || w2.kdsm.tets.num_tets() != world.kdsm.tets.num_tets()) {
      fail(ErrorKind::kInput, config.motion_data.string() + ": not the same KDSM and cloth as " + data.string());
    }
    motion = dataset_poses(config.motion_data, world.kdsm.body.skeleton);
    motion_gt = open_gt(config.motion_data, motion.size(), nv);
    std::vector<std::vector<float>> frames;
    for (size_t t = 0; t < motion.size(); ++t) frames.push_back(motion_gt->read_rows(t, 1));
    report.gt_jitter_cm = jitter_cm(frames);
  }

  std::vector<std::string> names{"ground truth"};
  for (const fs::path& path : models) {
    const auto t0 = std::chrono::steady_clock::now();
    const net::Network network = net::read_model(path);
    net::ClothPredictor predictor(network, world, kernels);
    ModelResult m;
    m.path = path.string();
    m.target = predictor.target();
    m.name = m.target == "uvn" ? "baseline (uvn)" : m.target;
    for (const ModelResult& other : report.models) {
      if (other.name == m.name) m.name += " (" + path.stem().string() + ")";
    }
    names.push_back(m.name);
    for (size_t first = 0; first < rows.size(); first += 64) {
      const size_t n = std::min<size_t>(64, rows.size() - first);
      std::vector<body::Pose> batch;
      for (size_t i = 0; i < n; ++i) batch.push_back(poses[rows[first + i]]);
      const std::vector<std::vector<float>> pred = predictor.predict(batch);
      for (size_t i = 0; i < n; ++i) {
        const std::vector<float> g = gt->read_rows(rows[first + i], 1);
        const std::vector<float> e = vertex_errors_cm(pred[i], g);
        double s = 0;
        for (float x : e) s += x;
        m.error_cm.push_back(s / double(nv));
        m.volume_cm3.push_back(std::abs(volume(pred[i]) * 1e6 - gt_volume[first + i]));
        for (size_t k = 0; k < render_at.size(); ++k) {
          if (render_at[k] == first + i) renders[k].push_back(pred[i]);
        }
      }
    }
    std::tie(m.mean_cm, m.std_cm) = mean_std(m.error_cm);
    std::tie(m.volume_mean, m.volume_std) = mean_std(m.volume_cm3);
    if (!motion.empty()) m.jitter_cm = jitter_cm(predictor.predict(motion));
    m.poses = rows.size() + motion.size();
    m.batches = (rows.size() + 63) / 64 + (motion.size() + 63) / 64;
    m.stages = predictor.stages();
    m.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    // Figure 8: the histogram of per-example errors.
    const double hi = std::max(1e-3, *std::max_element(m.error_cm.begin(), m.error_cm.end()));
    std::vector<double> counts(30, 0.0);
    for (double x : m.error_cm) counts[std::min<size_t>(29, size_t(x / hi * 30))] += 1;
    io::PlotOptions o;
    o.title = "mean vertex error per example: " + m.name;
    o.x_label = "cm";
    o.y_label = "examples";
    std::string file = m.name;
    for (char& c : file) c = std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
    io::write_histogram(out / ("histogram_" + file + ".png"), counts, 0.0, hi, o);
    char line[200];
    std::snprintf(line, sizeof line, "%s: %.3f ± %.3f cm, volume error %.1f ± %.1f cm³ (%.1f s)", m.name.c_str(),
                  m.mean_cm, m.std_cm, m.volume_mean, m.volume_std, m.seconds);
    say(line);
    say("stages of " + m.name + " (" + std::to_string(m.poses) + " poses; eval.json \"stages\"):\n" +
        dataset::stage_table_text(m.stages, m.poses, m.batches) + dataset::cpu_stages_note(m.stages));
    report.models.push_back(std::move(m));
  }
  // Figure 9.
  for (size_t k = 0; k < render_at.size(); ++k) {
    char name[48];
    std::snprintf(name, sizeof name, "render_%02zu_row%zu.png", k, rows[render_at[k]]);
    write_render(out / name, renders[k], names, world.triangles, renders[k][0], config.render_range_cm);
  }
  io::write_atomically(out / "eval.md", [&](std::ostream& o) { o << report.markdown(); });
  io::write_atomically(out / "eval.json", [&](std::ostream& o) { o << report.json(); });
  return report;
}

}  // namespace kdsm::eval
