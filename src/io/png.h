#pragma once
// 8-bit RGB PNG files (libpng), written atomically.
#include <cstdint>
#include <filesystem>
#include <span>

namespace kdsm::io {

// rgb: height × width × 3 bytes, rows top to bottom.
void write_png(const std::filesystem::path& path, uint32_t width, uint32_t height,
               std::span<const uint8_t> rgb);

}  // namespace kdsm::io
