// Fuzzes the MATLAB .fis importer: any bytes must import or fail with anfis::FisError, never
// crash, hang or trip a sanitizer. What imports must export, re-import identically and evaluate.

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "control/anfis/fis_io.h"
#include "control/anfis/model.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace anfis = cubreach::anfis;
  if (size > 64 * 1024) return 0;  // keeps each run short; big files add nothing structural
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  anfis::Model model;
  try {
    model = anfis::ParseFis(text, "fuzz.fis");
  } catch (const anfis::FisError&) {
    return 0;
  }
  if (model.num_mfs() > 20000 || model.num_rules() > 20000) return 0;
  const std::string again = anfis::FormatFis(model);
  const anfis::Model back = anfis::ParseFis(again, "again.fis");  // must not throw
  if (anfis::FormatFis(back) != again) __builtin_trap();
  anfis::Workspace ws(model);
  std::vector<double> x(static_cast<std::size_t>(model.num_inputs()), 0.5);
  std::vector<double> g(x.size());
  (void)model.EvaluateWithGradient(x, g, &ws);
  return 0;
}
