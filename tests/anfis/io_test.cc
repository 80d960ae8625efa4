// Files: our JSON model file, MATLAB .fis import/export, data files; bad input is a clear
// error naming file, line and column (or JSON location).

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include <gtest/gtest.h>

#include "control/anfis/dataset.h"
#include "control/anfis/fis_io.h"
#include "control/anfis/model_file.h"
#include "control/anfis/structure.h"
#include "control/anfis/training.h"
#include "core/numeric_table.h"
#include "tests/anfis/test_models.h"
#include "tests/support/build_paths.h"
#include "tests/support/error_of.h"

namespace cubreach::anfis {
namespace {

namespace fs = std::filesystem;
using testing::RandomInput;
using testing::RandomModel;

const fs::path kSource(CUBREACH_SOURCE_DIR);

fs::path TempDir() {
  const fs::path dir =
      fs::temp_directory_path() /
      ("anfis_io_test_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
       ::testing::UnitTest::GetInstance()->current_test_info()->name());
  fs::create_directories(dir);
  return dir;
}

void WriteText(const fs::path& p, const std::string& s) {
  std::ofstream out(p, std::ios::binary);
  out << s;
}

using test_support::ErrorOf;

void ExpectSameOutputs(const Model& a, const Model& b, std::mt19937_64& rng) {
  Workspace wa(a);
  Workspace wb(b);
  for (int k = 0; k < 200; ++k) {
    const auto x = RandomInput(rng, a.num_inputs(), -1.5, 1.5);
    std::vector<double> ga(static_cast<std::size_t>(a.num_inputs()));
    std::vector<double> gb(ga.size());
    EXPECT_EQ(a.EvaluateWithGradient(x, ga, &wa), b.EvaluateWithGradient(x, gb, &wb));
    EXPECT_EQ(ga, gb);
  }
}

std::vector<Model> SomeModels() {
  std::mt19937_64 rng(99);
  std::vector<Model> models;
  models.push_back(RandomModel(rng, 4, true, 2, 0, MfType::kGbell, false));
  models.push_back(RandomModel(rng, 9, false, 0, 30, MfType::kGauss, false));
  models.push_back(RandomModel(rng, 3, true, 3, 0, MfType::kGbell, true, Order::kZero));
  models.push_back(RandomModel(rng, 2, false, 0, 5, MfType::kGauss, true));
  return models;
}

TEST(AnfisModelFile, RoundTripReproducesOutputsExactly) {
  const fs::path dir = TempDir();
  std::mt19937_64 rng(1);
  int i = 0;
  for (const Model& m : SomeModels()) {
    Provenance p;
    p.structure = "test";
    p.train_data_hash = "0123456789abcdef";
    p.train_samples = 42;
    p.epochs_run = 3;
    p.train_rmse = {0.3, 0.2, 0.1 + 1e-17};
    p.notes = {"a note"};
    const fs::path file = dir / ("m" + std::to_string(i++) + ".json");
    SaveModel(file, m, p);
    const ModelFile back = LoadModel(file);
    ExpectSameOutputs(m, back.model, rng);
    EXPECT_EQ(back.model.order(), m.order());
    EXPECT_EQ(back.provenance.train_rmse, p.train_rmse);
    EXPECT_EQ(back.provenance.train_data_hash, p.train_data_hash);
    EXPECT_EQ(back.provenance.train_samples, 42);
    EXPECT_EQ(back.provenance.notes, p.notes);
    // Re-serialising gives the same text: nothing lost or reformatted.
    EXPECT_EQ(ModelToJson(back.model, back.provenance), ModelToJson(m, p));
  }
  fs::remove_all(dir);
}

TEST(AnfisModelFile, TrainedModelKeepsItsProvenance) {
  const Dataset train = LoadDataset(kSource / "tests/data/jang-mackey-glass/train.dat");
  const Model initial = GridPartition(train, {});
  TrainOptions options;
  options.epochs = 3;
  const TrainResult r = Train(initial, train, nullptr, options);
  Provenance p;
  p.train_data = train.source();
  p.train_data_hash = train.Hash();
  p.train_rmse = r.train_rmse;
  const std::string json = ModelToJson(r.train_model, p);
  const ModelFile back = ModelFromJson(json, "mem");
  EXPECT_EQ(back.provenance.train_data_hash, train.Hash());
  EXPECT_EQ(back.provenance.train_rmse, r.train_rmse);
  EXPECT_EQ(EvaluateRmse(back.model, train), EvaluateRmse(r.train_model, train));
  // The hash depends on the data.
  Dataset changed = train;
  changed.Add(train.input(0), 1.0);
  EXPECT_NE(changed.Hash(), train.Hash());
}

TEST(AnfisModelFile, BadFilesNameTheLocation) {
  const std::string good = ModelToJson(SomeModels()[0]);
  EXPECT_NE(
      ErrorOf([] { LoadModel("/nonexistent/m.json"); }).find("/nonexistent/m.json: cannot open"),
      std::string::npos);
  EXPECT_NE(ErrorOf([] { ModelFromJson("{\n  \"format\": ,\n}", "m.json"); }).find("m.json:2:"),
            std::string::npos);
  std::string s = good;
  s.replace(s.find("\"version\": 1"), 12, "\"version\": 7");
  EXPECT_NE(ErrorOf([&] {
              ModelFromJson(s, "m.json");
            }).find("m.json: /version: version 7 is not supported"),
            std::string::npos);
  s = good;
  s.replace(s.find("\"gbell\""), 7, "\"trimf\"");
  EXPECT_NE(ErrorOf([&] {
              ModelFromJson(s, "m.json");
            }).find("/inputs/0/mfs/0/type: unsupported membership function type 'trimf'"),
            std::string::npos);
  s = good;
  s.replace(s.find("\"antecedent\""), 12, "\"antecedant\"");
  EXPECT_NE(ErrorOf([&] { ModelFromJson(s, "m.json"); }).find("/rules/0: missing key 'antecedent'"),
            std::string::npos);
  EXPECT_NE(
      ErrorOf([] { ModelFromJson("[1, 2]", "m.json"); }).find("m.json: /: expected a JSON object"),
      std::string::npos);
  // A number beyond double's range (found by fuzzing: it escaped as an uncaught exception).
  EXPECT_NE(ErrorOf([] {
              ModelFromJson("{\"format\": 1e400}", "m.json");
            }).find("m.json: not valid JSON: number overflow"),
            std::string::npos);
}

TEST(AnfisFis, RoundTripReproducesOutputsExactly) {
  std::mt19937_64 rng(2);
  for (const Model& m : SomeModels()) {
    const std::string text = FormatFis(m);
    const Model back = ParseFis(text, "x.fis");
    ExpectSameOutputs(m, back, rng);
    EXPECT_EQ(back.order(), m.order());
    EXPECT_EQ(FormatFis(back), text);
  }
}

TEST(AnfisFis, JangsTrainedMackeyGlassModelGivesThePublishedErrors) {
  const Model m = ReadFis(kSource / "tests/data/anfis/jang-mg-trained.fis");
  EXPECT_EQ(m.num_rules(), 16);
  const Dataset train = LoadDataset(kSource / "tests/data/jang-mackey-glass/train.dat");
  const Dataset check = LoadDataset(kSource / "tests/data/jang-mackey-glass/check.dat");
  EXPECT_NEAR(EvaluateRmse(m, train), 0.0014834, 5e-8);
  EXPECT_NEAR(EvaluateRmse(m, check), 0.0016271, 5e-8);
  EXPECT_NEAR(Ndei(check, Predict(m, check)), 0.0072, 5e-5);
}

TEST(AnfisFis, UnsupportedFeaturesAreClearErrors) {
  const std::string base = FormatFis(SomeModels()[0]);
  auto with = [&](const std::string& from, const std::string& to) {
    std::string s = base;
    const auto pos = s.find(from);
    EXPECT_NE(pos, std::string::npos) << from;
    s.replace(pos, from.size(), to);
    return ErrorOf([&] { ParseFis(s, "in.fis"); });
  };
  EXPECT_NE(
      with("Type='sugeno'", "Type='mamdani'").find("in.fis:3:6: Mamdani systems are not supported"),
      std::string::npos);
  EXPECT_NE(with("'gbellmf'", "'trimf'").find("membership function type 'trimf' is not supported"),
            std::string::npos);
  EXPECT_NE(with("AndMethod='prod'", "AndMethod='min'").find("AndMethod='min' is not supported"),
            std::string::npos);
  EXPECT_NE(with("DefuzzMethod='wtaver'", "DefuzzMethod='wtsum'")
                .find("DefuzzMethod='wtsum' is not supported"),
            std::string::npos);
  EXPECT_NE(with("1 1 1 1, 1 (1) : 1", "1 1 1 1, 1 (1) : 2").find("OR rules are not supported"),
            std::string::npos);
  EXPECT_NE(
      with("1 1 1 1, 1 (1) : 1", "1 1 1 1, 1 (0.5) : 1").find("rule weight 0.5 is not supported"),
      std::string::npos);
  EXPECT_NE(with("1 1 1 1, 1 (1) : 1", "-1 1 1 1, 1 (1) : 1").find("negated antecedents"),
            std::string::npos);
  EXPECT_NE(with("NumOutputs=1", "NumOutputs=2").find("only single-output systems"),
            std::string::npos);
  EXPECT_NE(with("[Rules]", "[Rulez]").find(": expected Key=Value"), std::string::npos);
  const std::string no_rules = base.substr(0, base.find("[Rules]"));
  EXPECT_NE(
      ErrorOf([&] { ParseFis(no_rules, "in.fis"); }).find("in.fis:0:0: missing section [Rules]"),
      std::string::npos);
  const std::string bad_number = with("NumMFs=2", "NumMFs=2x");
  EXPECT_NE(bad_number.find("in.fis:17:8: '2x' is not a number"), std::string::npos) << bad_number;
  EXPECT_NE(with("'linear',[", "'trapmf',[").find("output membership function type 'trapmf'"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] { ReadFis("/nonexistent.fis"); }).find("/nonexistent.fis:0:0: cannot open"),
            std::string::npos);
}

// Issue 16: "expected an integer, found 1000000000" did not say what was allowed.
TEST(AnfisFis, CountsOutOfBoundsSayTheBound) {
  const std::string base = FormatFis(SomeModels()[0]);
  auto with = [&](const std::string& from, const std::string& to) {
    std::string s = base;
    s.replace(s.find(from), from.size(), to);
    return ErrorOf([&] { ParseFis(s, "in.fis"); });
  };
  const std::string inputs = base.substr(base.find("NumInputs="), 11);
  std::string e = with(inputs, "NumInputs=1000000000");
  EXPECT_NE(e.find("NumInputs must be an integer in 1..1000, got 1000000000"), std::string::npos)
      << e;
  e = with(inputs, "NumInputs=1.5");
  EXPECT_NE(e.find("NumInputs must be an integer in 1..1000, got 1.5"), std::string::npos) << e;
  e = with("NumMFs=2", "NumMFs=0");
  EXPECT_NE(e.find("in.fis:17:8: NumMFs must be an integer in 1..100000, got 0"), std::string::npos)
      << e;
}

// Issue 16: older toolbox files pad MF parameters with zeros; MATLAB reads the first ones.
TEST(AnfisFis, ZeroPaddedMfParametersImportWithAWarning) {
  const std::string text =
      "[System]\nName='t'\nType='sugeno'\nNumInputs=1\nNumOutputs=1\nNumRules=2\n\n"
      "[Input1]\nName='a'\nRange=[0 1]\nNumMFs=2\nMF1='a1':'gbellmf',[0.5 2 0.2 0]\n"
      "MF2='a2':'gaussmf',[0.3 0.8 0 0]\n\n"
      "[Output1]\nName='y'\nRange=[0 1]\nNumMFs=2\nMF1='c':'constant',[0.25]\n"
      "MF2='d':'constant',[0.75]\n\n"
      "[Rules]\n1, 1 (1) : 1\n2, 2 (1) : 1\n";
  std::vector<std::string> warnings;
  const Model m = ParseFis(text, "old.fis", &warnings);
  ASSERT_EQ(warnings.size(), 2u);
  EXPECT_NE(warnings[0].find("old.fis:12:5: gbellmf takes 3 parameters, found 4; the surplus "
                             "zeros are ignored"),
            std::string::npos)
      << warnings[0];
  const std::string unpadded = [&] {
    std::string s = text;
    s.replace(s.find("0.2 0]"), 6, "0.2]");
    s.replace(s.find("0.8 0 0]"), 8, "0.8]");
    return s;
  }();
  EXPECT_EQ(FormatFis(m), FormatFis(ParseFis(unpadded, "new.fis")));
  // A surplus value that is not zero may mean something: still an error.
  std::string nonzero = text;
  nonzero.replace(nonzero.find("0.2 0]"), 6, "0.2 1]");
  const std::string e = ErrorOf([&] { ParseFis(nonzero, "old.fis"); });
  EXPECT_NE(e.find("gbellmf takes 3 parameters, found 4 (only surplus zeros"), std::string::npos)
      << e;
}

// Issue 16: a 50 MB value gave a 52 MB error line.
TEST(AnfisFis, ErrorsQuoteAShortExcerptOfHugeValues) {
  const std::string base = FormatFis(SomeModels()[0]);
  const std::string huge(1 << 20, 'q');
  auto with = [&](const std::string& from, const std::string& to) {
    std::string s = base;
    s.replace(s.find(from), from.size(), to);
    return ErrorOf([&] { ParseFis(s, "in.fis"); });
  };
  for (const std::string& e :
       {with("NumMFs=2", "NumMFs=" + huge), with("'gbellmf'", "'" + huge + "'"),
        with("Type='sugeno'", "Type='" + huge + "'"), with("NumMFs=2", "NumMFs=2 " + huge),
        with("AndMethod='prod'", "AndMethod='" + huge + "'"),
        with("[Rules]", "[" + huge + "]\n[" + huge + "]\n[Rules]")}) {
    EXPECT_LT(e.size(), 300u) << e.substr(0, 300);
    EXPECT_NE(e.find("in.fis:"), std::string::npos) << e.substr(0, 300);
  }
  std::string nul = base;
  nul.replace(nul.find("NumMFs=2"), 8, std::string("NumMFs=\0", 8));
  EXPECT_NE(ErrorOf([&] { ParseFis(nul, "in.fis"); }).find("in.fis:17:8: a NUL byte"),
            std::string::npos);
  const std::string json = ErrorOf([&] { ModelFromJson("[\"" + huge + "\x01\"]", "m.json"); });
  EXPECT_LT(json.size(), 300u) << json.substr(0, 300);
  const std::string format =
      ErrorOf([&] { ModelFromJson("{\"format\": \"" + huge + "\"}", "m.json"); });
  EXPECT_LT(format.size(), 300u) << format.substr(0, 300);
}

TEST(AnfisFis, ConstantOutputsAndDontCareImport) {
  const std::string text =
      "[System]\nName='t'\nType='sugeno'\nNumInputs=2\nNumOutputs=1\nNumRules=2\n"
      "AndMethod='prod'\nDefuzzMethod='wtaver'\n\n"
      "[Input1]\nName='a'\nRange=[0 1]\nNumMFs=1\nMF1='a1':'gaussmf',[0.3 0.2]\n\n"
      "[Input2]\nName='b'\nRange=[0 1]\nNumMFs=1\nMF1='b1':'gbellmf',[0.5 2 0.7]\n\n"
      "[Output1]\nName='y'\nRange=[0 1]\nNumMFs=2\nMF1='c':'constant',[0.25]\nMF2='l':'linear',[1 "
      "2 3]\n\n"
      "[Rules]\n1 0, 1 (1) : 1\n1 1, 2 (1) : 1\n";
  const Model m = ParseFis(text, "t.fis");
  EXPECT_EQ(m.order(), Order::kFirst);  // a linear output makes the model first order
  Workspace ws(m);
  const double w1 = Gauss(0.4, 0.3, 0.2);
  const double w2 = Gauss(0.4, 0.3, 0.2) * Gbell(0.9, 0.5, 2, 0.7);
  EXPECT_NEAR(m.Evaluate(std::vector<double>{0.4, 0.9}, &ws),
              (w1 * 0.25 + w2 * (0.4 + 1.8 + 3)) / (w1 + w2), 1e-14);
}

TEST(AnfisData, BadRowsNameFileLineAndColumn) {
  const fs::path dir = TempDir();
  WriteText(dir / "nan.dat", "1 2 3\n4 nan 6\n");
  EXPECT_NE(ErrorOf([&] {
              LoadDataset(dir / "nan.dat");
            }).find("nan.dat:2:3: 'nan' is not a finite number"),
            std::string::npos);
  WriteText(dir / "inf.dat", "1,2,3\n4,5,inf\n");
  EXPECT_NE(ErrorOf([&] { LoadDataset(dir / "inf.dat"); }).find("inf.dat:2:5:"), std::string::npos);
  WriteText(dir / "short.dat", "1 2 3\n4 5\n");
  EXPECT_NE(
      ErrorOf([&] { LoadDataset(dir / "short.dat"); }).find("short.dat:2:4: row has 2 columns"),
      std::string::npos);
  WriteText(dir / "one.dat", "1\n2\n");
  EXPECT_NE(ErrorOf([&] {
              LoadDataset(dir / "one.dat");
            }).find("one.dat:1:2: row has 1 columns, expected at least 2"),
            std::string::npos);
  WriteText(dir / "ok.dat", "% comment\n1\t2, 3\n\n4 5 6\n");
  const Dataset d = LoadDataset(dir / "ok.dat");
  EXPECT_EQ(d.num_samples(), 2);
  EXPECT_EQ(d.num_inputs(), 2);
  EXPECT_EQ(d.output(1), 6.0);
  EXPECT_EQ(d.source_line(1), 4);
  EXPECT_NE(ErrorOf([&] { LoadDataset(dir / "ok.dat", 4); }).find("expected 5"), std::string::npos);
  fs::remove_all(dir);
}

TEST(AnfisData, SplitsAreDisjointAndDeterministic) {
  Dataset d(1, "d");
  for (int i = 0; i < 100; ++i) d.Add(std::vector<double>{1.0 * i}, 1.0 * i);
  const auto [train, check] = SplitDataset(d, 0.25, SplitMode::kRandom, 7);
  EXPECT_EQ(train.num_samples(), 75);
  EXPECT_EQ(check.num_samples(), 25);
  std::vector<int> seen(100, 0);
  for (const Dataset* p : {&train, &check}) {
    for (int s = 0; s < p->num_samples(); ++s) ++seen[static_cast<std::size_t>(p->output(s))];
  }
  for (int v : seen) EXPECT_EQ(v, 1);
  EXPECT_EQ(SplitDataset(d, 0.25, SplitMode::kRandom, 7).second.Hash(), check.Hash());
  EXPECT_NE(SplitDataset(d, 0.25, SplitMode::kRandom, 8).second.Hash(), check.Hash());
  const auto tail = SplitDataset(d, 0.1, SplitMode::kTail).second;
  EXPECT_EQ(tail.output(0), 90.0);
  EXPECT_THROW(SplitDataset(d, 1.5), AnfisError);
  EXPECT_THROW(Dataset(std::vector<double>{1, 2, NAN}, std::vector<double>{1, 2, 3}, 1),
               AnfisError);
}

}  // namespace
}  // namespace cubreach::anfis
