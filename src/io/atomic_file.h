#pragma once
// Writes a file so that it is either complete or absent: the bytes go to "<path>.part",
// which is renamed over `path` only after a successful close. An interrupted or failed
// write never leaves a file that looks complete.
#include <filesystem>
#include <functional>
#include <ostream>

namespace kdsm::io {

// Calls write(stream) on a binary stream for "<path>.part", then renames. Throws
// kdsm::Error (stage "io", kIo) naming the file on any failure; the .part file is removed.
void write_atomically(const std::filesystem::path& path,
                      const std::function<void(std::ostream&)>& write);

}  // namespace kdsm::io
