#include "control/anfis/training.h"

#include <cmath>
#include <memory>

#include <fmt/format.h>

#include "control/anfis/least_squares.h"
#include "control/anfis/thread_pool.h"

namespace cubreach::anfis {

namespace {
std::size_t Sz(int v) {
  return static_cast<std::size_t>(v);
}
std::size_t Sz(std::int64_t v) {
  return static_cast<std::size_t>(v);
}

std::string SampleName(const Dataset& data, int s) {
  return data.source_line(s) > 0 ? fmt::format("{}:{}", data.source(), data.source_line(s))
                                 : fmt::format("{} sample {}", data.source(), s + 1);
}

struct PoolRef {
  std::unique_ptr<ThreadPool> own;
  ThreadPool* pool;
  PoolRef(ThreadPool* given, int threads) : pool(given) {
    if (pool == nullptr) {
      own = std::make_unique<ThreadPool>(threads);
      pool = own.get();
    }
  }
};

// Per-worker scratch, allocated once before the first epoch.
struct Worker {
  Workspace ws;
  NormalEquations eq;
  std::vector<double> grad;
  std::vector<double> mf_sum;
  std::vector<double> f;
  double sse{0.0};
};
}  // namespace

double StepSizeRule::Update(std::span<const double> e, int i, double step) {
  const auto at = [&](int k) { return e[Sz(k)]; };
  if (i - last_decrease >= 4 && decrease != 1.0 && at(i) < at(i - 1) && at(i - 1) > at(i - 2) &&
      at(i - 2) < at(i - 3) && at(i - 3) > at(i - 4)) {
    last_decrease = i;
    return step * decrease;
  }
  if (i - last_increase >= 4 && increase != 1.0 && at(i) < at(i - 1) && at(i - 1) < at(i - 2) &&
      at(i - 2) < at(i - 3) && at(i - 3) < at(i - 4)) {
    last_increase = i;
    return step * increase;
  }
  return step;
}

std::vector<double> Predict(const Model& model, const Dataset& data, ThreadPool* pool) {
  PoolRef ref(pool, 1);
  std::vector<double> out(Sz(data.num_samples()));
  std::vector<Workspace> ws(Sz(ref.pool->size()), Workspace(model));
  ref.pool->ParallelFor(data.num_samples(), [&](std::int64_t begin, std::int64_t end, int w) {
    const std::size_t n = Sz(data.num_inputs());
    model.EvaluateBatch(data.inputs().subspan(Sz(begin) * n, Sz(end - begin) * n),
                        std::span<double>(out).subspan(Sz(begin), Sz(end - begin)), &ws[Sz(w)]);
  });
  return out;
}

double EvaluateRmse(const Model& model, const Dataset& data, ThreadPool* pool) {
  const std::vector<double> y = Predict(model, data, pool);
  return Rmse(data, y);
}

TrainResult Train(const Model& initial, const Dataset& train, const Dataset* check,
                  const TrainOptions& options) {
  if (train.num_inputs() != initial.num_inputs()) {
    throw AnfisError(fmt::format("{}: the data have {} inputs, the model has {}", train.source(),
                                 train.num_inputs(), initial.num_inputs()));
  }
  if (check != nullptr && check->num_inputs() != initial.num_inputs()) {
    throw AnfisError(fmt::format("{}: the checking data have {} inputs, the model has {}",
                                 check->source(), check->num_inputs(), initial.num_inputs()));
  }
  if (check != nullptr && check->num_samples() == 0) {
    throw AnfisError(check->source() + ": the checking data have no samples");
  }
  if (options.epochs < 1)
    throw AnfisError(fmt::format("epochs must be ≥ 1, got {}", options.epochs));
  if (!(options.initial_step > 0.0) || !std::isfinite(options.initial_step)) {
    throw AnfisError(fmt::format("the step size must be > 0, got {}", options.initial_step));
  }
  if (!(options.step_decrease > 0.0) || !(options.step_increase > 0.0)) {
    throw AnfisError("the step-size rates must be > 0");
  }
  if (!(options.ridge >= 0.0)) throw AnfisError("the ridge must be ≥ 0");
  ValidateTrainingData(train, initial.num_params());

  PoolRef ref(options.pool, options.num_threads);
  ThreadPool& pool = *ref.pool;
  Model model = initial;
  const int num_samples = train.num_samples();
  const int n = model.num_inputs();
  const int num_rules = model.num_rules();
  const int num_mf = model.num_mfs();
  const int num_cons = model.num_consequent_params();
  const int num_prem = model.num_premise_params();
  const bool first_order = model.order() == Order::kFirst;

  std::vector<double> wbar(Sz(num_samples) * Sz(num_rules));
  std::vector<Worker> workers(Sz(pool.size()));
  for (Worker& w : workers) {
    w.ws = Workspace(model);
    w.eq = NormalEquations(num_cons);
    w.grad.assign(Sz(num_prem), 0.0);
    w.mf_sum.assign(Sz(num_mf) + 1, 0.0);
    w.f.assign(Sz(num_rules), 0.0);
  }
  std::vector<double> premise(model.premise_params().begin(), model.premise_params().end());
  std::vector<double> grad(Sz(num_prem));
  std::vector<double> best_train_premise, best_train_cons, best_check_premise, best_check_cons;

  TrainResult result;
  result.best_train_rmse = std::numeric_limits<double>::infinity();
  result.best_check_rmse = std::numeric_limits<double>::infinity();
  StepSizeRule rule{options.step_decrease, options.step_increase, 0, 0};
  double step = options.initial_step;
  bool warned_rank = false;

  for (int epoch = 0; epoch < options.epochs; ++epoch) {
    // Forward pass: layers 1–3 stored, consequents by least squares. (A worker may run more
    // than one task, so its sums are cleared here, not per task.)
    for (Worker& w : workers) {
      w.eq.Clear();
      w.sse = 0.0;
      std::fill(w.grad.begin(), w.grad.end(), 0.0);
    }
    pool.ParallelFor(num_samples, [&](std::int64_t begin, std::int64_t end, int wi) {
      Worker& w = workers[Sz(wi)];
      for (std::int64_t s = begin; s < end; ++s) {
        const int si = static_cast<int>(s);
        const std::span<double> wb(wbar.data() + Sz(s) * Sz(num_rules), Sz(num_rules));
        if (!model.NormalizedFiring(train.input(si), wb, &w.ws)) {
          throw AnfisError(
              fmt::format("{}: no rule fires for this sample (epoch {}); the "
                          "membership functions do not cover the data",
                          SampleName(train, si), epoch + 1));
        }
        double* row = w.eq.NextRow(train.output(si));
        model.BuildRegressor(train.input(si), wb, {row, Sz(num_cons)});
      }
      w.eq.Flush();
    });
    for (std::size_t w = 1; w < workers.size(); ++w) workers[0].eq.Merge(workers[w].eq);
    const LeastSquaresSolution sol = SolveNormalEquations(workers[0].eq, options.ridge);
    if (sol.rank_deficient && !warned_rank) {
      result.warnings.push_back(
          RankDeficiencyNote(sol, fmt::format("{} (epoch {})", train.source(), epoch + 1)));
      warned_rank = true;
    }
    model.SetConsequentsFromRegressorOrder(sol.theta);

    // Error with the new consequents, and the premise gradient ∂E/∂α, E = Σ (y − o)².
    const std::span<const double> cons = model.consequents();
    pool.ParallelFor(num_samples, [&](std::int64_t begin, std::int64_t end, int wi) {
      Worker& w = workers[Sz(wi)];
      double* mf_sum = w.mf_sum.data();
      double* f = w.f.data();
      for (std::int64_t s = begin; s < end; ++s) {
        const int si = static_cast<int>(s);
        const std::span<const double> x = train.input(si);
        const double* wb = wbar.data() + Sz(s) * Sz(num_rules);
        double o = 0.0;
        for (int i = 0; i < num_rules; ++i) {
          const double* p = cons.data() + Sz(i) * Sz(n + 1);
          double fi = p[n];
          if (first_order) {
            for (int j = 0; j < n; ++j) fi += p[j] * x[Sz(j)];
          }
          f[i] = fi;
          o += wb[i] * fi;
        }
        const double e = train.output(si) - o;
        w.sse += e * e;
        const double de_do = -2.0 * e;
        std::fill(mf_sum, mf_sum + num_mf + 1, 0.0);
        for (int i = 0; i < num_rules; ++i) {
          const double delta = wb[i] * (f[i] - o);
          for (int j = 0; j < n; ++j) mf_sum[model.rule_mf(i, j)] += delta;
        }
        for (int m = 0; m < num_mf; ++m) {
          if (mf_sum[m] == 0.0) continue;
          const double factor = de_do * mf_sum[m];
          const int off = model.mf_param_offset(m);
          const double* prm = premise.data() + off;
          const double xm = x[Sz(model.mf_input(m))];
          double* g = w.grad.data() + off;
          if (model.mf_type(m) == MfType::kGbell) {
            const LogMfDerivatives d = GbellLogDerivatives(xm, prm[0], prm[1], prm[2]);
            g[0] += factor * d.d_params[0];
            g[1] += factor * d.d_params[1];
            g[2] += factor * d.d_params[2];
          } else {
            const LogMfDerivatives d = GaussLogDerivatives(xm, prm[0], prm[1]);
            g[0] += factor * d.d_params[0];
            g[1] += factor * d.d_params[1];
          }
        }
      }
    });
    double sse = 0.0;
    std::fill(grad.begin(), grad.end(), 0.0);
    for (const Worker& w : workers) {
      sse += w.sse;
      for (int q = 0; q < num_prem; ++q) grad[Sz(q)] += w.grad[Sz(q)];
    }
    const double train_rmse = std::sqrt(sse / num_samples);
    result.train_rmse.push_back(train_rmse);
    std::optional<double> check_rmse;
    if (check != nullptr) {
      check_rmse = EvaluateRmse(model, *check, &pool);
      result.check_rmse.push_back(*check_rmse);
    }
    result.step_sizes.push_back(step);
    result.epochs_run = epoch + 1;

    // Best-model snapshots (strictly lower, as the toolbox).
    if (train_rmse < result.best_train_rmse) {
      result.best_train_rmse = train_rmse;
      result.best_train_epoch = epoch + 1;
      best_train_premise = premise;
      best_train_cons.assign(cons.begin(), cons.end());
    }
    if (check_rmse && *check_rmse < result.best_check_rmse) {
      result.best_check_rmse = *check_rmse;
      result.best_check_epoch = epoch + 1;
      best_check_premise = premise;
      best_check_cons.assign(cons.begin(), cons.end());
    }
    if (options.on_epoch) {
      options.on_epoch(EpochReport{epoch + 1, options.epochs, train_rmse, check_rmse, step});
    }
    if (result.best_train_rmse <= options.error_goal) {
      result.goal_reached = true;
      break;
    }
    if (options.stop.stop_requested()) {
      result.stopped = true;
      break;
    }
    // Premise update: a step of Euclidean length k along −g (none when ‖g‖ = 0).
    double norm2 = 0.0;
    for (double g : grad) norm2 += g * g;
    const double norm = std::sqrt(norm2);
    if (norm > 0.0 && std::isfinite(norm)) {
      for (int q = 0; q < num_prem; ++q) premise[Sz(q)] -= step * grad[Sz(q)] / norm;
      try {
        model.SetPremiseParams(premise);
      } catch (const AnfisError& e) {
        throw AnfisError(fmt::format("training diverged at epoch {}: {}", epoch + 1, e.what()));
      }
    }
    step = rule.Update(result.train_rmse, epoch, step);
  }

  if (best_train_premise.empty()) {  // every epoch's error was NaN
    throw AnfisError(fmt::format("{}: training produced no finite error", train.source()));
  }
  result.train_model = model;
  result.train_model.SetPremiseParams(best_train_premise);
  std::copy(best_train_cons.begin(), best_train_cons.end(),
            result.train_model.mutable_consequents().begin());
  if (check != nullptr && !best_check_premise.empty()) {
    Model m = model;
    m.SetPremiseParams(best_check_premise);
    std::copy(best_check_cons.begin(), best_check_cons.end(), m.mutable_consequents().begin());
    result.check_model = std::move(m);
  }
  return result;
}

}  // namespace cubreach::anfis
