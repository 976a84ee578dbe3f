// dataset.txt and manifest.json (manifest.h).
#include "dataset/manifest.h"

#include <nlohmann/json.hpp>

#include <cstdio>
#include <fstream>
#include <sstream>

#include "error.h"
#include "io/atomic_file.h"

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

std::string json_string(const std::string& s) {
  // nlohmann_json escapes every control character; bytes that are not UTF-8 (a path on a
  // filesystem that allows them) become U+FFFD rather than an invalid manifest.
  return nlohmann::json(s).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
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
  t << "inputs_json " << one_line(m.inputs_json) << "\n";
  io::write_atomically(out / "dataset.txt", [&](std::ostream& o) { o << t.str(); });

  std::ostringstream j;
  j << "{\n  \"kdsm_version\": " << json_string(KDSM_VERSION) << ",\n  \"format\": 1,\n"
    << "  \"poses\": {\"begin\": " << m.begin << ", \"end\": " << m.end << ", \"total\": " << m.total
    << "},\n  \"shard\": {\"index\": " << m.shard_index << ", \"count\": " << m.shard_count << "},\n"
    << "  \"cloth_vertices\": " << m.vertices << ",\n  \"backend\": " << json_string(m.backend) << ",\n"
    << "  \"settings\": " << json_string(m.settings_key) << ",\n  \"inputs_key\": " << json_string(m.inputs_key)
    << ",\n  \"inputs\": {" << m.inputs_json << "},\n  \"files\": {\n";
  for (size_t i = 0; i < m.files.size(); ++i) {
    const DatasetMeta::File& f = m.files[i];
    j << "    " << json_string(f.name) << ": {\"dtype\": \"" << f.dtype << "\", \"shape\": ["
      << shape_text(f.shape, ", ") << "], \"crc32\": \"" << hex(f.crc) << "\"}" << (i + 1 < m.files.size() ? "," : "")
      << "\n";
  }
  j << "  },\n  \"timings\": {" << m.timings_json << "},\n";
  if (!m.stages_json.empty()) j << "  \"stages\": " << m.stages_json << ",\n";
  j << "  \"failures\": [";
  for (size_t i = 0; i < m.failures.size(); ++i) {
    j << (i ? ", " : "") << "{\"pose\": " << m.failures[i].first << ", \"reason\": " << json_string(m.failures[i].second)
      << "}";
  }
  j << "],\n  \"rejected\": " << rejected_poses(m.failures) << ",\n  \"table1\": " << m.table.json() << "}\n";
  io::write_atomically(out / "manifest.json", [&](std::ostream& o) { o << j.str(); });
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
  return m;
}

size_t dataset_poses(const fs::path& dir) {
  const DatasetMeta m = read_dataset_meta(dir);
  return m.end - m.begin;
}

}  // namespace kdsm::dataset
