// `cubreach anfis train|eval|export|import`: build, train, evaluate and convert ANFIS models.

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>

#include <fmt/format.h>

#include "apps/cubreach/verbs.h"
#include "control/anfis/dataset.h"
#include "control/anfis/fis_io.h"
#include "control/anfis/model_file.h"
#include "control/anfis/structure.h"
#include "control/anfis/thread_pool.h"
#include "control/anfis/training.h"
#include "core/config_schema.h"

namespace cubreach::cli {

namespace {

namespace anfis = cubreach::anfis;

struct TrainArgs {
  std::string train;
  std::string check;
  std::string grid;
  double cluster{0.0};
  int epochs{10};
  double step{0.01};
  double goal{0.0};
  int threads{0};
  std::string out;
};

// "N", "N:gbell" or "N:gauss".
anfis::GridOptions ParseGrid(const std::string& text) {
  anfis::GridOptions grid;
  const auto colon = text.find(':');
  const std::string count = text.substr(0, colon);
  std::size_t used = 0;
  int n = 0;
  try {
    n = std::stoi(count, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != count.size() || count.empty() || n < 2) {
    throw ExitError{
        2, fmt::format("--grid {}: expected N[:gbell|gauss] with N ≥ 2", config::Excerpt(text))};
  }
  grid.num_mfs = {n};
  if (colon != std::string::npos) {
    const std::string type = text.substr(colon + 1);
    if (type == "gbell") {
      grid.mf_type = anfis::MfType::kGbell;
    } else if (type == "gauss") {
      grid.mf_type = anfis::MfType::kGauss;
    } else {
      throw ExitError{2, fmt::format("--grid {}: unknown MF type '{}' (gbell or gauss)",
                                     config::Excerpt(text), config::Excerpt(type))};
    }
  }
  return grid;
}

void PrintProgress(const anfis::EpochReport& e, bool tty) {
  const std::string check = e.check_rmse ? fmt::format("  check RMSE {:.7g}", *e.check_rmse) : "";
  if (tty) {
    constexpr int kWidth = 30;
    const int filled = kWidth * e.epoch / e.num_epochs;
    fmt::print("\r[{}{}] {:>5}/{}  train RMSE {:.7g}{}  step {:.5g}   ", std::string(filled, '#'),
               std::string(kWidth - filled, '.'), e.epoch, e.num_epochs, e.train_rmse, check,
               e.step_size);
    std::fflush(stdout);
  } else {
    fmt::print("epoch {:>5}/{}  train RMSE {:.7g}{}  step {:.5g}\n", e.epoch, e.num_epochs,
               e.train_rmse, check, e.step_size);
  }
}

void RunTrain(const TrainArgs& a) {
  if (a.grid.empty() == (a.cluster == 0.0)) {
    throw ExitError{2, "give exactly one of --grid N[:gbell|gauss] and --cluster RADIUS"};
  }
  if (a.epochs < 0) throw ExitError{2, "--epochs must be ≥ 0"};
  const anfis::Dataset train = anfis::LoadDataset(a.train);
  std::unique_ptr<anfis::Dataset> check;
  if (!a.check.empty()) {
    check = std::make_unique<anfis::Dataset>(anfis::LoadDataset(a.check, train.num_inputs()));
  }
  anfis::ThreadPool pool(a.threads);
  anfis::Provenance prov;
  prov.created_utc = anfis::UtcNowIso8601();
  prov.train_data = train.source();
  prov.train_data_hash = train.Hash();
  prov.train_samples = train.num_samples();
  if (check) {
    prov.check_data = check->source();
    prov.check_data_hash = check->Hash();
    prov.check_samples = check->num_samples();
  }
  anfis::Model initial;
  if (!a.grid.empty()) {
    const anfis::GridOptions grid = ParseGrid(a.grid);
    initial = anfis::GridPartition(train, grid);
    prov.structure = fmt::format("grid {} {}", grid.num_mfs[0], anfis::MfTypeName(grid.mf_type));
  } else {
    anfis::ClusterOptions cluster;
    cluster.radii = {a.cluster};
    initial = anfis::Genfis2(train, cluster, &pool, &prov.notes);
    prov.structure = fmt::format("cluster {}", a.cluster);
  }
  fmt::print("{}: {} samples of {} inputs; {}: {} rules, {} parameters\n", train.source(),
             train.num_samples(), train.num_inputs(), prov.structure, initial.num_rules(),
             initial.num_params());
  prov.epochs_requested = a.epochs;
  prov.initial_step = a.step;
  prov.error_goal = a.goal;
  anfis::Model chosen = initial;
  if (a.epochs > 0) {
    anfis::TrainOptions options;
    options.epochs = a.epochs;
    options.initial_step = a.step;
    options.error_goal = a.goal;
    options.pool = &pool;
    const bool tty = isatty(STDOUT_FILENO) != 0;
    options.on_epoch = [tty](const anfis::EpochReport& e) { PrintProgress(e, tty); };
    const anfis::TrainResult r = anfis::Train(initial, train, check.get(), options);
    if (tty) fmt::print("\n");
    prov.epochs_run = r.epochs_run;
    prov.train_rmse = r.train_rmse;
    prov.check_rmse = r.check_rmse;
    prov.step_sizes = r.step_sizes;
    prov.notes.insert(prov.notes.end(), r.warnings.begin(), r.warnings.end());
    chosen = r.best();
    prov.chosen_by = r.check_model ? "checking error" : "training error";
    prov.chosen_epoch = r.check_model ? r.best_check_epoch : r.best_train_epoch;
    if (r.goal_reached) fmt::print("error goal {} reached at epoch {}\n", a.goal, r.epochs_run);
    fmt::print("lowest training RMSE {:.7g} (epoch {})", r.best_train_rmse, r.best_train_epoch);
    if (r.check_model) {
      fmt::print(", lowest checking RMSE {:.7g} (epoch {})", r.best_check_rmse, r.best_check_epoch);
    }
    fmt::print("\n");
  }
  for (const std::string& note : prov.notes) fmt::print(stderr, "cubreach: warning: {}\n", note);
  anfis::SaveModel(a.out, chosen, prov);
  fmt::print("wrote {} (the model of the lowest {})\n", a.out,
             prov.chosen_by.empty() ? "initial structure" : prov.chosen_by);
}

void RunEval(const std::string& model_path, const std::string& data_path) {
  const anfis::ModelFile file = anfis::LoadModel(model_path);
  const anfis::Dataset data = anfis::LoadDataset(data_path, file.model.num_inputs());
  const std::vector<double> y = anfis::Predict(file.model, data);
  int undefined = 0;
  for (int s = 0; s < data.num_samples(); ++s) {
    if (!std::isfinite(y[static_cast<std::size_t>(s)])) {
      if (undefined++ == 0) {
        fmt::print(stderr, "cubreach: {}:{}: no rule fires for this sample\n", data.source(),
                   data.source_line(s));
      }
    }
  }
  if (undefined > 0) {
    throw ExitError{1, fmt::format("{} of {} samples fire no rule", undefined, data.num_samples())};
  }
  fmt::print("{}: {} samples  RMSE {:.7g}  NDEI {:.7g}\n", data.source(), data.num_samples(),
             anfis::Rmse(data, y), anfis::Ndei(data, y));
}

}  // namespace

void AddAnfisVerbs(CLI::App* app) {
  CLI::App* verb = app->add_subcommand("anfis", "Build, train, evaluate and convert ANFIS models");
  verb->require_subcommand(1);

  auto t = std::make_shared<TrainArgs>();
  CLI::App* train = verb->add_subcommand(
      "train",
      "Build a model (grid partition or subtractive clustering) and train it with Jang's "
      "hybrid rule. Data: one sample per line, the last column the output.");
  train->add_option("--train", t->train, "Training data file")->required();
  train->add_option("--check", t->check,
                    "Checking data file (the model of lowest checking "
                    "error is kept)");
  auto* grid = train->add_option("--grid", t->grid,
                                 "Grid partition: N MFs per input, "
                                 "N[:gbell|gauss] (gbell by default)");
  auto* cluster = train->add_option("--cluster", t->cluster,
                                    "Subtractive clustering with this radius in (0, 1]");
  grid->excludes(cluster);
  train->add_option("--epochs", t->epochs, "Hybrid epochs (0: structure only)")
      ->capture_default_str();
  train->add_option("--step", t->step, "Initial step size k")->capture_default_str();
  train->add_option("--goal", t->goal, "Training RMSE goal")->capture_default_str();
  train->add_option("--threads", t->threads, "Worker threads (0: all cores)")
      ->capture_default_str();
  train->add_option("--out", t->out, "Model file to write (JSON)")->required();
  train->callback([t] { RunTrain(*t); });

  auto model = std::make_shared<std::string>();
  auto data = std::make_shared<std::string>();
  CLI::App* eval = verb->add_subcommand("eval", "Print a model's RMSE and NDEI on a data file");
  eval->add_option("--model", *model, "Model file")->required();
  eval->add_option("--data", *data, "Data file")->required();
  eval->callback([model, data] { RunEval(*model, *data); });

  auto fis = std::make_shared<std::string>();
  CLI::App* exp = verb->add_subcommand("export", "Write a model as a MATLAB .fis file");
  exp->add_option("--model", *model, "Model file")->required();
  exp->add_option("--fis", *fis, "The .fis file to write")->required();
  exp->callback([model, fis] {
    const anfis::ModelFile file = anfis::LoadModel(*model);
    anfis::WriteFis(*fis, file.model);
    fmt::print("wrote {} ({} inputs, {} rules)\n", *fis, file.model.num_inputs(),
               file.model.num_rules());
  });

  auto out = std::make_shared<std::string>();
  CLI::App* imp =
      verb->add_subcommand("import", "Read a MATLAB .fis Sugeno system into a model file");
  imp->add_option("--fis", *fis, "The .fis file to read")->required();
  imp->add_option("--out", *out, "Model file to write")->required();
  imp->callback([fis, out] {
    std::vector<std::string> warnings;
    const anfis::Model m = anfis::ReadFis(*fis, &warnings);
    for (const std::string& w : warnings) fmt::print(stderr, "cubreach: warning: {}\n", w);
    anfis::Provenance prov;
    prov.created_utc = anfis::UtcNowIso8601();
    prov.structure = "import " + *fis;
    anfis::SaveModel(*out, m, prov);
    fmt::print("wrote {} ({} inputs, {} rules, order {})\n", *out, m.num_inputs(), m.num_rules(),
               static_cast<int>(m.order()));
  });
}

}  // namespace cubreach::cli
