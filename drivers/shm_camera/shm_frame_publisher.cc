#include "drivers/shm_camera/shm_frame_publisher.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <random>
#include <stdexcept>

#include <fmt/format.h>
#include <opencv2/core.hpp>

#include "rt/clock.h"

namespace cubreach::shm_camera {

namespace {

std::string Errno(const char* what) {
  return fmt::format("{}: {}", what, std::strerror(errno));
}

/// The pid of a writer that still runs and publishes into the existing `/name`, or 0.
pid_t LiveWriter(const std::string& name) {
  const int fd = ::shm_open(name.c_str(), O_RDONLY, 0);
  if (fd < 0) return 0;
  struct stat st {};
  pid_t pid = 0;
  if (::fstat(fd, &st) == 0 && static_cast<std::size_t>(st.st_size) >= sizeof(RingHeader)) {
    void* p = ::mmap(nullptr, sizeof(RingHeader), PROT_READ, MAP_SHARED, fd, 0);
    if (p != MAP_FAILED) {
      const auto* h = static_cast<const RingHeader*>(p);
      if (h->magic.load(std::memory_order_acquire) == kRingMagic &&
          h->state.load(std::memory_order_acquire) == kRingOpen && h->writer_pid > 0 &&
          h->writer_pid != ::getpid() && (::kill(h->writer_pid, 0) == 0 || errno == EPERM) &&
          rt::MonotonicNanos() - h->heartbeat_ns.load(std::memory_order_acquire) < 2'000'000'000) {
        pid = h->writer_pid;
      }
      ::munmap(p, sizeof(RingHeader));
    }
  }
  ::close(fd);
  return pid;
}

}  // namespace

ShmFramePublisher::ShmFramePublisher(const std::string& name, const RingGeometry& geometry,
                                     std::int64_t heartbeat_period_ns)
    : name_(name), geometry_(geometry), heartbeat_period_ns_(heartbeat_period_ns) {
  if (auto problem = CheckName(name)) throw std::invalid_argument(*problem);
  if (geometry.width <= 0 || geometry.height <= 0 || geometry.width > 16384 ||
      geometry.height > 16384 || geometry.num_slots < 2 || geometry.num_slots > 64) {
    throw std::invalid_argument(fmt::format("{}: a ring of {}x{} images in {} slots (2..64)", name,
                                            geometry.width, geometry.height, geometry.num_slots));
  }
  if (heartbeat_period_ns <= 0) throw std::invalid_argument("heartbeat period must be positive");
  if (const pid_t pid = LiveWriter(name)) {
    throw std::runtime_error(
        fmt::format("{} is being published by another running writer (pid {})", name, pid));
  }
  // A leftover of a dead writer: its readers keep their mapping and see the writer gone.
  ::shm_unlink(name.c_str());
  const int fd = ::shm_open(name.c_str(), O_CREAT | O_EXCL | O_RDWR, 0660);
  if (fd < 0) throw std::runtime_error(Errno(fmt::format("shm_open({})", name).c_str()));
  bytes_ = RingBytes(geometry);
  struct stat st {};
  if (::ftruncate(fd, static_cast<off_t>(bytes_)) != 0 || ::fstat(fd, &st) != 0) {
    const std::string error = Errno(fmt::format("sizing {} to {} bytes", name, bytes_).c_str());
    ::close(fd);
    ::shm_unlink(name.c_str());
    throw std::runtime_error(error);
  }
  inode_ = st.st_ino;
  void* p = ::mmap(nullptr, bytes_, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  ::close(fd);
  if (p == MAP_FAILED) {
    const std::string error = Errno(fmt::format("mmap({})", name).c_str());
    ::shm_unlink(name.c_str());
    throw std::runtime_error(error);
  }
  base_ = static_cast<std::uint8_t*>(p);
  // ftruncate zero-filled the object: every slot's lock starts even (0), `latest` at 0.
  header_ = new (base_) RingHeader{};
  header_->version = kRingVersion;
  header_->header_bytes = sizeof(RingHeader);
  header_->total_bytes = bytes_;
  header_->width = geometry.width;
  header_->height = geometry.height;
  header_->image_type = kTypeBgr8;
  header_->row_bytes = static_cast<std::uint32_t>(geometry.width) * 3;
  header_->image_bytes = ImageBytes(geometry);
  header_->num_slots = static_cast<std::uint32_t>(geometry.num_slots);
  header_->slot_bytes = SlotBytes(geometry);
  header_->slots_offset = AlignUp64(sizeof(RingHeader));
  header_->intrinsics[0] = ToRing(geometry.left);
  header_->intrinsics[1] = ToRing(geometry.right);
  header_->writer_pid = ::getpid();
  header_->writer_id = std::random_device{}() | (std::uint64_t{std::random_device{}()} << 32);
  for (int i = 0; i < geometry.num_slots; ++i) {
    new (slot(static_cast<std::uint64_t>(i))) SlotHeader{};
  }
  header_->heartbeat_ns.store(rt::MonotonicNanos(), std::memory_order_relaxed);
  header_->state.store(kRingOpen, std::memory_order_relaxed);
  header_->magic.store(kRingMagic, std::memory_order_release);  // last: the header is whole
  heartbeat_ = std::thread([this] { Beat(); });
}

ShmFramePublisher::~ShmFramePublisher() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  if (heartbeat_.joinable()) heartbeat_.join();
  header_->state.store(kRingClosed, std::memory_order_release);
  // Unlink only our own object: a newer writer may have replaced it under the same name.
  const int fd = ::shm_open(name_.c_str(), O_RDONLY, 0);
  if (fd >= 0) {
    struct stat st {};
    if (::fstat(fd, &st) == 0 && st.st_ino == inode_) ::shm_unlink(name_.c_str());
    ::close(fd);
  }
  ::munmap(base_, bytes_);
}

std::uint8_t* ShmFramePublisher::slot(std::uint64_t index) const {
  return base_ + header_->slots_offset + index * header_->slot_bytes;
}

void ShmFramePublisher::Beat() {
  std::unique_lock lock(mutex_);
  while (!stop_) {
    header_->heartbeat_ns.store(rt::MonotonicNanos(), std::memory_order_release);
    wake_.wait_for(lock, std::chrono::nanoseconds(heartbeat_period_ns_), [this] { return stop_; });
  }
}

std::uint64_t ShmFramePublisher::Publish(const hal::StereoFrame& frame) {
  for (const cv::Mat* image : {&frame.left, &frame.right}) {
    if (image->type() != CV_8UC3 || image->cols != geometry_.width ||
        image->rows != geometry_.height) {
      throw std::invalid_argument(
          fmt::format("{}: a {}x{} image of type {} does not fit the ring's {}x{} CV_8UC3", name_,
                      image->cols, image->rows, image->type(), geometry_.width, geometry_.height));
    }
  }
  const std::uint64_t sequence = sequence_ + 1;
  std::uint8_t* s = slot(sequence % static_cast<std::uint64_t>(geometry_.num_slots));
  auto* h = reinterpret_cast<SlotHeader*>(s);
  const std::uint64_t lock = h->lock.load(std::memory_order_relaxed);
  h->lock.store(lock + 1, std::memory_order_relaxed);
  std::atomic_thread_fence(std::memory_order_release);  // odd before any byte changes
  std::uint8_t* left = s + AlignUp64(sizeof(SlotHeader));
  std::uint8_t* right = left + AlignUp64(header_->image_bytes);
  cv::Mat left_view(geometry_.height, geometry_.width, CV_8UC3, left);
  cv::Mat right_view(geometry_.height, geometry_.width, CV_8UC3, right);
  frame.left.copyTo(left_view);  // same size and type: copies into the view's memory
  frame.right.copyTo(right_view);
  h->sequence = sequence;
  h->left_capture_ns = frame.left_capture_ns;
  h->right_capture_ns = frame.right_capture_ns;
  h->lock.store(lock + 2, std::memory_order_release);
  header_->latest.store(sequence, std::memory_order_release);
  header_->heartbeat_ns.store(rt::MonotonicNanos(), std::memory_order_release);
  sequence_ = sequence;
  return sequence;
}

}  // namespace cubreach::shm_camera
