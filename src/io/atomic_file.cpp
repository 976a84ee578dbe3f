#include "io/atomic_file.h"

#include <cerrno>
#include <cstring>
#include <fstream>

#include "base/error.h"

namespace kdsm::io {

void write_atomically(const std::filesystem::path& path,
                      const std::function<void(std::ostream&)>& write) {
  std::filesystem::path part = path;
  part += ".part";
  auto fail = [&](const std::string& why) {
    std::error_code ignored;
    std::filesystem::remove(part, ignored);
    throw Error("io", ErrorKind::kIo, "cannot write " + path.string() + ": " + why);
  };
  {
    std::ofstream out(part, std::ios::binary | std::ios::trunc);
    if (!out) fail(std::strerror(errno));
    try {
      write(out);
    } catch (...) {
      out.close();
      std::error_code ignored;
      std::filesystem::remove(part, ignored);
      throw;
    }
    out.flush();
    if (!out) fail("write failed (disk full?)");
  }
  std::error_code ec;
  std::filesystem::rename(part, path, ec);
  if (ec) fail(ec.message());
}

}  // namespace kdsm::io
