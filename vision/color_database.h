#pragma once

/// @file
/// The colour database (D3.5: "a database for all the possible colours"): many learned
/// colours in one versioned YAML file, written atomically, loaded by name at run time.
///
/// File format (version 1):
/// @code
///   format: cubreach-color-database
///   version: 1
///   colors:
///     - name: ball
///       hue_bins: 30
///       saturation_bins: 32
///       value_min: 41
///       value_max: 255
///       pixels: 1234
///       source: "ball.png, mask ball-mask.png"
///       histogram:        # hue_bins rows of saturation_bins values, largest = 1
///         - [0, 0, 0.0123, ...]
/// @endcode
/// Histogram values are written with enough digits to read back the same float, so a loaded
/// colour segments exactly like the one that was learned.

#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "vision/color_model.h"

namespace cubreach::vision {

/// An unknown colour name; the message lists the known ones.
class UnknownColorError : public std::runtime_error {
 public:
  UnknownColorError(const std::string& name, const std::string& source,
                    const std::vector<std::string>& known);
};

/// A set of named colours. Copyable.
class ColorDatabase {
 public:
  static constexpr int kVersion = 1;
  static constexpr std::string_view kFormat = "cubreach-color-database";

  ColorDatabase() = default;

  /// Loads a database file. Throws config::ConfigError ("FILE:LINE:COLUMN: KEY: MESSAGE")
  /// when the file is missing, unreadable, not YAML, of another version, or any colour in it
  /// is malformed.
  static ColorDatabase Load(const std::filesystem::path& path);
  /// As Load, from text; `source` names it in errors.
  static ColorDatabase Parse(std::string_view text, const std::string& source);

  /// Writes the database atomically (a reader sees the old or the new file, never half).
  void Save(const std::filesystem::path& path) const;
  /// The file's text.
  std::string ToText() const;

  /// Adds `model`, replacing a colour of the same name; returns true when one was replaced.
  /// Throws std::invalid_argument when the model is malformed.
  bool Put(ColorModel model);
  /// Removes a colour; returns false when there was none of that name.
  bool Remove(std::string_view name);

  /// The colour named `name`, or nullptr.
  const ColorModel* Find(std::string_view name) const;
  /// The colour named `name`; throws UnknownColorError listing the known names.
  const ColorModel& Get(std::string_view name) const;

  std::vector<std::string> Names() const;
  const std::vector<ColorModel>& colors() const { return colors_; }
  bool empty() const { return colors_.empty(); }
  /// Where the database was loaded from ("" when built in memory).
  const std::string& source() const { return source_; }

 private:
  std::vector<ColorModel> colors_;
  std::string source_;
};

}  // namespace cubreach::vision
