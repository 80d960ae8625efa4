// Inference speed: our RT path against fuzzylite 6.0's Engine::process() on the same engines
// (our exported .fis, imported by fuzzylite's FisImporter, machEps 0), side by side in one run.
// Shapes: Mackey–Glass (4 inputs, 2 gbell MFs each, 16 rules: Jang's trained model) and the
// forward model (9 inputs, gauss rules, genfis2 shape) at 30 rules (the box's models have 17-60)
// and at the sizes a model over a larger workspace may need (60-480), with the cost of the
// cycle's 20 evaluations with the six joint gradients against the 1 kHz cycle.

#include <cstdio>
#include <filesystem>
#include <memory>
#include <random>

#include <fl/Headers.h>

#include "bench/anfis/bench_util.h"
#include "control/anfis/fis_io.h"
#include "control/anfis/model.h"
#include "tests/support/build_paths.h"

namespace cubreach::anfis {
namespace {

Model ForwardModelShape(int num_rules, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  ModelSpec spec;
  for (int j = 0; j < 9; ++j) {
    InputVariable in{"x" + std::to_string(j + 1), -1.0, 1.0, {}};
    for (int i = 0; i < num_rules; ++i) {
      in.mfs.push_back({"in" + std::to_string(j + 1) + "mf" + std::to_string(i + 1),
                        MfType::kGauss,
                        {0.5 / std::sqrt(8.0) * 2.0, u(rng)}});
    }
    spec.inputs.push_back(in);
  }
  spec.output = {"y", -1, 1};
  for (int i = 0; i < num_rules; ++i) {
    Rule r;
    r.antecedent.assign(9, i);
    for (int p = 0; p < 10; ++p) r.consequent.push_back(u(rng));
    spec.rules.push_back(r);
  }
  return Model(spec);
}

void Run(const char* title, const Model& model, std::mt19937_64& rng) {
  constexpr int kSamples = 4096;
  const int n = model.num_inputs();
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<double> xs(static_cast<std::size_t>(kSamples * n));
  for (int s = 0; s < kSamples; ++s) {
    for (int j = 0; j < n; ++j) {
      const double lo = model.input_range_min(j);
      const double hi = model.input_range_max(j);
      xs[static_cast<std::size_t>(s * n + j)] = lo + (hi - lo) * u(rng);
    }
  }
  std::unique_ptr<fl::Engine> engine(fl::FisImporter().fromString(FormatFis(model)));
  std::vector<fl::InputVariable*> inputs;
  for (int j = 0; j < n; ++j)
    inputs.push_back(engine->getInputVariable(static_cast<std::size_t>(j)));
  fl::OutputVariable* output = engine->getOutputVariable(0);
  Workspace ws(model);
  std::vector<double> grad(static_cast<std::size_t>(n));
  std::vector<double> ys(kSamples);
  std::vector<double> grads(static_cast<std::size_t>(kSamples * n));
  volatile double sink = 0.0;
  double max_diff = 0.0;
  for (int s = 0; s < kSamples; ++s) {
    const std::span<const double> x(xs.data() + s * n, static_cast<std::size_t>(n));
    for (int j = 0; j < n; ++j)
      inputs[static_cast<std::size_t>(j)]->setValue(x[static_cast<std::size_t>(j)]);
    engine->process();
    max_diff = std::max(max_diff, std::fabs(output->getValue() - model.Evaluate(x, &ws)));
  }
  const int kRepeats = 7;
  const double fl_ns = bench::NsPerOp(kRepeats, kSamples, [&] {
    for (int s = 0; s < kSamples; ++s) {
      for (int j = 0; j < n; ++j)
        inputs[static_cast<std::size_t>(j)]->setValue(xs[static_cast<std::size_t>(s * n + j)]);
      engine->process();
      sink = sink + output->getValue();
    }
  });
  const double eval_ns = bench::NsPerOp(kRepeats, kSamples, [&] {
    for (int s = 0; s < kSamples; ++s) {
      sink = sink + model.Evaluate({xs.data() + s * n, static_cast<std::size_t>(n)}, &ws);
    }
  });
  const double grad_ns = bench::NsPerOp(kRepeats, kSamples, [&] {
    for (int s = 0; s < kSamples; ++s) {
      sink = sink + model.EvaluateWithGradient({xs.data() + s * n, static_cast<std::size_t>(n)},
                                               grad, &ws);
    }
  });
  const int partial = std::min(n, 6);
  const double grad6_ns = bench::NsPerOp(kRepeats, kSamples, [&] {
    for (int s = 0; s < kSamples; ++s) {
      sink =
          sink + model.EvaluateWithGradient({xs.data() + s * n, static_cast<std::size_t>(n)},
                                            {grad.data(), static_cast<std::size_t>(partial)}, &ws);
    }
  });
  const double batch_ns = bench::NsPerOp(kRepeats, kSamples, [&] {
    model.EvaluateBatch(xs, ys, &ws);
    sink = sink + ys[0];
  });
  const double batch_grad_ns = bench::NsPerOp(kRepeats, kSamples, [&] {
    model.EvaluateBatchWithGradient(xs, ys, grads, &ws);
    sink = sink + ys[0];
  });
  std::printf("\n%s: %d inputs, %d rules, %d MFs (max |ours - fuzzylite| = %.2g)\n", title, n,
              model.num_rules(), model.num_mfs(), max_diff);
  std::printf("  %-44s %13s %15s %10s\n", "per sample", "ours", "fuzzylite", "ratio");
  bench::PrintRow("Evaluate vs process()", eval_ns, fl_ns, 20.0);
  bench::PrintRow("EvaluateWithGradient (all inputs) vs process()", grad_ns, fl_ns, 5.0);
  char label[64];
  std::snprintf(label, sizeof label, "EvaluateWithGradient (first %d) vs process()", partial);
  bench::PrintRow(label, grad6_ns, fl_ns, 5.0);
  bench::PrintRow("EvaluateBatch vs process() loop", batch_ns, fl_ns, 20.0);
  bench::PrintRow("EvaluateBatchWithGradient vs process() loop", batch_grad_ns, fl_ns, 5.0);
  if (n == 9) {
    std::printf(
        "  forward-model cycle: 20 x EvaluateWithGradient(6) = %.2f us of a 1000 us cycle\n",
        20.0 * grad6_ns / 1000.0);
  }
}

}  // namespace
}  // namespace cubreach::anfis

int main() {
  using namespace cubreach::anfis;
  fl::fuzzylite::setMachEps(0.0);
  std::printf(
      "anfis inference benchmark (fuzzylite %s, machEps 0; median of 7 runs of 4096 samples, thread CPU time)\n",
      fl::fuzzylite::version().c_str());
  std::mt19937_64 rng(1);
  const Model mg =
      ReadFis(std::filesystem::path(CUBREACH_SOURCE_DIR) / "tests/data/anfis/jang-mg-trained.fis");
  Run("Mackey-Glass shape (Jang's trained model)", mg, rng);
  for (int rules : {30, 60, 120, 240, 480}) {
    Run("forward-model shape (genfis2-like, random)", ForwardModelShape(rules, rng), rng);
  }
  std::printf(
      "\nAnchor from the reference: ~5 us (2.9-4.9 us measured) per fuzzylite process() on the "
      "16-rule engine.\n");
  return 0;
}
