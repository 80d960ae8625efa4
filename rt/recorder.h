#pragma once

/// @file
/// A per-cycle recorder: the real-time loop pushes one fixed-size row of numbers per cycle
/// into a lock-free SPSC ring (no allocation, lock, blocking or formatting); a writer thread
/// drains the ring into a table file that gnuplot and `cubreach report` read: a "# " header
/// line of tab-separated column names, then one tab-separated row per record (NaN for a
/// missing value).
///
/// While recording, the rows go to `PATH.partial`, written in blocks (at least every
/// `flush_interval`) and synced to disk every `sync_interval`: a crash loses at most the
/// block not yet written. Stop drains what is left, syncs, and renames `PATH.partial` to
/// `PATH`: a file under its final name is complete. When the ring is full a row is dropped
/// and counted; the loop never waits for the writer.

#include <array>
#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <span>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "rt/spsc_ring.h"

namespace cubreach::rt {

/// `path` with ".partial" appended: where a table is written until it is finished.
std::filesystem::path PartialPath(const std::filesystem::path& path);

/// The table file itself (not real-time: it formats and writes). Rows are formatted into a
/// buffer that Flush writes; values are written in their shortest exact form ("NaN" for NaN).
class TableFileWriter {
 public:
  /// Creates `PartialPath(path)` (which must not exist) and writes the header. Throws
  /// std::system_error naming the file on failure.
  TableFileWriter(std::filesystem::path path, std::span<const std::string> columns);
  TableFileWriter(const TableFileWriter&) = delete;
  TableFileWriter& operator=(const TableFileWriter&) = delete;
  /// Closes the file without finishing it: the rows written stay in the .partial file.
  ~TableFileWriter();

  /// Formats one row (its first `columns.size()` values) into the buffer.
  void Append(std::span<const double> row);
  /// Writes the buffer to the file; with `sync`, also flushes the file to disk.
  void Flush(bool sync);
  /// Flush(true), close, rename the .partial file to its final name, sync the folder.
  void Finish();

  std::size_t buffered_bytes() const { return buffer_.size(); }
  std::uint64_t rows() const { return rows_; }
  /// For each column, whether any row had a value other than NaN in it.
  const std::vector<bool>& columns_with_data() const { return has_data_; }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
  std::filesystem::path partial_;
  int fd_{-1};
  std::size_t num_columns_;
  std::string buffer_;
  std::uint64_t rows_{0};
  std::vector<bool> has_data_;
};

/// Another destination for the recorded rows (e.g. an MCAP file): the writer thread hands it
/// every row the table gets, in order, and flushes and finishes it with the table. Not
/// real-time. Its methods may throw; the recording then fails as for the table.
class RowSink {
 public:
  virtual ~RowSink() = default;
  virtual void Append(std::span<const double> row) = 0;
  virtual void Flush(bool sync) = 0;
  /// Completes the file under its final name.
  virtual void Finish() = 0;
};

struct RecorderOptions {
  std::size_t block_bytes{256 * 1024};            ///< written when this much is buffered
  std::chrono::milliseconds flush_interval{250};  ///< and at least this often
  std::chrono::milliseconds sync_interval{1000};  ///< synced to disk at most this often
  std::chrono::milliseconds poll_interval{5};     ///< the writer's pause when the ring is empty
  /// false: no writer thread; the caller drains the ring with Drain() (tests, tools).
  bool writer_thread{true};
};

/// What a recording did, from Stop() (or status() while it runs).
struct RecorderSummary {
  bool recording{false};
  std::filesystem::path path;           ///< the final name of the table
  std::uint64_t pushed{0};              ///< rows the loop queued
  std::uint64_t dropped{0};             ///< rows refused because the ring was full
  std::uint64_t written{0};             ///< rows formatted into the file
  std::vector<bool> columns_with_data;  ///< (Stop only)
  std::string error;                    ///< the writer's failure, if any (empty: none)
};

/// Non-template part of the recorder: the writer's side.
class RecorderBase {
 public:
  RecorderBase() = default;
  RecorderBase(const RecorderBase&) = delete;
  RecorderBase& operator=(const RecorderBase&) = delete;
  virtual ~RecorderBase();

  // --- real-time side (one thread) ---

  /// True while recording: then fill a row and Push it. Also acknowledges a Stop request
  /// (the rows pushed before are all in the ring). Real-time safe.
  bool active() {
    int s = state_.load(std::memory_order_acquire);
    if (s == kRecording) return true;
    if (s == kStopRequested)
      state_.compare_exchange_strong(s, kStopAcked, std::memory_order_acq_rel);
    return false;
  }

  // --- control side (any non-real-time thread; serialised by a mutex) ---

  /// Starts recording into `path` (PartialPath(path) until Stop) with these column names.
  /// Throws std::logic_error when already recording, std::invalid_argument for more columns
  /// than a row holds, std::system_error when the file cannot be created.
  /// `sink` (may be null) gets every row too.
  void Start(const std::filesystem::path& path, std::vector<std::string> columns,
             const RecorderOptions& options = {}, std::unique_ptr<RowSink> sink = nullptr);
  /// Stops: waits up to `producer_timeout` for the loop to acknowledge (a loop that no longer
  /// runs is taken as having stopped pushing), writes the remaining rows and finishes the file.
  /// Does nothing but return the last summary when not recording.
  RecorderSummary Stop(
      std::chrono::milliseconds producer_timeout = std::chrono::milliseconds(2000));
  bool recording() const { return state_.load(std::memory_order_acquire) != kOff; }
  RecorderSummary status() const;

  /// Without a writer thread: writes the queued rows (the caller is then the ring's consumer).
  std::size_t Drain();

 protected:
  enum : int { kOff, kRecording, kStopRequested, kStopAcked };
  void CountPush(bool accepted) {
    std::atomic<std::uint64_t>& c = accepted ? pushed_ : dropped_;
    c.store(c.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
  }

 private:
  virtual std::size_t max_columns() const = 0;
  /// Pops one row (empty when the ring is empty); valid until the next call.
  virtual std::span<const double> Pop() = 0;
  virtual void DiscardQueued() = 0;
  void WriterLoop();
  std::size_t DrainLocked();
  void SetError(const std::string& message);

  std::atomic<int> state_{kOff};
  std::atomic<std::uint64_t> pushed_{0};
  std::atomic<std::uint64_t> dropped_{0};
  std::atomic<std::uint64_t> written_{0};
  std::atomic<bool> finish_{false};
  std::atomic<bool> failed_{false};

  mutable std::mutex control_mutex_;  // Start, Stop, status
  mutable std::mutex error_mutex_;
  std::string error_;
  RecorderOptions options_;
  std::unique_ptr<TableFileWriter> writer_;
  std::unique_ptr<RowSink> sink_;
  std::thread thread_;
  std::filesystem::path path_;
  RecorderSummary last_;
};

/// Rows of up to MaxColumns numbers; a ring of Capacity − 1 rows (Capacity a power of two).
/// Big: allocate it once, on the heap, before the loop starts.
template <std::size_t MaxColumns, std::size_t Capacity>
class Recorder final : public RecorderBase {
 public:
  using Row = std::array<double, MaxColumns>;
  static constexpr std::size_t kMaxColumns = MaxColumns;

  ~Recorder() override { Stop(std::chrono::milliseconds(0)); }

  /// Queues `row` (real-time side, after active() returned true). Returns false, counting a
  /// dropped row, when the ring is full. Never blocks or allocates.
  bool Push(const Row& row) {
    const bool accepted = ring_.TryPush(row);
    CountPush(accepted);
    return accepted;
  }

 private:
  std::size_t max_columns() const override { return MaxColumns; }
  std::span<const double> Pop() override {
    if (!ring_.TryPop(&scratch_)) return {};
    return scratch_;
  }
  void DiscardQueued() override {
    while (ring_.TryPop(&scratch_)) {
    }
  }

  SpscRing<Row, Capacity> ring_;
  Row scratch_{};  // the consumer's
};

}  // namespace cubreach::rt
