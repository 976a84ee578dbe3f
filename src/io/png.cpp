// write_png (png.h) through libpng's simplified API: the image is encoded in memory, then
// written atomically.
#include "io/png.h"

#include <png.h>

#include <vector>

#include "base/error.h"
#include "io/atomic_file.h"

namespace kdsm::io {

void write_png(const std::filesystem::path& path, uint32_t width, uint32_t height,
               std::span<const uint8_t> rgb) {
  if (rgb.size() != size_t(width) * height * 3) {
    throw Error("io", ErrorKind::kInternal, path.string() + ": PNG data size does not match");
  }
  png_image image{};
  image.version = PNG_IMAGE_VERSION;
  image.width = width;
  image.height = height;
  image.format = PNG_FORMAT_RGB;
  auto failed = [&](const char* step) {
    const std::string why = image.message;
    png_image_free(&image);
    return Error("io", ErrorKind::kInternal, path.string() + ": libpng " + step + ": " + why);
  };
  png_alloc_size_t size = 0;  // first the size, then the bytes
  if (!png_image_write_to_memory(&image, nullptr, &size, 0, rgb.data(), 0, nullptr)) throw failed("sizing");
  std::vector<char> png(size);
  if (!png_image_write_to_memory(&image, png.data(), &size, 0, rgb.data(), 0, nullptr)) throw failed("encoding");
  write_atomically(path, [&](std::ostream& out) { out.write(png.data(), std::streamsize(size)); });
}

}  // namespace kdsm::io
