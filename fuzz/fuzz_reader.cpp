// libFuzzer target for one reader of outside data (issue 9), chosen at compile time by
// KDSM_FUZZ_READER (fuzz/CMakeLists.txt builds one binary per reader), or at run time by
// replay_main.cpp. The readers take
// paths, so each input is written to a file in a private folder under /dev/shm (or
// TMPDIR) and read back; the extension is the reader's. A reader may refuse an input only
// by throwing kdsm::Error: any other exception, a crash or a sanitizer report is a finding.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include "base/error.h"
#include "body/bvh_import.h"
#include "body/gltf_import.h"
#include "dataset/generate.h"
#include "io/mesh_io.h"
#include "io/npy.h"
#include "kdsm/kdsm.h"
#include "net/model_file.h"

// The reader under test: fixed at compile time for a libFuzzer target, set from the
// command line by replay_main.cpp otherwise.
#ifdef KDSM_FUZZ_READER
const char* fuzz_reader_name() { return KDSM_FUZZ_READER; }
#else
const char* g_fuzz_reader = "";
const char* fuzz_reader_name() { return g_fuzz_reader; }
#endif

namespace {

namespace fs = std::filesystem;

const fs::path& scratch() {
  static const fs::path dir = [] {
    const fs::path base = fs::exists("/dev/shm") ? fs::path("/dev/shm") : fs::temp_directory_path();
    const fs::path d = base / ("kdsm_fuzz_" + std::to_string(::getpid()));
    fs::create_directories(d);
    return d;
  }();
  return dir;
}

fs::path put(const char* name, const uint8_t* data, size_t size) {
  const fs::path p = scratch() / name;
  std::ofstream(p, std::ios::binary | std::ios::trunc)
      .write(reinterpret_cast<const char*>(data), std::streamsize(size));
  return p;
}

void read_one(const uint8_t* data, size_t size) {
  const std::string reader = fuzz_reader_name();
  if (reader == "gltf") {
    // The glTF magic picks the binary container, anything else is read as JSON.
    const bool binary = size >= 4 && std::memcmp(data, "glTF", 4) == 0;
    kdsm::body::load_gltf(put(binary ? "in.glb" : "in.gltf", data, size));
  } else if (reader == "bvh") {
    kdsm::body::load_bvh(put("in.bvh", data, size));
  } else if (reader == "obj") {
    kdsm::io::read_mesh(put("in.obj", data, size));
  } else if (reader == "ply") {
    kdsm::io::read_mesh(put("in.ply", data, size));
  } else if (reader == "npy") {
    const fs::path p = put("in.npy", data, size);
    kdsm::io::read_npy_f32(p);
    kdsm::io::NpyRowReader rows(p);
    if (rows.rows() > 0) rows.read_rows(0, 1);
  } else if (reader == "kdsm") {
    kdsm::build::read_kdsm(put("in.kdsm", data, size).string());
  } else if (reader == "model") {
    kdsm::net::read_model(put("in.safetensors", data, size));
  } else if (reader == "manifest") {
    fs::create_directories(scratch() / "dataset");
    put("dataset/dataset.txt", data, size);
    kdsm::dataset::dataset_poses(scratch() / "dataset");
  } else {
    std::fprintf(stderr, "unknown reader '%s' (gltf, bvh, obj, ply, npy, kdsm, model, manifest)\n", reader.c_str());
    std::abort();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    read_one(data, size);
  } catch (const kdsm::Error&) {
    // A refusal with a message: the expected answer to a bad file.
  }
  return 0;
}
