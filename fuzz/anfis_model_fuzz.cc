// Fuzzes the JSON model-file loader: any bytes must load or fail with anfis::ModelFileError,
// never crash, hang or trip a sanitizer. What loads must serialise and reload identically.

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "control/anfis/model_file.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace anfis = cubreach::anfis;
  if (size > 64 * 1024) return 0;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  anfis::ModelFile file;
  try {
    file = anfis::ModelFromJson(text, "fuzz.json");
  } catch (const anfis::ModelFileError&) {
    return 0;
  }
  if (file.model.num_mfs() > 20000 || file.model.num_rules() > 20000) return 0;
  const std::string json = anfis::ModelToJson(file.model, file.provenance);
  const anfis::ModelFile back = anfis::ModelFromJson(json, "again.json");  // must not throw
  if (anfis::ModelToJson(back.model, back.provenance) != json) __builtin_trap();
  anfis::Workspace ws(file.model);
  std::vector<double> x(static_cast<std::size_t>(file.model.num_inputs()), 0.25);
  (void)file.model.Evaluate(x, &ws);
  return 0;
}
