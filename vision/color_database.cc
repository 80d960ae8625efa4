#include "vision/color_database.h"

#include <algorithm>
#include <cmath>
#include <set>

#include <fmt/format.h>

#include "core/atomic_file.h"
#include "core/bounded_file.h"
#include "core/config_schema.h"

namespace cubreach::vision {

namespace {

// The file's layout, loaded strictly through config::Schema (unknown keys, duplicates, wrong
// types and ranges are errors located at file:line:column and key).
struct ColorEntryFile {
  std::string name;
  int hue_bins{0};
  int saturation_bins{0};
  int value_min{0};
  int value_max{255};
  std::int64_t pixels{0};
  std::string source;
  std::vector<std::vector<double>> histogram;
};

struct DatabaseFile {
  std::string format;
  int version{0};
  std::vector<ColorEntryFile> colors;
};

}  // namespace
}  // namespace cubreach::vision

namespace cubreach::config {

template <>
struct Schema<vision::ColorEntryFile> {
  static void Describe(Fields<vision::ColorEntryFile>* f) {
    using E = vision::ColorEntryFile;
    f->Add("name", &E::name, "Colour name", Required{}, NonEmpty{});
    f->Add("hue_bins", &E::hue_bins, "Histogram bins over H in [0, 180)", Required{},
           Range(1, 180));
    f->Add("saturation_bins", &E::saturation_bins, "Histogram bins over S in [0, 256)",
           Required{}, Range(1, 256));
    f->Add("value_min", &E::value_min, "Lowest accepted V", Range(0, 255));
    f->Add("value_max", &E::value_max, "Highest accepted V", Range(0, 255));
    f->Add("pixels", &E::pixels, "Pixels the colour was learned from",
           Range<std::int64_t>(0, std::int64_t{1} << 40));
    f->Add("source", &E::source, "Where the colour was learned");
    f->Add("histogram", &E::histogram,
           "hue_bins rows of saturation_bins values in [0, 1], largest 1", Required{});
    f->Validate([](const E& e) -> std::optional<Problem> {
      if (e.value_min > e.value_max) {
        return Problem{"value_max", fmt::format("value_max {} is below value_min {}",
                                                e.value_max, e.value_min)};
      }
      if (e.histogram.size() != static_cast<std::size_t>(e.hue_bins)) {
        return Problem{"histogram", fmt::format("{} rows; expected hue_bins = {}",
                                                e.histogram.size(), e.hue_bins)};
      }
      double peak = 0.0;
      for (std::size_t i = 0; i < e.histogram.size(); ++i) {
        const auto& row = e.histogram[i];
        if (row.size() != static_cast<std::size_t>(e.saturation_bins)) {
          return Problem{"histogram", fmt::format("row {} has {} values; expected "
                                                  "saturation_bins = {}",
                                                  i, row.size(), e.saturation_bins)};
        }
        for (std::size_t j = 0; j < row.size(); ++j) {
          if (!(row[j] >= 0.0 && row[j] <= 1.0)) {
            return Problem{"histogram",
                           fmt::format("row {} value {} is {}; expected [0, 1]", i, j, row[j])};
          }
          peak = std::max(peak, row[j]);
        }
      }
      if (!(peak > 0.0)) return Problem{"histogram", "every value is 0"};
      return std::nullopt;
    });
  }
};

template <>
struct Schema<vision::DatabaseFile> {
  static void Describe(Fields<vision::DatabaseFile>* f) {
    using D = vision::DatabaseFile;
    f->Add("format", &D::format, "Always cubreach-color-database", Required{});
    f->Add("version", &D::version, "File format version", Required{});
    f->Add("colors", &D::colors, "The colours");
    f->Validate([](const D& d) -> std::optional<Problem> {
      if (d.format != vision::ColorDatabase::kFormat) {
        return Problem{"format", fmt::format("expected '{}', got '{}'",
                                             vision::ColorDatabase::kFormat, d.format)};
      }
      for (std::size_t i = 0; i < d.colors.size(); ++i) {
        for (std::size_t j = 0; j < i; ++j) {
          if (d.colors[i].name == d.colors[j].name) {
            return Problem{"colors", fmt::format("colour '{}' appears twice (entries {} and {})",
                                                 d.colors[i].name, j, i)};
          }
        }
      }
      return std::nullopt;
    });
  }
};

}  // namespace cubreach::config

namespace cubreach::vision {

UnknownColorError::UnknownColorError(const std::string& name, const std::string& source,
                                     const std::vector<std::string>& known)
    : std::runtime_error(fmt::format(
          "unknown colour '{}'{}; known colours: {}", name,
          source.empty() ? std::string() : fmt::format(" in {}", source),
          known.empty() ? std::string("none (learn one with `cubreach vision learn-color`)")
                        : fmt::format("{}", fmt::join(known, ", ")))) {}

ColorDatabase ColorDatabase::Parse(std::string_view text, const std::string& source) {
  const YAML::Node root = config::ParseYaml(text, source);
  config::Context ctx(source);
  // The version first, so that a file of another version is reported as such rather than
  // by whatever key it has that this version lacks.
  if (root.IsMap()) {
    const YAML::Node version = root["version"];
    if (version.IsDefined() && version.IsScalar()) {
      const auto v = config::internal::ParseInteger(version.Scalar());
      if (v && *v != kVersion) {
        ctx.Push("version");
        ctx.Fail(version, fmt::format("unsupported colour database version {}; this build "
                                      "reads version {}",
                                      *v, kVersion));
      }
    }
  }
  DatabaseFile file;
  config::Codec<DatabaseFile>::Load(root, &file, &ctx);
  if (file.version != kVersion) {
    ctx.Push("version");
    ctx.Fail(root["version"],
             fmt::format("unsupported colour database version {}; this build reads version {}",
                         file.version, kVersion));
  }
  ColorDatabase db;
  db.source_ = source;
  for (std::size_t i = 0; i < file.colors.size(); ++i) {
    ColorEntryFile& e = file.colors[i];
    ColorModel m;
    m.name = std::move(e.name);
    m.hue_bins = e.hue_bins;
    m.saturation_bins = e.saturation_bins;
    m.value_min = e.value_min;
    m.value_max = e.value_max;
    m.pixels = e.pixels;
    m.source = std::move(e.source);
    m.histogram.reserve(static_cast<std::size_t>(m.hue_bins * m.saturation_bins));
    for (const auto& row : e.histogram) {
      for (double v : row) m.histogram.push_back(static_cast<float>(v));
    }
    if (auto problem = CheckColorModel(m)) {
      ctx.Push("colors");
      ctx.Push(fmt::format("[{}]", i));
      ctx.Fail(root["colors"][i], *problem);
    }
    db.colors_.push_back(std::move(m));
  }
  return db;
}

ColorDatabase ColorDatabase::Load(const std::filesystem::path& path) {
  std::string text;
  try {
    // A directory, FIFO or device is refused by what it is, a huge file by its size.
    text = files::ReadRegularFile(path, config::kMaxYamlFileBytes);
  } catch (const files::FileError& e) {
    throw config::ConfigError(path.string(), 0, 0, "", "colour database: " + e.reason());
  }
  return Parse(text, path.string());
}

std::string ColorDatabase::ToText() const {
  std::string out;
  out += "# cubreach colour database: H–S histograms (OpenCV 8-bit HSV, H in [0, 180)) with the\n"
         "# value range each colour is accepted in. Written by `cubreach vision learn-color`.\n";
  out += fmt::format("format: {}\nversion: {}\n", kFormat, kVersion);
  if (colors_.empty()) {
    out += "colors: []\n";
    return out;
  }
  out += "colors:\n";
  for (const ColorModel& m : colors_) {
    YAML::Emitter quoted;
    quoted << YAML::DoubleQuoted << m.source;
    out += fmt::format("  - name: {}\n", m.name);
    out += fmt::format("    hue_bins: {}\n    saturation_bins: {}\n", m.hue_bins,
                       m.saturation_bins);
    out += fmt::format("    value_min: {}\n    value_max: {}\n", m.value_min, m.value_max);
    out += fmt::format("    pixels: {}\n    source: {}\n", m.pixels, quoted.c_str());
    out += "    histogram:\n";
    for (int h = 0; h < m.hue_bins; ++h) {
      out += "      - [";
      for (int s = 0; s < m.saturation_bins; ++s) {
        // fmt prints the shortest text that reads back as the same float.
        if (s > 0) out += ", ";
        out += fmt::format("{}", m.at(h, s));
      }
      out += "]\n";
    }
  }
  return out;
}

void ColorDatabase::Save(const std::filesystem::path& path) const {
  files::WriteFileAtomically(path, ToText());
}

bool ColorDatabase::Put(ColorModel model) {
  if (auto problem = CheckColorModel(model)) throw std::invalid_argument(*problem);
  for (ColorModel& m : colors_) {
    if (m.name == model.name) {
      m = std::move(model);
      return true;
    }
  }
  colors_.push_back(std::move(model));
  return false;
}

bool ColorDatabase::Remove(std::string_view name) {
  const auto it = std::find_if(colors_.begin(), colors_.end(),
                               [&](const ColorModel& m) { return m.name == name; });
  if (it == colors_.end()) return false;
  colors_.erase(it);
  return true;
}

const ColorModel* ColorDatabase::Find(std::string_view name) const {
  for (const ColorModel& m : colors_) {
    if (m.name == name) return &m;
  }
  return nullptr;
}

const ColorModel& ColorDatabase::Get(std::string_view name) const {
  if (const ColorModel* m = Find(name)) return *m;
  throw UnknownColorError(std::string(name), source_, Names());
}

std::vector<std::string> ColorDatabase::Names() const {
  std::vector<std::string> names;
  names.reserve(colors_.size());
  for (const ColorModel& m : colors_) names.push_back(m.name);
  return names;
}

}  // namespace cubreach::vision
