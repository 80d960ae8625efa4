#include "drivers/shm_camera/shm_stereo_camera.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <stdexcept>
#include <thread>

#include <fmt/format.h>
#include <opencv2/core.hpp>

#include "hal/backend_registry.h"
#include "rt/clock.h"

namespace cubreach::shm_camera {

namespace {
// Frames come at tens of Hz: polling `latest` this often costs little and answers within
// half a millisecond (a futex would need the writer to wake every reader).
constexpr auto kPoll = std::chrono::microseconds(500);
constexpr std::int64_t kCheckEveryNs = 20'000'000;  // the writer's pid and the name
}  // namespace

bool ShmStereoCamera::Map(const std::string& name, Mapping* out, std::string* why) {
  const int fd = ::shm_open(name.c_str(), O_RDONLY, 0);
  if (fd < 0) {
    *why = errno == ENOENT ? fmt::format("{} does not exist (is the simulator publishing?)", name)
                           : fmt::format("shm_open({}): {}", name, std::strerror(errno));
    return false;
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    *why = fmt::format("fstat({}): {}", name, std::strerror(errno));
    ::close(fd);
    return false;
  }
  const auto bytes = static_cast<std::size_t>(st.st_size);
  if (bytes < sizeof(RingHeader)) {
    *why = fmt::format("{}: {}", name, *CheckHeader(RingHeader{}, bytes));
    ::close(fd);
    return false;
  }
  void* p = ::mmap(nullptr, bytes, PROT_READ, MAP_SHARED, fd, 0);
  ::close(fd);
  if (p == MAP_FAILED) {
    *why = fmt::format("mmap({}): {}", name, std::strerror(errno));
    return false;
  }
  Mapping m{static_cast<std::uint8_t*>(p), bytes, st.st_ino};
  if (auto problem = CheckHeader(*m.header(), bytes)) {
    *why = fmt::format("{}: {}", name, *problem);
    Unmap(&m);
    return false;
  }
  *out = m;
  return true;
}

void ShmStereoCamera::Unmap(Mapping* m) {
  if (m->base != nullptr) ::munmap(m->base, m->bytes);
  *m = Mapping{};
}

ShmStereoCamera::ShmStereoCamera(const ShmCameraOptions& options) : options_(options) {
  if (auto problem = CheckName(options.name)) throw std::invalid_argument(*problem);
  const std::int64_t deadline =
      rt::MonotonicNanos() + static_cast<std::int64_t>(options.open_timeout_s * 1e9);
  std::string why;
  while (!Map(options.name, &map_, &why)) {
    // Only a missing or half-made ring is waited for; a foreign object is refused at once.
    const bool may_come = why.find("does not exist") != std::string::npos ||
                          why.find("not initialised") != std::string::npos ||
                          why.find("smaller than") != std::string::npos;
    if (!may_come || rt::MonotonicNanos() >= deadline) {
      throw std::runtime_error(fmt::format("shm camera: {}", why));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  geometry_ = GeometryOf(*map_.header());
  writer_id_ = map_.header()->writer_id;
}

ShmStereoCamera::~ShmStereoCamera() {
  Unmap(&map_);
}

hal::CameraIntrinsics ShmStereoCamera::intrinsics(hal::Eye eye) const {
  return eye == hal::Eye::kLeft ? geometry_.left : geometry_.right;
}

bool ShmStereoCamera::TryCopy(std::uint64_t latest, hal::StereoFrame* frame) {
  const RingHeader& h = *map_.header();
  const std::uint8_t* s = map_.base + h.slots_offset + (latest % h.num_slots) * h.slot_bytes;
  const auto* slot = reinterpret_cast<const SlotHeader*>(s);
  const std::uint64_t before = slot->lock.load(std::memory_order_acquire);
  if ((before & 1) != 0) return false;  // being written
  const std::uint64_t sequence = slot->sequence;
  const std::int64_t left_ns = slot->left_capture_ns;
  const std::int64_t right_ns = slot->right_capture_ns;
  const std::uint8_t* left = s + AlignUp64(sizeof(SlotHeader));
  const std::uint8_t* right = left + AlignUp64(h.image_bytes);
  frame->left.create(h.height, h.width, CV_8UC3);  // reused when already of that shape
  frame->right.create(h.height, h.width, CV_8UC3);
  cv::Mat(h.height, h.width, CV_8UC3, const_cast<std::uint8_t*>(left)).copyTo(frame->left);
  cv::Mat(h.height, h.width, CV_8UC3, const_cast<std::uint8_t*>(right)).copyTo(frame->right);
  std::atomic_thread_fence(std::memory_order_acquire);  // the copy before the second look
  if (slot->lock.load(std::memory_order_relaxed) != before) return false;  // torn: again
  if (sequence == 0 || sequence + offset_ <= frame->sequence) return false;
  frame->sequence = sequence + offset_;
  frame->left_capture_ns = left_ns;
  frame->right_capture_ns = right_ns;
  last_returned_ = frame->sequence;
  return true;
}

bool ShmStereoCamera::CheckWriter() {
  const RingHeader& h = *map_.header();
  std::string gone;
  if (h.state.load(std::memory_order_acquire) == kRingClosed) {
    gone = fmt::format("the writer (pid {}) closed {}", h.writer_pid, options_.name);
  } else if (::kill(h.writer_pid, 0) != 0 && errno == ESRCH) {
    gone = fmt::format("the writer of {} (pid {}) is gone", options_.name, h.writer_pid);
  } else {
    const std::int64_t age = rt::MonotonicNanos() - h.heartbeat_ns.load(std::memory_order_acquire);
    if (age > static_cast<std::int64_t>(options_.writer_timeout_s * 1e9)) {
      gone = fmt::format("the writer of {} (pid {}) gave no sign of life for {:.3f} s",
                         options_.name, h.writer_pid, static_cast<double>(age) * 1e-9);
    }
  }
  // Has the name been given to another object (a restarted writer)?
  Mapping fresh;
  std::string why;
  const bool mapped = Map(options_.name, &fresh, &why);
  if (mapped && fresh.inode == map_.inode) {
    Unmap(&fresh);
  } else if (mapped) {
    const RingGeometry g = GeometryOf(*fresh.header());
    if (!SameGeometry(g, geometry_)) {
      error_ = fmt::format(
          "{} was restarted by pid {} with another geometry ({}x{}, fx {}; was "
          "{}x{}, fx {})",
          options_.name, fresh.header()->writer_pid, g.width, g.height, g.left.fx, geometry_.width,
          geometry_.height, geometry_.left.fx);
      Unmap(&fresh);
      return false;
    }
    Unmap(&map_);
    map_ = fresh;
    writer_id_ = map_.header()->writer_id;
    offset_ = last_returned_;  // the new writer counts from 1 again
    return true;
  } else if (gone.empty()) {
    gone = fmt::format("{} is gone ({})", options_.name, why);
  }
  if (gone.empty()) return true;
  error_ = gone;
  return false;
}

hal::Status ShmStereoCamera::Grab(hal::StereoFrame* frame, std::int64_t timeout_ns) {
  const std::int64_t deadline = rt::MonotonicNanos() + std::max<std::int64_t>(timeout_ns, 0);
  int torn = 0;
  while (true) {
    const std::uint64_t latest = map_.header()->latest.load(std::memory_order_acquire);
    if (latest != 0 && latest + offset_ > frame->sequence) {
      if (TryCopy(latest, frame)) {
        error_.clear();
        return hal::Status::kOk;
      }
      // Torn or overtaken by the writer: the newest one again at once, a few times.
      if (++torn < 8) continue;
    }
    const std::int64_t now = rt::MonotonicNanos();
    if (now >= next_check_ns_) {
      next_check_ns_ = now + kCheckEveryNs;
      if (!CheckWriter()) {
        next_check_ns_ = 0;  // checked again at the next Grab: a fault lasts while it holds
        return hal::Status::kFault;
      }
      continue;  // a restarted writer may have a pair already
    }
    if (now >= deadline) return hal::Status::kTimeout;
    torn = 0;
    std::this_thread::sleep_for(kPoll);
  }
}

void RegisterBackend() {
  hal::Cameras().Register(hal::MakeEntry<hal::StereoCamera, ShmCameraOptions>(
      "shm",
      "Stereo pairs another process (cubreach sim --shm NAME) publishes into a POSIX "
      "shared-memory ring",
      [](const ShmCameraOptions& options) -> std::unique_ptr<hal::StereoCamera> {
        return std::make_unique<ShmStereoCamera>(options);
      }));
}

}  // namespace cubreach::shm_camera

namespace cubreach::config {
void Schema<shm_camera::ShmCameraOptions>::Describe(Fields<shm_camera::ShmCameraOptions>* f) {
  using O = shm_camera::ShmCameraOptions;
  f->Add("name", &O::name, "Shared-memory object the frames are published in ('/NAME')",
         NonEmpty{});
  f->Add("open_timeout_s", &O::open_timeout_s,
         "How long to wait at start for the writer to create the ring [s]", Range{0.0, 600.0});
  f->Add("writer_timeout_s", &O::writer_timeout_s,
         "A writer silent this long (no heartbeat) is taken for dead [s]", Range{0.05, 60.0});
  f->Validate([](const O& o) -> std::optional<Problem> {
    if (auto problem = shm_camera::CheckName(o.name)) return Problem{"name", *problem};
    return std::nullopt;
  });
}
}  // namespace cubreach::config
