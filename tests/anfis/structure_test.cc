// Initial structures: genfis1's grid partition and genfis2's subtractive clustering.

#include "control/anfis/structure.h"

#include <cmath>
#include <filesystem>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Dense>

#include "control/anfis/thread_pool.h"
#include "tests/support/build_paths.h"

namespace cubreach::anfis {
namespace {

Dataset MackeyGlass(const char* file) {
  return LoadDataset(
      std::filesystem::path(CUBREACH_SOURCE_DIR) / "tests/data/jang-mackey-glass" / file, 4);
}

TEST(AnfisGrid, SincInitialMembershipFunctions) {
  Dataset d(2, "sinc");
  for (int i = 0; i <= 10; ++i) {
    for (int k = 0; k <= 10; ++k) d.Add(std::vector<double>{-10.0 + 2 * i, -10.0 + 2 * k}, 0.0);
  }
  GridOptions options;
  options.num_mfs = {4};
  const ModelSpec spec = GridPartition(d, options).ToSpec();
  ASSERT_EQ(spec.rules.size(), 16u);
  const double c[] = {-10.0, -10.0 / 3.0, 10.0 / 3.0, 10.0};
  for (const InputVariable& in : spec.inputs) {
    ASSERT_EQ(in.mfs.size(), 4u);
    for (std::size_t k = 0; k < 4; ++k) {
      EXPECT_NEAR(in.mfs[k].params[0], 10.0 / 3.0, 1e-12);
      EXPECT_EQ(in.mfs[k].params[1], 2.0);
      EXPECT_NEAR(in.mfs[k].params[2], c[k], 1e-12);
    }
  }
  // The first input's MF index is the most significant digit of the rule number.
  EXPECT_EQ(spec.rules[1].antecedent, (std::vector<int>{0, 1}));
  EXPECT_EQ(spec.rules[4].antecedent, (std::vector<int>{1, 0}));
  EXPECT_EQ(spec.inputs[0].mfs[2].name, "in1mf3");
}

TEST(AnfisGrid, MackeyGlassInitialMfsOverTheWholeDataRange) {
  // The toolbox's demo places the MFs on the range of all 1000 pairs and all columns:
  // a = 0.444045, b = 2, c = {0.425606, 1.313696}.
  const Dataset train = MackeyGlass("train.dat");
  const Dataset check = MackeyGlass("check.dat");
  double lo = 1e9;
  double hi = -1e9;
  for (const Dataset* d : {&train, &check}) {
    for (int j = 0; j <= 4; ++j) {
      lo = std::min(lo, d->ColumnRange(j).first);
      hi = std::max(hi, d->ColumnRange(j).second);
    }
  }
  GridOptions options;
  options.input_ranges.assign(4, {lo, hi});
  const ModelSpec spec = GridPartition(train, options).ToSpec();
  EXPECT_NEAR(spec.inputs[0].mfs[0].params[0], 0.444045, 1e-6);
  EXPECT_NEAR(spec.inputs[3].mfs[0].params[2], 0.425606, 1e-6);
  EXPECT_NEAR(spec.inputs[3].mfs[1].params[2], 1.313696, 1e-6);
  // Gaussian grid: σ = a/√(2 ln 2), so neighbours still cross at 0.5.
  options.mf_type = MfType::kGauss;
  const Model g = GridPartition(train, options);
  const ModelSpec gs = g.ToSpec();
  const double mid = 0.5 * (gs.inputs[0].mfs[0].params[1] + gs.inputs[0].mfs[1].params[1]);
  EXPECT_NEAR(Gauss(mid, gs.inputs[0].mfs[0].params[0], gs.inputs[0].mfs[0].params[1]), 0.5, 1e-12);
}

TEST(AnfisGrid, BadOptions) {
  Dataset d(2, "d");
  for (int i = 0; i < 10; ++i) d.Add(std::vector<double>{1.0 * i, -1.0 * i}, 0.0);
  GridOptions options;
  options.num_mfs = {1};
  EXPECT_THROW(GridPartition(d, options), AnfisError);
  options.num_mfs = {2, 2, 2};
  EXPECT_THROW(GridPartition(d, options), AnfisError);
}

// subclust written out with loops, as the toolbox's commented-out reference code.
std::vector<std::vector<double>> NaiveSubclust(const std::vector<std::vector<double>>& pts,
                                               double r) {
  const std::size_t n = pts.size();
  const std::size_t d = pts[0].size();
  std::vector<double> lo(d, 1e300);
  std::vector<double> hi(d, -1e300);
  for (const auto& p : pts) {
    for (std::size_t k = 0; k < d; ++k) {
      lo[k] = std::min(lo[k], p[k]);
      hi[k] = std::max(hi[k], p[k]);
    }
  }
  std::vector<std::vector<double>> x(pts);
  for (auto& p : x) {
    for (std::size_t k = 0; k < d; ++k) p[k] = (p[k] - lo[k]) / (hi[k] - lo[k]);
  }
  auto dist2 = [&](const std::vector<double>& a, const std::vector<double>& b, double rad) {
    double s = 0.0;
    for (std::size_t k = 0; k < d; ++k) s += ((a[k] - b[k]) / rad) * ((a[k] - b[k]) / rad);
    return s;
  };
  std::vector<double> pot(n, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = 0; j < n; ++j) pot[i] += std::exp(-4.0 * dist2(x[i], x[j], r));
  }
  auto argmax = [&] {
    std::size_t m = 0;
    for (std::size_t i = 1; i < n; ++i) {
      if (pot[i] > pot[m]) m = i;
    }
    return m;
  };
  std::size_t mi = argmax();
  const double ref = pot[mi];
  std::vector<std::vector<double>> centres;
  while (pot[mi] > 0.0) {
    const double ratio = pot[mi] / ref;
    bool accept = ratio > 0.5;
    bool drop = false;
    if (!accept) {
      if (ratio <= 0.15) break;
      double md = 1e300;
      for (const auto& c : centres) md = std::min(md, dist2(x[mi], c, r));
      accept = ratio + std::sqrt(md) >= 1.0;
      drop = !accept;
    }
    if (accept) {
      centres.push_back(x[mi]);
      const double pm = pot[mi];
      const std::vector<double> c = x[mi];
      for (std::size_t i = 0; i < n; ++i) {
        pot[i] = std::max(0.0, pot[i] - pm * std::exp(-4.0 * dist2(x[i], c, 1.25 * r)));
      }
    } else if (drop) {
      pot[mi] = 0.0;
    }
    mi = argmax();
  }
  for (auto& c : centres) {
    for (std::size_t k = 0; k < d; ++k) c[k] = c[k] * (hi[k] - lo[k]) + lo[k];
  }
  return centres;
}

TEST(AnfisCluster, MatchesTheLoopFormOfSubclust) {
  std::mt19937_64 rng(42);
  std::normal_distribution<double> noise(0.0, 0.08);
  std::uniform_int_distribution<int> blob(0, 4);
  const double centres[5][3] = {
      {0, 0, 0}, {1, 0.2, 0.5}, {0.3, 1, 0.9}, {0.8, 0.8, 0.1}, {0.5, 0.5, 0.5}};
  std::vector<std::vector<double>> pts;
  std::vector<double> flat;
  for (int i = 0; i < 300; ++i) {
    const int b = blob(rng);
    std::vector<double> p{centres[b][0] + noise(rng), centres[b][1] + noise(rng),
                          centres[b][2] + noise(rng)};
    pts.push_back(p);
    flat.insert(flat.end(), p.begin(), p.end());
  }
  ThreadPool pool(2);
  for (double r : {0.2, 0.35, 0.5, 0.8}) {
    ClusterOptions options;
    options.radii = {r};
    const Clusters ours = SubtractiveClustering(flat, 3, options, &pool);
    const auto naive = NaiveSubclust(pts, r);
    ASSERT_EQ(ours.num_clusters(), static_cast<int>(naive.size())) << "radius " << r;
    for (int c = 0; c < ours.num_clusters(); ++c) {
      for (int k = 0; k < 3; ++k) {
        EXPECT_EQ(ours.centers[static_cast<std::size_t>(3 * c + k)],
                  naive[static_cast<std::size_t>(c)][static_cast<std::size_t>(k)]);
      }
    }
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(
          ours.sigmas[static_cast<std::size_t>(k)],
          r * (ours.max[static_cast<std::size_t>(k)] - ours.min[static_cast<std::size_t>(k)]) /
              std::sqrt(8.0),
          1e-15);
    }
  }
  ClusterOptions small;
  small.radii = {0.2};
  ClusterOptions large;
  large.radii = {0.8};
  EXPECT_GT(SubtractiveClustering(flat, 3, small).num_clusters(),
            SubtractiveClustering(flat, 3, large).num_clusters());
}

TEST(AnfisCluster, ZeroRangeColumnIsWidenedAsTheToolboxDoes) {
  std::vector<double> pts;
  for (int i = 0; i < 20; ++i) {
    pts.push_back(0.1 * i);
    pts.push_back(2.0);
  }
  const Clusters c = SubtractiveClustering(pts, 2, {});
  EXPECT_DOUBLE_EQ(c.min[1], 2.0 - 0.0001 * 3.0);
  EXPECT_DOUBLE_EQ(c.max[1], 2.0 + 0.0001 * 3.0);
  EXPECT_GT(c.num_clusters(), 0);
}

TEST(AnfisCluster, RadiusOutsideTheUnitIntervalIsAnError) {
  std::vector<double> pts{0, 0, 1, 1, 2, 0};
  for (double r : {0.0, -0.5, 1.5, std::nan("")}) {
    ClusterOptions options;
    options.radii = {r};
    try {
      SubtractiveClustering(pts, 2, options);
      FAIL() << r;
    } catch (const AnfisError& e) {
      EXPECT_NE(std::string(e.what()).find("outside (0, 1]"), std::string::npos) << e.what();
    }
  }
  ClusterOptions options;
  options.radii = {0.5, 0.5, 0.5};
  EXPECT_THROW(SubtractiveClustering(pts, 2, options), AnfisError);
  options.radii = {1.0};
  EXPECT_NO_THROW(SubtractiveClustering(pts, 2, options));
}

TEST(AnfisGenfis2, OneGaussianRulePerClusterWithLeastSquaresConsequents) {
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Dataset data(2, "surface");
  for (int i = 0; i < 400; ++i) {
    const double a = u(rng);
    const double b = u(rng);
    data.Add(std::vector<double>{a, 3.0 * b}, std::sin(2 * a) * std::cos(b));
  }
  ThreadPool pool(2);
  ClusterOptions options;
  options.radii = {0.5};
  const Model model = Genfis2(data, options, &pool);
  const ModelSpec spec = model.ToSpec();
  const int r = model.num_rules();
  ASSERT_GT(r, 1);
  // Centres are the clusters of [inputs output] without the output; σ shared per input.
  std::vector<double> pts;
  for (int s = 0; s < data.num_samples(); ++s) {
    pts.insert(pts.end(), data.input(s).begin(), data.input(s).end());
    pts.push_back(data.output(s));
  }
  const Clusters c = SubtractiveClustering(pts, 3, options);
  ASSERT_EQ(c.num_clusters(), r);
  for (int j = 0; j < 2; ++j) {
    const auto range = data.ColumnRange(j);
    EXPECT_EQ(spec.inputs[static_cast<std::size_t>(j)].range_min, range.first);
    for (int i = 0; i < r; ++i) {
      const MembershipFunction& mf =
          spec.inputs[static_cast<std::size_t>(j)].mfs[static_cast<std::size_t>(i)];
      EXPECT_EQ(mf.type, MfType::kGauss);
      EXPECT_DOUBLE_EQ(mf.params[0], 0.5 * (range.second - range.first) / std::sqrt(8.0));
      EXPECT_EQ(mf.params[1], c.centers[static_cast<std::size_t>(3 * i + j)]);
    }
  }
  // Consequents: the least-squares solution of muMatrix θ = y (solved here by QR).
  Eigen::MatrixXd a(data.num_samples(), 3 * r);
  Eigen::VectorXd y(data.num_samples());
  Workspace ws(model);
  std::vector<double> wbar(static_cast<std::size_t>(r));
  for (int s = 0; s < data.num_samples(); ++s) {
    ASSERT_TRUE(model.NormalizedFiring(data.input(s), wbar, &ws));
    for (int i = 0; i < r; ++i) {
      a(s, 3 * i) = wbar[static_cast<std::size_t>(i)] * data.input(s)[0];
      a(s, 3 * i + 1) = wbar[static_cast<std::size_t>(i)] * data.input(s)[1];
      a(s, 3 * i + 2) = wbar[static_cast<std::size_t>(i)];
    }
    y[s] = data.output(s);
  }
  const Eigen::VectorXd theta = a.colPivHouseholderQr().solve(y);
  for (int p = 0; p < 3 * r; ++p) {
    EXPECT_NEAR(model.consequents()[static_cast<std::size_t>(p)], theta[p],
                1e-7 * (1.0 + std::fabs(theta[p])));
  }
  EXPECT_EQ(spec.name, "sug21");
  EXPECT_EQ(spec.inputs[1].mfs[0].name, "in2mf1");
}

TEST(AnfisGenfis2, TooFewSamplesForTheClustersIsAnError) {
  Dataset data(3, "tiny.dat");
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(0, 1);
  for (int i = 0; i < 12; ++i) data.Add(std::vector<double>{u(rng), u(rng), u(rng)}, u(rng));
  ClusterOptions options;
  options.radii = {0.1};  // about one cluster per point
  try {
    Genfis2(data, options);
    FAIL();
  } catch (const AnfisError& e) {
    EXPECT_NE(std::string(e.what()).find("tiny.dat:"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("fewer than"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace cubreach::anfis
