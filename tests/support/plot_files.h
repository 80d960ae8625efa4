#pragma once

/// @file
/// Reading files back in tests: a whole file as text, and a check that a gnuplot output pair
/// (BASE.png, BASE.svg) is really a plot.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace cubreach::test_support {

/// The whole file (empty when it cannot be read).
inline std::string ReadText(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// BASE.png has PNG's signature and some size, BASE.svg is an SVG document.
inline void ExpectPlot(const std::filesystem::path& base) {
  const std::string png = ReadText(base.string() + ".png");
  EXPECT_GT(png.size(), 1000u) << base;
  EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8)) << base;
  const std::string svg = ReadText(base.string() + ".svg");
  EXPECT_NE(svg.find("<svg"), std::string::npos) << base;
  EXPECT_NE(svg.find("</svg>"), std::string::npos) << base;
}

}  // namespace cubreach::test_support
