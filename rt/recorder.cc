#include "rt/recorder.h"

#include <fcntl.h>
#include <pthread.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <iterator>
#include <system_error>

#include <fmt/format.h>

#include "core/atomic_file.h"

namespace cubreach::rt {

namespace fs = std::filesystem;

namespace {

[[noreturn]] void ThrowErrno(const std::string& what, const fs::path& path) {
  throw std::system_error(errno, std::generic_category(), what + " '" + path.string() + "'");
}

}  // namespace

fs::path PartialPath(const fs::path& path) {
  return fs::path(path.string() + ".partial");
}

TableFileWriter::TableFileWriter(fs::path path, std::span<const std::string> columns)
    : path_(std::move(path)),
      partial_(PartialPath(path_)),
      num_columns_(columns.size()),
      has_data_(columns.size(), false) {
  fd_ = ::open(partial_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd_ < 0) ThrowErrno("cannot create", partial_);
  // "# " and the names tab-separated, as the rows are (a reader splits both alike).
  buffer_ = "# ";
  for (std::size_t i = 0; i < columns.size(); ++i) {
    if (i > 0) buffer_ += '\t';
    buffer_ += columns[i];
  }
  buffer_ += '\n';
  try {
    Flush(true);
  } catch (...) {
    ::close(fd_);
    ::unlink(partial_.c_str());
    throw;
  }
}

TableFileWriter::~TableFileWriter() {
  if (fd_ >= 0) ::close(fd_);
}

void TableFileWriter::Append(std::span<const double> row) {
  auto out = std::back_inserter(buffer_);
  const std::size_t n = std::min(row.size(), num_columns_);
  for (std::size_t i = 0; i < n; ++i) {
    if (i > 0) buffer_ += '\t';
    const double v = row[i];
    if (std::isnan(v)) {
      buffer_ += "NaN";
    } else {
      has_data_[i] = true;
      fmt::format_to(out, "{}", v);  // the shortest form that reads back exactly
    }
  }
  buffer_ += '\n';
  ++rows_;
}

void TableFileWriter::Flush(bool sync) {
  if (fd_ < 0) throw std::logic_error("TableFileWriter: already finished");
  std::string_view data = buffer_;
  while (!data.empty()) {
    const ssize_t n = ::write(fd_, data.data(), data.size());
    if (n < 0) {
      if (errno == EINTR) continue;
      ThrowErrno("cannot write", partial_);
    }
    data.remove_prefix(static_cast<std::size_t>(n));
  }
  buffer_.clear();
  if (sync && ::fdatasync(fd_) != 0) ThrowErrno("cannot flush", partial_);
}

void TableFileWriter::Finish() {
  Flush(true);
  if (::fsync(fd_) != 0) ThrowErrno("cannot flush", partial_);
  const int fd = fd_;
  fd_ = -1;
  if (::close(fd) != 0) ThrowErrno("cannot close", partial_);
  if (::rename(partial_.c_str(), path_.c_str()) != 0) ThrowErrno("cannot rename", partial_);
  files::SyncFolder(path_.parent_path());
}

RecorderBase::~RecorderBase() {
  // The derived class stopped; a writer thread left here would use a destroyed ring.
  if (thread_.joinable()) std::terminate();
}

void RecorderBase::Start(const fs::path& path, std::vector<std::string> columns,
                         const RecorderOptions& options, std::unique_ptr<RowSink> sink) {
  std::lock_guard lock(control_mutex_);
  if (state_.load(std::memory_order_acquire) != kOff) {
    throw std::logic_error(fmt::format("already recording into '{}'", path_.string()));
  }
  if (columns.size() > max_columns()) {
    throw std::invalid_argument(
        fmt::format("{} columns, but a recorded row holds {}", columns.size(), max_columns()));
  }
  // A loop that was taken as stopped (Stop's timeout) may have queued a row late.
  DiscardQueued();
  writer_ = std::make_unique<TableFileWriter>(path, columns);
  sink_ = std::move(sink);
  path_ = path;
  options_ = options;
  pushed_.store(0, std::memory_order_relaxed);
  dropped_.store(0, std::memory_order_relaxed);
  written_.store(0, std::memory_order_relaxed);
  finish_.store(false, std::memory_order_relaxed);
  failed_.store(false, std::memory_order_relaxed);
  {
    std::lock_guard error_lock(error_mutex_);
    error_.clear();
  }
  if (options_.writer_thread) {
    thread_ = std::thread([this] {
      pthread_setname_np(pthread_self(), "rec-writer");  // for top -H, ps -L
      WriterLoop();
    });
  }
  state_.store(kRecording, std::memory_order_release);
}

void RecorderBase::SetError(const std::string& message) {
  std::lock_guard lock(error_mutex_);
  if (error_.empty()) error_ = message;
  failed_.store(true, std::memory_order_release);
}

std::size_t RecorderBase::DrainLocked() {
  if (failed_.load(std::memory_order_acquire) || !writer_) return 0;
  std::size_t n = 0;
  try {
    for (std::span<const double> row = Pop(); !row.empty(); row = Pop()) {
      writer_->Append(row);
      if (sink_) sink_->Append(row);
      ++n;
      if (writer_->buffered_bytes() >= options_.block_bytes) writer_->Flush(false);
    }
  } catch (const std::exception& e) {
    SetError(e.what());
  }
  written_.store(written_.load(std::memory_order_relaxed) + n, std::memory_order_relaxed);
  return n;
}

std::size_t RecorderBase::Drain() {
  if (options_.writer_thread) throw std::logic_error("Drain: the writer thread drains");
  return DrainLocked();
}

void RecorderBase::WriterLoop() {
  using Clock = std::chrono::steady_clock;
  Clock::time_point last_flush = Clock::now(), last_sync = last_flush;
  while (!finish_.load(std::memory_order_acquire)) {
    const std::size_t n = DrainLocked();
    const Clock::time_point now = Clock::now();
    if (!failed_.load(std::memory_order_acquire) && now - last_flush >= options_.flush_interval) {
      const bool sync = now - last_sync >= options_.sync_interval;
      try {
        writer_->Flush(sync);
        if (sink_) sink_->Flush(sync);
      } catch (const std::exception& e) {
        SetError(e.what());
      }
      last_flush = now;
      if (sync) last_sync = now;
    }
    if (n == 0) std::this_thread::sleep_for(options_.poll_interval);
  }
}

RecorderSummary RecorderBase::Stop(std::chrono::milliseconds producer_timeout) {
  std::lock_guard lock(control_mutex_);
  int s = state_.load(std::memory_order_acquire);
  if (s == kOff) return last_;
  if (s == kRecording) {
    state_.compare_exchange_strong(s, kStopRequested, std::memory_order_acq_rel);
  }
  const auto deadline = std::chrono::steady_clock::now() + producer_timeout;
  while (state_.load(std::memory_order_acquire) != kStopAcked &&
         std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  // No acknowledgement: the loop does not run (any more); it pushes nothing after this.
  state_.store(kStopAcked, std::memory_order_release);
  finish_.store(true, std::memory_order_release);
  if (thread_.joinable()) thread_.join();
  DrainLocked();
  RecorderSummary summary;
  if (!failed_.load(std::memory_order_acquire)) {
    try {
      writer_->Finish();
      if (sink_) sink_->Finish();
    } catch (const std::exception& e) {
      SetError(e.what());
    }
  }
  summary.recording = false;
  summary.path = path_;
  summary.pushed = pushed_.load(std::memory_order_relaxed);
  summary.dropped = dropped_.load(std::memory_order_relaxed);
  summary.written = written_.load(std::memory_order_relaxed);
  summary.columns_with_data = writer_->columns_with_data();
  {
    std::lock_guard error_lock(error_mutex_);
    summary.error = error_;
  }
  writer_.reset();
  sink_.reset();
  last_ = summary;
  state_.store(kOff, std::memory_order_release);
  return summary;
}

RecorderSummary RecorderBase::status() const {
  std::lock_guard lock(control_mutex_);
  if (state_.load(std::memory_order_acquire) == kOff) return last_;
  RecorderSummary s;
  s.recording = true;
  s.path = path_;
  s.pushed = pushed_.load(std::memory_order_relaxed);
  s.dropped = dropped_.load(std::memory_order_relaxed);
  s.written = written_.load(std::memory_order_relaxed);
  std::lock_guard error_lock(error_mutex_);
  s.error = error_;
  return s;
}

}  // namespace cubreach::rt
