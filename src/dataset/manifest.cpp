// dataset.txt and manifest.json (manifest.h).
#include "dataset/manifest.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "base/error.h"
#include "io/atomic_file.h"
#include "io/json_write.h"

#ifndef KDSM_VERSION
#define KDSM_VERSION "unknown"
#endif

namespace kdsm::dataset {
namespace fs = std::filesystem;

std::string hex(uint32_t v) {
  char b[16];
  std::snprintf(b, sizeof(b), "%08x", v);
  return b;
}

std::string one_line(std::string s) {
  for (char& c : s) {
    if (c == '\n' || c == '\r' || c == ',') c = ';';
  }
  return s;
}


namespace {

[[noreturn]] void fail(ErrorKind kind, const std::string& what) { throw Error("generate", kind, what); }

std::string shape_text(const std::vector<size_t>& s, const char* sep) {
  std::string o;
  for (size_t i = 0; i < s.size(); ++i) o += (i ? sep : "") + std::to_string(s[i]);
  return o;
}

}  // namespace

size_t rejected_poses(const std::vector<std::pair<size_t, std::string>>& failures) {
  size_t n = 0;
  for (const auto& f : failures) n += f.second.find(kRejectedPrefix) != std::string::npos ? 1 : 0;
  return n;
}

void coverage_from_csv(const std::string& csv, DatasetMeta& m) {
  m.uncovered.clear();
  m.coverage_poses = 0;
  std::istringstream in(csv);
  std::string line;
  auto fields = [](const std::string& l) {
    std::vector<std::string> f(1);
    for (char c : l) {
      if (c == ',') f.emplace_back();
      else f.back().push_back(c);
    }
    return f;
  };
  if (!std::getline(in, line)) return;
  const std::vector<std::string> names = fields(line);
  auto column = [&](const char* name) {
    const auto it = std::find(names.begin(), names.end(), name);
    return it == names.end() ? names.size() : size_t(it - names.begin());
  };
  const size_t pose = column("pose"), ok = column("ok"), c0 = column("candidates_0");
  if (pose == names.size() || ok == names.size() || c0 == names.size()) return;
  while (std::getline(in, line)) {
    const std::vector<std::string> f = fields(line);
    if (f.size() <= std::max({pose, ok, c0}) || f[ok] != "1") continue;
    size_t p = 0, n = 0;
    const auto parse = [](const std::string& t, size_t& v) {
      const char* e = t.data() + t.size();
      return !t.empty() && std::from_chars(t.data(), e, v).ptr == e;
    };
    if (!parse(f[pose], p) || !parse(f[c0], n)) continue;  // not one of ours: not counted
    ++m.coverage_poses;
    if (n > 0) m.uncovered.emplace_back(p, n);
  }
}

void write_dataset_meta(const fs::path& out, const DatasetMeta& m) {
  std::ostringstream t;
  t << "kdsm-dataset 1\nsettings " << m.settings_key << "\ninputs " << m.inputs_key << "\nrange " << m.begin
    << ' ' << m.end << ' ' << m.total << "\nshard " << m.shard_index << ' ' << m.shard_count << "\nseed "
    << m.seed << "\nvertices " << m.vertices << "\nbackend " << m.backend << "\n";
  for (const DatasetMeta::File& f : m.files) {
    t << "file " << f.name << ' ' << f.dtype << ' ' << hex(f.crc) << ' ' << shape_text(f.shape, " ") << "\n";
  }
  t << "table " << m.table.serialize() << "\n";
  for (const auto& [p, why] : m.failures) t << "fail " << p << ' ' << one_line(why) << "\n";
  // The inputs' JSON keeps its commas (a record line, not a CSV field); only line breaks go.
  std::string inputs = m.inputs_json;
  for (char& c : inputs) c = (c == '\n' || c == '\r') ? ' ' : c;
  t << "inputs_json " << inputs << "\n";
  io::write_atomically(out / "dataset.txt", [&](std::ostream& o) { o << t.str(); });

  io::Json j = {{"kdsm_version", KDSM_VERSION},
                {"format", 1},
                {"poses", {{"begin", m.begin}, {"end", m.end}, {"total", m.total}}},
                {"shard", {{"index", m.shard_index}, {"count", m.shard_count}}},
                {"cloth_vertices", m.vertices},
                {"backend", m.backend},
                {"settings", m.settings_key},
                {"inputs_key", m.inputs_key},
                {"inputs", io::json_object_of(m.inputs_json)}};
  io::Json files = io::Json::object();
  for (const DatasetMeta::File& f : m.files) files[f.name] = {{"dtype", f.dtype}, {"shape", f.shape}, {"crc32", hex(f.crc)}};
  j["files"] = files;
  j["timings"] = io::json_object_of(m.timings_json);
  if (!m.stages_json.empty()) j["stages"] = io::json_object_of(m.stages_json);
  io::Json failures = io::Json::array();
  for (const auto& [pose, why] : m.failures) failures.push_back({{"pose", pose}, {"reason", why}});
  j["failures"] = failures;
  size_t uncovered = 0;
  io::Json uncovered_poses = io::Json::array();
  for (const auto& [pose, n] : m.uncovered) {
    uncovered += n;
    uncovered_poses.push_back({{"pose", pose}, {"vertices", n}});
  }
  const double vertex_poses = double(m.coverage_poses) * double(m.vertices);
  j["coverage"] = {{"poses", m.coverage_poses},
                   {"poses_with_uncovered", m.uncovered.size()},
                   {"uncovered_vertex_poses", uncovered},
                   {"covered_fraction", io::json_round(vertex_poses > 0 ? 1.0 - double(uncovered) / vertex_poses : 1.0, 9)},
                   {"uncovered", uncovered_poses}};
  j["rejected"] = rejected_poses(m.failures);
  j["table1"] = io::json_object_of(m.table.json());
  io::write_atomically(out / "manifest.json", [&](std::ostream& o) { o << io::json_text(j, 2) << "\n"; });
}

DatasetMeta read_dataset_meta(const fs::path& dir) {
  const fs::path path = dir / "dataset.txt";
  std::ifstream in(path);
  if (!in) fail(ErrorKind::kInput, path.string() + ": missing (not a finished kdsm dataset)");
  auto bad = [&](const std::string& why) { fail(ErrorKind::kInput, path.string() + ": " + why); };
  DatasetMeta m;
  std::string line;
  if (!std::getline(in, line) || line != "kdsm-dataset 1") bad("not a kdsm dataset record");
  while (std::getline(in, line)) {
    const size_t sp = line.find(' ');
    const std::string key = line.substr(0, sp), rest = sp == std::string::npos ? "" : line.substr(sp + 1);
    std::istringstream r(rest);
    try {  // a number that does not parse (std::stoul and Table1::parse throw) is a bad line
      if (key == "settings") m.settings_key = rest;
      else if (key == "inputs") m.inputs_key = rest;
      else if (key == "range") r >> m.begin >> m.end >> m.total;
      else if (key == "shard") r >> m.shard_index >> m.shard_count;
      else if (key == "seed") r >> m.seed;
      else if (key == "vertices") r >> m.vertices;
      else if (key == "backend") m.backend = rest;
      else if (key == "table") m.table = embed::Table1::parse(rest);
      else if (key == "inputs_json") m.inputs_json = rest;
      else if (key == "fail") {
        size_t p = 0;
        r >> p;
        std::string why;
        std::getline(r >> std::ws, why);
        m.failures.emplace_back(p, why);
      } else if (key == "file") {
        DatasetMeta::File f;
        std::string crc;
        r >> f.name >> f.dtype >> crc;
        f.crc = uint32_t(std::stoul(crc, nullptr, 16));
        size_t d;
        while (r >> d) f.shape.push_back(d);
        if (f.shape.empty()) bad("malformed line: " + line.substr(0, 60));
        m.files.push_back(f);
        continue;
      }
      if (!r && key != "settings" && key != "inputs" && key != "backend" && key != "table" && key != "inputs_json") {
        bad("malformed line: " + line.substr(0, 60));
      }
    } catch (const Error&) {
      throw;
    } catch (const std::exception&) {
      bad("malformed line: " + line.substr(0, 60));
    }
  }
  if (m.end <= m.begin || m.end > m.total) bad("bad pose range");
  // The inputs are an object's text. Records before 2026-12-25 held its body alone (the
  // braces are added); those before 2026-12-24 wrote it with its commas made ';', which a
  // merge then copied into an invalid manifest: such a record takes the inputs from the
  // dataset's own manifest.json (written from the original), failing that the text is kept
  // as a string, so that a manifest written from it stays JSON.
  if (!(m.inputs_json.starts_with('{') && nlohmann::json::accept(m.inputs_json))) {
    if (nlohmann::json::accept("{" + m.inputs_json + "}")) {
      m.inputs_json = "{" + m.inputs_json + "}";
    } else {
      std::string from_manifest;
      try {
        std::ifstream mj(dir / "manifest.json");
        const io::Json j = io::Json::parse(mj);
        if (j.contains("inputs") && j["inputs"].is_object()) from_manifest = io::json_text(j["inputs"]);
      } catch (const std::exception&) {
      }
      m.inputs_json = !from_manifest.empty() ? from_manifest : io::json_text(io::Json{{"record", m.inputs_json}});
    }
  }
  return m;
}

size_t dataset_poses(const fs::path& dir) {
  const DatasetMeta m = read_dataset_meta(dir);
  return m.end - m.begin;
}

}  // namespace kdsm::dataset
