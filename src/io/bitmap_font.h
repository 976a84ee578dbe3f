#pragma once
// A compact built-in 5×7 bitmap font (the HD44780 LCD character shapes) for labels drawn
// into RGB images, e.g. the legend of a pixel-image preview: no font file, no dependency.
//
// Glyphs: digits, lowercase a–z, space and . - + : = / ( ) , % |. Any other character
// (uppercase included) draws a box; a UTF-8 multi-byte character draws one box.
#include <array>
#include <cstdint>
#include <string_view>
#include <vector>

namespace kdsm::io {

inline constexpr int kGlyphWidth = 5;    // pixels, at scale 1
inline constexpr int kGlyphHeight = 7;   // pixels, at scale 1
inline constexpr int kGlyphAdvance = 6;  // pixels from one character to the next, at scale 1

// Whether `c` has a glyph of its own (else it draws as a box).
bool has_glyph(char c);

// Width in pixels of `text` drawn at `scale` (no trailing gap); 0 for "".
int text_width(std::string_view text, int scale);

// Draws `text` into rgb (height × width × 3 bytes, rows top to bottom) with its top-left
// corner at pixel (x, y), each font pixel a scale × scale square of `colour`. Pixels
// outside the image are clipped; the background is left as it is.
void draw_text(std::vector<uint8_t>& rgb, uint32_t width, uint32_t height, int x, int y,
               std::string_view text, std::array<uint8_t, 3> colour, int scale);

}  // namespace kdsm::io
