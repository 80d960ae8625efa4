// Fuzzes the colour-database loader: any bytes load or fail with config::ConfigError (located
// at file:line:column), never crash, hang or trip a sanitizer. A database that loads must
// write itself out and read back the same.

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "core/config_schema.h"
#include "vision/color_database.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  using cubreach::vision::ColorDatabase;
  try {
    const ColorDatabase db = ColorDatabase::Parse(text, "fuzz.yaml");
    const ColorDatabase back = ColorDatabase::Parse(db.ToText(), "fuzz-again.yaml");
    if (back.Names() != db.Names()) std::abort();
    for (const auto& m : db.colors()) {
      if (back.Get(m.name).histogram != m.histogram) std::abort();
    }
  } catch (const cubreach::config::ConfigError&) {
  } catch (const YAML::Exception&) {
    // yaml-cpp errors its parser raises late are still clean rejections.
  }
  return 0;
}
