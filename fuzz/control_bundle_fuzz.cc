// Fuzzes the forward-model bundle loader: any bytes must load or fail with ForwardModelFileError,
// never crash, hang or trip a sanitizer. A loaded bundle must serialise and predict.

#include <cstddef>
#include <cstdint>
#include <string_view>

#include "control/forward_model.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    cubreach::control::ForwardModelBundle b =
        cubreach::control::ForwardModelFromJson(text, "fuzz.json");
    (void)cubreach::control::ForwardModelToJson(b);
    cubreach::control::ForwardModel model(std::move(b));
    cubreach::control::FeatureVector s;
    cubreach::control::FeatureJacobian J;
    model.Predict(cubreach::control::JointVector::Zero(), &s, &J);
  } catch (const cubreach::control::ForwardModelFileError&) {
  } catch (const std::invalid_argument&) {
    // A syntactically valid bundle whose shapes do not fit (reported by Validate).
  }
  return 0;
}
