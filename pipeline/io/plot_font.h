// A tiny built-in 5x9 bitmap font (printable ASCII 32..126) for the PNG plots (plot.h).
// Each glyph is 5 columns wide; rows 0..6 are the cap height, rows 7..8 hold descenders.
#pragma once

namespace cotreg {

constexpr int kFontGlyphW = 5;
constexpr int kFontGlyphH = 9;
constexpr int kFontAdvance = 6;     // glyph width + 1 column of spacing
constexpr int kFontLineHeight = 10; // glyph height + 1 row of spacing

// True if font pixel (col, row) of character `c` is set. Characters outside 32..126 are drawn as
// '?'. col in [0, kFontGlyphW), row in [0, kFontGlyphH); outside → false.
bool font_pixel(char c, int col, int row);

}  // namespace cotreg
