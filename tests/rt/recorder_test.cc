// The per-cycle recorder: rows pushed are the rows read back, value for value; a full ring
// drops and counts; the table is under its .partial name until Stop renames it; the push
// never allocates; Stop waits for the loop's acknowledgement so no row is lost at the end.

#include "rt/recorder.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <thread>

#include "tests/support/allocation_counter.h"
#include "tests/support/temp_dir.h"
#include "tests/support/tsv.h"

namespace cubreach::rt {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

fs::path TempDir(const std::string& name) {
  return test_support::FreshTempDir("recorder", name);
}

std::vector<std::string> Names(int n) {
  std::vector<std::string> names;
  for (int i = 0; i < n; ++i) names.push_back("c" + std::to_string(i));
  return names;
}

// Values that do not print exactly in a fixed format: the table must keep them all.
std::array<double, 8> RowFor(int i) {
  std::array<double, 8> row{};
  row[0] = i;
  row[1] = i * 0.1;
  row[2] = std::sin(i) * 1e-7;
  row[3] = i % 7 == 0 ? kNaN : -1e300 / (i + 1);
  row[4] = 1.0 / 3.0 + i;
  row[5] = 99.0;  // beyond the five columns: not written
  return row;
}

bool SameValue(double a, double b) {
  return (std::isnan(a) && std::isnan(b)) || std::memcmp(&a, &b, sizeof(a)) == 0;
}

TEST(Recorder, RowsPushedAreTheRowsReadBackValueForValue) {
  const fs::path dir = TempDir("roundtrip");
  Recorder<8, 64> recorder;
  recorder.Start(dir / "t.tsv", Names(5));
  constexpr int kRows = 3000;
  int pushed = 0;
  while (pushed < kRows) {
    ASSERT_TRUE(recorder.active());
    // The test is its own loop: when the writer falls behind it waits (a real loop would drop).
    if (recorder.Push(RowFor(pushed))) {
      ++pushed;
    } else {
      std::this_thread::yield();
    }
  }
  const RecorderSummary summary = recorder.Stop();
  EXPECT_TRUE(summary.error.empty()) << summary.error;
  EXPECT_EQ(summary.pushed, static_cast<std::uint64_t>(kRows));
  EXPECT_EQ(summary.written, static_cast<std::uint64_t>(kRows));
  EXPECT_FALSE(fs::exists(PartialPath(dir / "t.tsv")));
  const test_support::Tsv t = test_support::ReadTsv(dir / "t.tsv");
  EXPECT_EQ(t.columns, Names(5));
  ASSERT_EQ(t.rows.size(), static_cast<std::size_t>(kRows));
  for (int i = 0; i < kRows; ++i) {
    const auto expected = RowFor(i);
    for (std::size_t c = 0; c < 5; ++c) {
      ASSERT_TRUE(SameValue(t.rows[static_cast<std::size_t>(i)][c], expected[c]))
          << "row " << i << " column " << c << ": " << t.rows[static_cast<std::size_t>(i)][c]
          << " != " << expected[c];
    }
  }
  ASSERT_EQ(summary.columns_with_data.size(), 5u);
  EXPECT_TRUE(summary.columns_with_data[3]);  // NaN in some rows, not in all
}

// The header's names are separated as the rows' values are: by tabs (a reader that splits
// on tabs only must find the same columns in both).
TEST(Recorder, TheHeaderIsTabSeparatedAsTheRowsAre) {
  const fs::path dir = TempDir("header");
  Recorder<8, 64> recorder;
  recorder.Start(dir / "t.tsv", Names(3));
  ASSERT_TRUE(recorder.active());
  ASSERT_TRUE(recorder.Push(RowFor(1)));
  ASSERT_TRUE(recorder.Stop(0ms).error.empty());  // the "loop" pushes no more
  std::ifstream in(dir / "t.tsv");
  std::string header, row;
  ASSERT_TRUE(std::getline(in, header));
  ASSERT_TRUE(std::getline(in, row));
  EXPECT_EQ(header, "# c0\tc1\tc2");
  EXPECT_EQ(std::count(row.begin(), row.end(), '\t'), 2);
}

TEST(Recorder, AFullRingDropsAndCountsWithoutWaiting) {
  const fs::path dir = TempDir("drops");
  RecorderOptions manual;
  manual.writer_thread = false;  // nothing drains but the test
  Recorder<4, 4> recorder;       // three rows fit
  recorder.Start(dir / "t.tsv", Names(2), manual);
  int accepted = 0;
  for (int i = 0; i < 10; ++i) {
    ASSERT_TRUE(recorder.active());
    accepted += recorder.Push({static_cast<double>(i), 0, 0, 0});
  }
  EXPECT_EQ(accepted, 3);
  EXPECT_EQ(recorder.status().dropped, 7u);
  EXPECT_EQ(recorder.status().pushed, 3u);
  EXPECT_EQ(recorder.Drain(), 3u);
  EXPECT_TRUE(recorder.Push({10, 0, 0, 0}));
  EXPECT_TRUE(recorder.Push({11, 0, 0, 0}));
  const RecorderSummary summary = recorder.Stop(0ms);
  EXPECT_EQ(summary.pushed, 5u);
  EXPECT_EQ(summary.dropped, 7u);
  EXPECT_EQ(summary.written, 5u);
  const test_support::Tsv t = test_support::ReadTsv(dir / "t.tsv");
  ASSERT_EQ(t.rows.size(), 5u);
  EXPECT_EQ(t.rows[2][0], 2.0);
  EXPECT_EQ(t.rows[3][0], 10.0);
  // The next recording counts from zero.
  recorder.Start(dir / "u.tsv", Names(2), manual);
  EXPECT_EQ(recorder.status().dropped, 0u);
  recorder.Stop(0ms);
}

// A second destination (the daemon's MCAP file) gets every row the table gets, in order, and
// is finished when the table is; a sink that throws fails the recording, as the table would.
class RowsKept final : public RowSink {
 public:
  explicit RowsKept(std::vector<std::array<double, 8>>* rows, bool* finished, bool fail = false)
      : rows_(rows), finished_(finished), fail_(fail) {}
  void Append(std::span<const double> row) override {
    if (fail_) throw std::runtime_error("sink: disk full");
    rows_->emplace_back();
    std::copy(row.begin(), row.end(), rows_->back().begin());
  }
  void Flush(bool) override {}
  void Finish() override { *finished_ = true; }

 private:
  std::vector<std::array<double, 8>>* rows_;
  bool* finished_;
  bool fail_;
};

TEST(Recorder, ASinkGetsEveryRowTheTableGetsAndIsFinishedWithIt) {
  const fs::path dir = TempDir("sink");
  std::vector<std::array<double, 8>> rows;
  bool finished = false;
  Recorder<8, 64> recorder;
  recorder.Start(dir / "t.tsv", Names(5), {}, std::make_unique<RowsKept>(&rows, &finished));
  for (int i = 0; i < 40; ++i) {
    ASSERT_TRUE(recorder.active());
    ASSERT_TRUE(recorder.Push(RowFor(i)));
    if (i % 10 == 0) std::this_thread::sleep_for(2ms);
  }
  const RecorderSummary summary = recorder.Stop();
  EXPECT_TRUE(summary.error.empty()) << summary.error;
  EXPECT_TRUE(finished);
  const test_support::Tsv t = test_support::ReadTsv(dir / "t.tsv");
  ASSERT_EQ(rows.size(), t.rows.size());
  ASSERT_EQ(rows.size(), 40u);
  for (std::size_t r = 0; r < rows.size(); ++r) {
    for (std::size_t c = 0; c < 5; ++c) {
      EXPECT_TRUE(SameValue(rows[r][c], t.rows[r][c])) << "row " << r << " column " << c;
    }
  }

  bool failed_finished = false;
  std::vector<std::array<double, 8>> none;
  recorder.Start(dir / "u.tsv", Names(5), {},
                 std::make_unique<RowsKept>(&none, &failed_finished, /*fail=*/true));
  ASSERT_TRUE(recorder.active());
  ASSERT_TRUE(recorder.Push(RowFor(0)));
  const RecorderSummary failed = recorder.Stop();
  EXPECT_EQ(failed.error, "sink: disk full");
  EXPECT_FALSE(failed_finished);
}

TEST(Recorder, RowsAreInThePartialFileWhileRecordingAndTheFinalNameOnlyAfterStop) {
  const fs::path dir = TempDir("partial");
  RecorderOptions manual;
  manual.writer_thread = false;
  manual.block_bytes = 1;  // every row written at once (as a crash would find them)
  Recorder<4, 16> recorder;
  recorder.Start(dir / "t.tsv", Names(3), manual);
  EXPECT_TRUE(recorder.recording());
  EXPECT_FALSE(fs::exists(dir / "t.tsv"));
  ASSERT_TRUE(fs::exists(PartialPath(dir / "t.tsv")));
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(recorder.active());
    ASSERT_TRUE(recorder.Push({static_cast<double>(i), 1, 2, 3}));
  }
  recorder.Drain();
  // Killed now, the recording would keep these four rows.
  EXPECT_EQ(test_support::ReadTsv(PartialPath(dir / "t.tsv")).rows.size(), 4u);
  EXPECT_FALSE(fs::exists(dir / "t.tsv"));
  const RecorderSummary summary = recorder.Stop(0ms);
  EXPECT_FALSE(recorder.recording());
  EXPECT_FALSE(fs::exists(PartialPath(dir / "t.tsv")));
  EXPECT_EQ(summary.path, dir / "t.tsv");
  EXPECT_EQ(test_support::ReadTsv(dir / "t.tsv").rows.size(), 4u);
  EXPECT_FALSE(recorder.active()) << "not recording any more";
}

TEST(Recorder, StopLosesNoRowTheLoopPushedBeforeItAcknowledged) {
  const fs::path dir = TempDir("handshake");
  Recorder<4, 1024> recorder;
  recorder.Start(dir / "t.tsv", Names(1));
  std::atomic<bool> quit{false};
  std::atomic<std::uint64_t> accepted{0};
  std::thread loop([&] {
    double n = 0;
    while (!quit.load()) {
      if (recorder.active() && recorder.Push({n++, 0, 0, 0})) accepted.fetch_add(1);
      std::this_thread::sleep_for(100us);
    }
  });
  const auto deadline = std::chrono::steady_clock::now() + 60s;
  while (recorder.status().written < 200 && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(1ms);
  }
  const RecorderSummary summary = recorder.Stop(60s);
  const std::uint64_t accepted_at_stop = accepted.load();
  std::this_thread::sleep_for(5ms);  // the loop keeps running: it must push nothing more
  quit = true;
  loop.join();
  EXPECT_GE(summary.written, 200u);
  EXPECT_EQ(summary.pushed, accepted_at_stop);
  EXPECT_EQ(accepted.load(), accepted_at_stop);
  EXPECT_EQ(summary.written, summary.pushed);
  EXPECT_EQ(test_support::ReadTsv(dir / "t.tsv").rows.size(), summary.pushed);
}

TEST(Recorder, PushNeverAllocates) {
  const fs::path dir = TempDir("alloc");
  Recorder<64, 256> recorder;
  recorder.Start(dir / "t.tsv", Names(64));  // with its writer thread running meanwhile
  std::array<double, 64> row{};
  ASSERT_TRUE(recorder.active());
  recorder.Push(row);  // first touches outside the count
  test_support::ResetCountedAllocations();
  test_support::CountAllocations(true);
  for (int i = 0; i < 2000; ++i) {
    if (recorder.active()) {
      row[0] = i;
      recorder.Push(row);
    }
  }
  test_support::CountAllocations(false);
  EXPECT_EQ(test_support::CountedAllocations(), 0);
  EXPECT_EQ(recorder.status().pushed + recorder.status().dropped, 2001u);
  recorder.Stop();
}

TEST(Recorder, RefusesASecondStartAndMoreColumnsThanARowHolds) {
  const fs::path dir = TempDir("refusals");
  Recorder<4, 16> recorder;
  EXPECT_THROW(recorder.Start(dir / "t.tsv", Names(5)), std::invalid_argument);
  EXPECT_FALSE(recorder.recording());
  EXPECT_THROW(recorder.Start(dir / "no-such-folder" / "t.tsv", Names(2)), std::system_error);
  recorder.Start(dir / "t.tsv", Names(2));
  EXPECT_THROW(recorder.Start(dir / "u.tsv", Names(2)), std::logic_error);
  recorder.Stop();
  EXPECT_TRUE(fs::exists(dir / "t.tsv"));
}

}  // namespace
}  // namespace cubreach::rt
