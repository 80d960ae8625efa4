// Fuzzes the babbling-dataset loader: any bytes must load (possibly with a torn-record warning) or
// fail with DatasetError, never crash, hang or trip a sanitizer. A loaded dataset must write back
// to text that loads to the same data.

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "control/dataset.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const cubreach::control::BabblingDataset d =
        cubreach::control::ParseBabblingDataset(text, "fuzz.dat");
    const cubreach::control::BabblingDataset again =
        cubreach::control::ParseBabblingDataset(d.ToText(), "again.dat");
    if (again.Hash() != d.Hash()) std::abort();
    (void)cubreach::control::SummarizeCoverage(d);
  } catch (const cubreach::control::DatasetError&) {
  }
  return 0;
}
