#pragma once

/// @file
/// Backends register themselves by name; a config selects one with `backend: NAME` and
/// gives it its own options, which the backend loads with its own schema.

#include <functional>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "core/config_schema.h"
#include "hal/robot.h"
#include "hal/stereo_camera.h"

namespace cubreach::hal {

/// A choice of backend in a config file:
/// @code
///   robot:
///     backend: sim
///     options: { scenario: config/scenarios/ball-on-table.yaml }
/// @endcode
struct BackendSelection {
  std::string backend{};
  config::Section options{};
  config::Section source{};  ///< the whole selection as loaded, to locate errors
};

/// Name → factory for one kind of product (robots, cameras).
template <typename Product>
class Registry {
 public:
  using Factory = std::function<std::unique_ptr<Product>(const config::Section& options)>;
  /// Loads `options` with the backend's schema and returns the effective options as YAML;
  /// throws config::ConfigError on a bad option.
  using Checker = std::function<std::string(const config::Section& options)>;

  struct Entry {
    std::string name;
    std::string description;
    Factory create;
    Checker check;
    /// Every option with its default and meaning (`cubreach config defaults --backend NAME`).
    std::function<std::string()> document;
  };

  /// Adds (or replaces) a backend.
  void Register(Entry entry) { entries_[entry.name] = std::move(entry); }
  bool Has(std::string_view name) const { return entries_.find(std::string(name)) != entries_.end(); }
  std::vector<std::string> names() const {
    std::vector<std::string> out;
    for (const auto& [name, entry] : entries_) out.push_back(name);
    return out;
  }
  /// The entry called `name`; throws config::ConfigError naming the known ones otherwise,
  /// located at `where` when given.
  const Entry& Get(std::string_view name, const config::Section* where = nullptr) const;
  /// Creates the selected backend. Throws config::ConfigError for an unknown name or bad
  /// options; the backend's own errors (no such device…) propagate.
  std::unique_ptr<Product> Create(const BackendSelection& selection) const {
    return Get(selection.backend, &selection.source).create(selection.options);
  }
  std::string Check(const BackendSelection& selection) const {
    return Get(selection.backend, &selection.source).check(selection.options);
  }

 private:
  std::map<std::string, Entry, std::less<>> entries_;
};

using RobotRegistry = Registry<Robot>;
using CameraRegistry = Registry<StereoCamera>;

/// The process-wide registries.
RobotRegistry& Robots();
CameraRegistry& Cameras();

/// Makes an Entry whose options are loaded with `config::Schema<Options>`.
template <typename Product, typename Options>
typename Registry<Product>::Entry MakeEntry(
    std::string name, std::string description,
    std::function<std::unique_ptr<Product>(const Options&)> create) {
  typename Registry<Product>::Entry entry;
  entry.name = std::move(name);
  entry.description = std::move(description);
  entry.create = [create](const config::Section& section) {
    return create(config::LoadSection<Options>(section));
  };
  entry.check = [](const config::Section& section) {
    return config::ToYaml(config::LoadSection<Options>(section));
  };
  entry.document = [] { return config::DocumentDefaults<Options>(); };
  return entry;
}

}  // namespace cubreach::hal

namespace cubreach::config {
template <>
struct Schema<hal::BackendSelection> {
  static void Describe(Fields<hal::BackendSelection>* f);
};
template <>
struct Codec<hal::BackendSelection> : SchemaCodec<hal::BackendSelection> {
  static void Load(const YAML::Node& node, hal::BackendSelection* out, Context* ctx) {
    SchemaCodec<hal::BackendSelection>::Load(node, out, ctx);
    Codec<Section>::Load(node, &out->source, ctx);
  }
};
}  // namespace cubreach::config
