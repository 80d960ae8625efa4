#include "drivers/socketcan/recorder.h"

#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <system_error>

#include "drivers/socketcan/candump_log.h"
#include "rt/clock.h"

namespace cubreach::socketcan {

CandumpRecorder::CandumpRecorder(std::filesystem::path path, std::string iface)
    : path_(std::move(path)),
      partial_(path_.string() + ".part"),
      iface_(std::move(iface)),
      ring_(std::make_unique<rt::SpscRing<Frame, 16384>>()) {
  file_ = std::fopen(partial_.c_str(), "w");
  if (file_ == nullptr) {
    throw std::system_error(errno, std::generic_category(),
                            "cannot create the CAN log " + partial_.string());
  }
  writer_ = std::thread([this] { WriterLoop(); });
}

CandumpRecorder::~CandumpRecorder() {
  try {
    Close();
  } catch (...) {  // a destructor must not throw; Close() reported nothing we can act on here
  }
}

std::size_t CandumpRecorder::DrainOnce() {
  char line[kMaxCandumpLine + 2];
  std::size_t n = 0;
  Frame frame;
  while (ring_->TryPop(&frame)) {
    const std::size_t len = FormatCandumpLine(frame, iface_, line);
    line[len] = '\n';
    std::fwrite(line, 1, len + 1, file_);
    ++n;
  }
  if (n > 0) {
    std::fflush(file_);
    written_.fetch_add(n, std::memory_order_relaxed);
  }
  return n;
}

void CandumpRecorder::WriterLoop() {
  while (!stop_.load(std::memory_order_acquire)) {
    if (DrainOnce() == 0) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  DrainOnce();
}

void CandumpRecorder::Close() {
  if (closed_) return;
  closed_ = true;
  stop_.store(true, std::memory_order_release);
  if (writer_.joinable()) writer_.join();
  const bool ok = std::fflush(file_) == 0 && ::fsync(fileno(file_)) == 0;
  const int e = errno;
  std::fclose(file_);
  if (!ok) throw std::system_error(e, std::generic_category(), "cannot write " + partial_.string());
  std::error_code ec;
  std::filesystem::rename(partial_, path_, ec);
  if (ec) throw std::system_error(ec, "cannot rename " + partial_.string() + " to " + path_.string());
}

SendResult RecordingBus::Send(const Frame& frame) {
  const SendResult result = inner_->Send(frame);
  if (result != SendResult::kError) {
    Frame stamped = frame;
    stamped.stamp_ns = rt::RealtimeNanos();
    recorder_->Record(stamped);
  }
  return result;
}

BatchResult RecordingBus::SendBatch(std::span<const Frame> frames) {
  const BatchResult result = inner_->SendBatch(frames);
  const std::int64_t now = rt::RealtimeNanos();
  // Refused frames are not known individually; they are rare and counted by the inner bus.
  const std::size_t recorded = frames.size() - result.errors;
  for (std::size_t i = 0; i < recorded; ++i) {
    Frame stamped = frames[i];
    stamped.stamp_ns = now;
    recorder_->Record(stamped);
  }
  return result;
}

std::size_t RecordingBus::Receive(std::span<Frame> out) {
  const std::size_t n = inner_->Receive(out);
  for (std::size_t i = 0; i < n; ++i) recorder_->Record(out[i]);
  return n;
}

}  // namespace cubreach::socketcan
