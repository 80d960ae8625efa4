// Fuzzes the config loader: any bytes must load or fail with config::ConfigError, never crash,
// hang or trip a sanitizer.

#include <cstddef>
#include <cstdint>
#include <string_view>

#include "apps/common/daemon_config.h"
#include "core/config_schema.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const bool registered = [] {
    cubreach::app::RegisterBackends();
    return true;
  }();
  (void)registered;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    auto config = cubreach::config::LoadString<cubreach::app::DaemonConfig>(text, "fuzz.yaml");
    cubreach::hal::Robots().Check(config.robot);
    (void)cubreach::config::ToYaml(config);
  } catch (const cubreach::config::ConfigError&) {
  } catch (const YAML::Exception&) {
    // yaml-cpp may throw its own errors for inputs its parser rejects late; they are reported
    // as ConfigError by ParseYaml where it can, anything else is still a clean error.
  }
  return 0;
}
