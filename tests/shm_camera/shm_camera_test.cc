// The shared-memory stereo frame ring: ShmFramePublisher writes, ShmStereoCamera reads, through
// real POSIX shared memory (two mappings of one object; writers in forked children where a
// writer must die or stall).

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <random>
#include <string>
#include <thread>

#include <opencv2/core.hpp>

#include "drivers/shm_camera/frame_ring.h"
#include "drivers/shm_camera/shm_frame_publisher.h"
#include "drivers/shm_camera/shm_stereo_camera.h"
#include "hal/backend_registry.h"
#include "rt/clock.h"

namespace cubreach::shm_camera {
namespace {

using namespace std::chrono_literals;
constexpr std::int64_t kMs = 1'000'000;

std::string UniqueName(const std::string& test) {
  return "/cubreach-test-" + std::to_string(::getpid()) + "-" + test;
}

RingGeometry SmallGeometry(int width = 64, int height = 48) {
  RingGeometry g;
  g.width = width;
  g.height = height;
  g.num_slots = 4;
  g.left = {width, height, 100.5, 101.5, 31.5, 23.5, {0.1, -0.2, 0.001, 0.002, 0.03}};
  g.right = {width, height, 102.5, 103.5, 32.5, 24.5, {-0.1, 0.2, 0.003, 0.004, -0.03}};
  return g;
}

hal::StereoFrame RandomPair(const RingGeometry& g, std::uint32_t seed, std::int64_t stamp) {
  cv::RNG rng(seed);
  hal::StereoFrame f;
  f.left.create(g.height, g.width, CV_8UC3);
  f.right.create(g.height, g.width, CV_8UC3);
  rng.fill(f.left, cv::RNG::UNIFORM, 0, 256);
  rng.fill(f.right, cv::RNG::UNIFORM, 0, 256);
  f.left_capture_ns = stamp;
  f.right_capture_ns = stamp + 7;
  return f;
}

bool SameImage(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

ShmCameraOptions Reader(const std::string& name) {
  ShmCameraOptions o;
  o.name = name;
  o.open_timeout_s = 1.0;
  o.writer_timeout_s = 0.2;
  return o;
}

TEST(ShmRing, RoundTripIsPixelExactWithSequenceStampsAndIntrinsics) {
  const std::string name = UniqueName("roundtrip");
  const RingGeometry g = SmallGeometry();
  ShmFramePublisher publisher(name, g);
  ShmStereoCamera camera(Reader(name));
  const hal::StereoFrame sent = RandomPair(g, 1, 123'456'789);
  EXPECT_EQ(publisher.Publish(sent), 1u);

  hal::StereoFrame got;
  ASSERT_EQ(camera.Grab(&got, 100 * kMs), hal::Status::kOk) << camera.last_error();
  EXPECT_EQ(got.sequence, 1u);
  EXPECT_EQ(got.left_capture_ns, 123'456'789);
  EXPECT_EQ(got.right_capture_ns, 123'456'796);
  EXPECT_TRUE(SameImage(got.left, sent.left));
  EXPECT_TRUE(SameImage(got.right, sent.right));
  EXPECT_FALSE(SameImage(got.left, got.right));  // the eyes are not swapped or shared

  const hal::CameraIntrinsics left = camera.intrinsics(hal::Eye::kLeft);
  const hal::CameraIntrinsics right = camera.intrinsics(hal::Eye::kRight);
  EXPECT_EQ(left.fx, 100.5);
  EXPECT_EQ(left.cy, 23.5);
  EXPECT_EQ(left.distortion, g.left.distortion);
  EXPECT_EQ(right.fy, 103.5);
  EXPECT_EQ(right.distortion, g.right.distortion);
  EXPECT_EQ(left.width, 64);

  // The next pair reuses the frame's buffers.
  const uchar* buffer = got.left.data;
  publisher.Publish(RandomPair(g, 2, 200));
  ASSERT_EQ(camera.Grab(&got, 100 * kMs), hal::Status::kOk);
  EXPECT_EQ(got.sequence, 2u);
  EXPECT_EQ(got.left.data, buffer);
}

TEST(ShmRing, TheNewestPairWinsAndNothingNewTimesOut) {
  const std::string name = UniqueName("newest");
  const RingGeometry g = SmallGeometry();
  ShmFramePublisher publisher(name, g);
  ShmStereoCamera camera(Reader(name));
  hal::StereoFrame last;
  for (std::uint32_t i = 1; i <= 6; ++i) {  // more than the ring's 4 slots
    last = RandomPair(g, i, 1000 * i);
    publisher.Publish(last);
  }
  hal::StereoFrame got;
  ASSERT_EQ(camera.Grab(&got, 100 * kMs), hal::Status::kOk);
  EXPECT_EQ(got.sequence, 6u);
  EXPECT_EQ(got.left_capture_ns, 6000);
  EXPECT_TRUE(SameImage(got.left, last.left));
  EXPECT_TRUE(SameImage(got.right, last.right));

  // Nothing newer than 6: a timeout, never before the time asked, the frame untouched; the
  // quickest of three waits not much after it (a busy machine may run the reader late).
  std::int64_t quickest_wait = INT64_MAX;
  for (int trial = 0; trial < 3; ++trial) {
    const std::int64_t t0 = rt::MonotonicNanos();
    EXPECT_EQ(camera.Grab(&got, 50 * kMs), hal::Status::kTimeout);
    const std::int64_t waited = rt::MonotonicNanos() - t0;
    EXPECT_GE(waited, 50 * kMs);
    quickest_wait = std::min(quickest_wait, waited);
  }
  EXPECT_LT(quickest_wait, 500 * kMs);
  EXPECT_EQ(got.sequence, 6u);
  EXPECT_EQ(camera.Grab(&got, 0), hal::Status::kTimeout);

  // A pair published while Grab waits is returned at once.
  std::thread later([&] {
    std::this_thread::sleep_for(30ms);
    publisher.Publish(RandomPair(g, 7, 7000));
  });
  EXPECT_EQ(camera.Grab(&got, 2000 * kMs), hal::Status::kOk);
  later.join();
  EXPECT_EQ(got.sequence, 7u);
}

// Every byte of pair n is n mod 251 and its stamps are n * 1000 (+1): a copy mixing two
// pairs, or an image with another pair's stamps, shows.
TEST(ShmRing, NeverATornPairUnderAConcurrentWriter) {
  const std::string name = UniqueName("torn");
  const RingGeometry g = SmallGeometry(320, 240);
  ShmFramePublisher publisher(name, g);
  ShmStereoCamera camera(Reader(name));
  std::atomic<bool> stop{false};
  std::thread writer([&] {
    hal::StereoFrame f;
    f.left.create(g.height, g.width, CV_8UC3);
    f.right.create(g.height, g.width, CV_8UC3);
    for (std::uint64_t n = 1; !stop.load(); ++n) {
      const auto v = static_cast<double>(n % 251);
      f.left.setTo(cv::Scalar::all(v));
      f.right.setTo(cv::Scalar::all(v));
      f.left_capture_ns = static_cast<std::int64_t>(n) * 1000;
      f.right_capture_ns = f.left_capture_ns + 1;
      publisher.Publish(f);
    }
  });
  hal::StereoFrame got;
  int grabs = 0, skipped = 0, bad = 0;
  std::uint64_t previous = 0;
  const auto end = std::chrono::steady_clock::now() + 1s;
  while (std::chrono::steady_clock::now() < end) {
    if (camera.Grab(&got, 100 * kMs) != hal::Status::kOk) continue;
    ++grabs;
    if (got.sequence > previous + 1) ++skipped;
    EXPECT_GT(got.sequence, previous);
    previous = got.sequence;
    const double expected = static_cast<double>(got.sequence % 251);
    double lo, hi, rlo, rhi;
    cv::minMaxLoc(got.left.reshape(1), &lo, &hi);
    cv::minMaxLoc(got.right.reshape(1), &rlo, &rhi);
    if (lo != expected || hi != expected || rlo != expected || rhi != expected ||
        got.left_capture_ns != static_cast<std::int64_t>(got.sequence) * 1000 ||
        got.right_capture_ns != got.left_capture_ns + 1) {
      ++bad;
    }
  }
  stop.store(true);
  writer.join();
  EXPECT_EQ(bad, 0) << "of " << grabs << " pairs";
  EXPECT_GT(grabs, 50);
  // The writer overwrote slots while the reader copied (else the test proves nothing).
  EXPECT_GT(publisher.published(), static_cast<std::uint64_t>(grabs));
  RecordProperty("grabs", grabs);
  RecordProperty("published", static_cast<int>(publisher.published()));
  std::printf("%d pairs grabbed whole of %llu published (%d times pairs were skipped)\n", grabs,
              static_cast<unsigned long long>(publisher.published()), skipped);
}

TEST(ShmRing, AClosedRingFaultsWithItsReason) {
  const std::string name = UniqueName("closed");
  const RingGeometry g = SmallGeometry();
  auto publisher = std::make_unique<ShmFramePublisher>(name, g);
  ShmStereoCamera camera(Reader(name));
  publisher->Publish(RandomPair(g, 1, 1));
  hal::StereoFrame got;
  ASSERT_EQ(camera.Grab(&got, 100 * kMs), hal::Status::kOk);
  publisher.reset();
  EXPECT_EQ(camera.Grab(&got, 100 * kMs), hal::Status::kFault);
  EXPECT_NE(camera.last_error().find("closed " + name), std::string::npos) << camera.last_error();
  EXPECT_EQ(::shm_open(name.c_str(), O_RDONLY, 0), -1) << "the closed ring was not unlinked";
  EXPECT_EQ(camera.Grab(&got, 0), hal::Status::kFault);  // and it stays so
}

/// A writer in a child process: publishes one pair when told to through a pipe.
struct ChildWriter {
  std::string name;
  pid_t pid{-1};
  int to_child{-1};
  int from_child{-1};

  ChildWriter(const std::string& ring, const RingGeometry& g) : name(ring) {
    int down[2], up[2];
    EXPECT_EQ(::pipe(down), 0);
    EXPECT_EQ(::pipe(up), 0);
    pid = ::fork();
    if (pid == 0) {
      ::close(down[1]);
      ::close(up[0]);
      int code = 0;
      {
        ShmFramePublisher publisher(name, g, 20 * kMs);
        char c = 'r';
        (void)!::write(up[1], &c, 1);
        std::uint32_t n = 0;
        while (::read(down[0], &c, 1) == 1) {
          ++n;
          publisher.Publish(RandomPair(g, n, n * 10));
          (void)!::write(up[1], &c, 1);
        }
      }
      ::_exit(code);
    }
    ::close(down[0]);
    ::close(up[1]);
    to_child = down[1];
    from_child = up[0];
    char c = 0;
    EXPECT_EQ(::read(from_child, &c, 1), 1);  // ready
  }
  void Publish() const {
    char c = 'p';
    EXPECT_EQ(::write(to_child, &c, 1), 1);
    EXPECT_EQ(::read(from_child, &c, 1), 1);
  }
  void Kill() {
    ::kill(pid, SIGKILL);
    int status = 0;
    ::waitpid(pid, &status, 0);
    pid = -1;
  }
  ~ChildWriter() {
    if (pid > 0) {
      Kill();
      ::shm_unlink(name.c_str());  // its leftover
    }
    ::close(to_child);
    ::close(from_child);
  }
};

TEST(ShmRing, AWriterKilledFaultsTheReaderAndItsLeftoverIsReplaced) {
  const std::string name = UniqueName("killed");
  const RingGeometry g = SmallGeometry();
  ChildWriter child(name, g);
  // While it runs, nobody else may publish under its name.
  try {
    ShmFramePublisher rival(name, g);
    ADD_FAILURE() << "a second writer was allowed";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(
        std::string(e.what()).find("another running writer (pid " + std::to_string(child.pid)),
        std::string::npos)
        << e.what();
  }
  ShmStereoCamera camera(Reader(name));
  child.Publish();
  hal::StereoFrame got;
  ASSERT_EQ(camera.Grab(&got, 100 * kMs), hal::Status::kOk);
  const pid_t pid = child.pid;
  child.Kill();
  EXPECT_EQ(camera.Grab(&got, 100 * kMs), hal::Status::kFault);
  EXPECT_NE(camera.last_error().find("(pid " + std::to_string(pid) + ") is gone"),
            std::string::npos)
      << camera.last_error();

  // A new writer of the same geometry replaces the dead one's leftover, and the reader
  // follows it with sequences that keep increasing.
  ShmFramePublisher restarted(name, g);
  restarted.Publish(RandomPair(g, 9, 90));
  const std::uint64_t before = got.sequence;
  ASSERT_EQ(camera.Grab(&got, 100 * kMs), hal::Status::kOk) << camera.last_error();
  EXPECT_GT(got.sequence, before);
  EXPECT_EQ(got.left_capture_ns, 90);
}

/// Each thread of `pid` with its state letter from /proc (R running, S sleeping, T stopped).
std::string ThreadStates(pid_t pid) {
  std::string out;
  const std::filesystem::path tasks = "/proc/" + std::to_string(pid) + "/task";
  std::error_code ec;
  for (const auto& task : std::filesystem::directory_iterator(tasks, ec)) {
    std::ifstream stat(task.path() / "stat");
    std::string line;
    std::getline(stat, line);
    const std::size_t close = line.rfind(')');  // the name may hold spaces
    if (close == std::string::npos || close + 2 >= line.size()) continue;
    out += task.path().filename().string() + ":" + line[close + 2] + " ";
  }
  return out.empty() ? "unknown (" + ec.message() + ")" : out;
}

TEST(ShmRing, AStalledWriterFaultsUntilItBeatsAgain) {
  const std::string name = UniqueName("stalled");
  const RingGeometry g = SmallGeometry();
  ChildWriter child(name, g);
  ShmStereoCamera camera(Reader(name));  // writer_timeout_s 0.2
  child.Publish();
  hal::StereoFrame got;
  ASSERT_EQ(camera.Grab(&got, 100 * kMs), hal::Status::kOk);
  ::kill(child.pid, SIGSTOP);  // its heartbeat thread stops too
  std::this_thread::sleep_for(300ms);
  EXPECT_EQ(camera.Grab(&got, 50 * kMs), hal::Status::kFault);
  EXPECT_NE(camera.last_error().find("gave no sign of life for"), std::string::npos)
      << camera.last_error();
  // Resumed, its heartbeat comes back (as soon as the machine runs it): the camera then waits
  // for a pair again (a timeout) instead of faulting.
  ::kill(child.pid, SIGCONT);
  hal::Status resumed = hal::Status::kFault;
  for (const std::int64_t give_up = rt::MonotonicNanos() + 5000 * kMs;
       resumed == hal::Status::kFault && rt::MonotonicNanos() < give_up;) {
    resumed = camera.Grab(&got, 50 * kMs);
    if (resumed == hal::Status::kFault) std::this_thread::sleep_for(10ms);
  }
  // The child's scheduler state (R, S, T for stopped) says who held the heartbeat back.
  EXPECT_EQ(resumed, hal::Status::kTimeout)
      << camera.last_error() << "; the writer's threads: " << ThreadStates(child.pid);
  child.Publish();
  EXPECT_EQ(camera.Grab(&got, 100 * kMs), hal::Status::kOk);
  EXPECT_EQ(got.sequence, 2u);
}

TEST(ShmRing, AWriterRestartedWithAnotherGeometryFaults) {
  const std::string name = UniqueName("geometry");
  ShmFramePublisher first(name, SmallGeometry(64, 48));
  ShmStereoCamera camera(Reader(name));
  first.Publish(RandomPair(SmallGeometry(64, 48), 1, 1));
  hal::StereoFrame got;
  ASSERT_EQ(camera.Grab(&got, 100 * kMs), hal::Status::kOk);
  ShmFramePublisher second(name, SmallGeometry(80, 60));  // replaces the name
  EXPECT_EQ(camera.Grab(&got, 100 * kMs), hal::Status::kFault);
  EXPECT_NE(camera.last_error().find("restarted by pid " + std::to_string(::getpid()) +
                                     " with another geometry (80x60"),
            std::string::npos)
      << camera.last_error();
}

/// Writes `bytes` of `fill` into a new object `name`, with `header` at its start when given.
void MakeObject(const std::string& name, std::size_t bytes, const RingHeader* header) {
  ::shm_unlink(name.c_str());
  const int fd = ::shm_open(name.c_str(), O_CREAT | O_EXCL | O_RDWR, 0600);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(::ftruncate(fd, static_cast<off_t>(bytes)), 0);
  if (header != nullptr) {
    void* p = ::mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    ASSERT_NE(p, MAP_FAILED);
    std::memcpy(p, static_cast<const void*>(header), sizeof(RingHeader));
    ::munmap(p, bytes);
  }
  ::close(fd);
}

std::string OpenError(const std::string& name, double timeout_s = 0.05) {
  ShmCameraOptions o = Reader(name);
  o.open_timeout_s = timeout_s;
  try {
    ShmStereoCamera camera(o);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

/// What a publisher of `g` writes (a header holds atomics: filled in place, not returned).
void FillValidHeader(RingHeader* out, const RingGeometry& g) {
  RingHeader& h = *out;
  h.magic.store(kRingMagic);
  h.version = kRingVersion;
  h.header_bytes = sizeof(RingHeader);
  h.total_bytes = RingBytes(g);
  h.width = g.width;
  h.height = g.height;
  h.image_type = kTypeBgr8;
  h.row_bytes = static_cast<std::uint32_t>(g.width) * 3;
  h.image_bytes = ImageBytes(g);
  h.num_slots = static_cast<std::uint32_t>(g.num_slots);
  h.slot_bytes = SlotBytes(g);
  h.slots_offset = AlignUp64(sizeof(RingHeader));
  h.writer_pid = ::getpid();
  h.state.store(kRingOpen);
}

TEST(ShmRing, ABadHeaderIsRefusedWithItsReason) {
  const std::string name = UniqueName("bad");
  const RingGeometry g = SmallGeometry();

  EXPECT_NE(OpenError(name).find(name + " does not exist (is the simulator publishing?)"),
            std::string::npos);

  MakeObject(name, 16, nullptr);
  EXPECT_NE(OpenError(name).find("16 bytes, smaller than the"), std::string::npos)
      << OpenError(name);

  RingHeader h{};
  FillValidHeader(&h, g);
  h.magic.store(0x1122334455667788ULL);
  MakeObject(name, RingBytes(g), &h);
  const std::string foreign = OpenError(name, 5.0);  // refused at once, not waited for
  EXPECT_NE(foreign.find("not a cubreach frame ring (magic 0x1122334455667788"), std::string::npos)
      << foreign;

  FillValidHeader(&h, g);
  h.version = 99;
  MakeObject(name, RingBytes(g), &h);
  EXPECT_NE(OpenError(name).find("layout version 99, this reader knows version 1"),
            std::string::npos)
      << OpenError(name);

  FillValidHeader(&h, g);
  h.image_type = 0;  // CV_8UC1
  MakeObject(name, RingBytes(g), &h);
  EXPECT_NE(OpenError(name).find("image type 0, expected 16 (CV_8UC3, BGR)"), std::string::npos)
      << OpenError(name);

  FillValidHeader(&h, g);
  h.slot_bytes += 8;
  MakeObject(name, RingBytes(g), &h);
  EXPECT_NE(OpenError(name).find("inconsistent sizes for 64x48 with 4 slots"), std::string::npos)
      << OpenError(name);

  FillValidHeader(&h, g);
  MakeObject(name, RingBytes(g) - 64, &h);
  EXPECT_NE(OpenError(name).find("its header says"), std::string::npos) << OpenError(name);

  // The same header in an object of the right size is a ring.
  MakeObject(name, RingBytes(g), &h);
  EXPECT_EQ(OpenError(name), "");
  ::shm_unlink(name.c_str());
}

TEST(ShmRing, BadNamesAndImagesAreRefused) {
  EXPECT_THROW(ShmFramePublisher("no-slash", SmallGeometry()), std::invalid_argument);
  EXPECT_THROW(ShmFramePublisher("/a/b", SmallGeometry()), std::invalid_argument);
  ShmCameraOptions o;
  o.name = "/";
  EXPECT_THROW(ShmStereoCamera{o}, std::invalid_argument);

  const std::string name = UniqueName("image");
  ShmFramePublisher publisher(name, SmallGeometry());
  hal::StereoFrame wrong = RandomPair(SmallGeometry(32, 24), 1, 1);
  try {
    publisher.Publish(wrong);
    ADD_FAILURE() << "a 32x24 pair was published into a 64x48 ring";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("a 32x24 image of type 16 does not fit the ring's 64x48"),
              std::string::npos)
        << e.what();
  }
  EXPECT_EQ(publisher.published(), 0u);
}

TEST(ShmRing, TheShmBackendIsRegisteredWithItsOptions) {
  RegisterBackend();
  ASSERT_TRUE(hal::Cameras().Has("shm"));
  hal::BackendSelection selection;
  selection.backend = "shm";
  selection.options.node = YAML::Load("{name: /cubreach-sim, writer_timeout_s: 0.3}");
  EXPECT_NE(hal::Cameras().Check(selection).find("writer_timeout_s: 0.3"), std::string::npos);
  selection.options.node = YAML::Load("{name: cubreach-sim}");
  try {
    hal::Cameras().Check(selection);
    ADD_FAILURE() << "a name without its slash was taken";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("must be '/NAME'"), std::string::npos) << e.what();
  }

  const std::string name = UniqueName("registry");
  const RingGeometry g = SmallGeometry();
  ShmFramePublisher publisher(name, g);
  publisher.Publish(RandomPair(g, 3, 33));
  selection.options.node = YAML::Load("{name: " + name + "}");
  std::unique_ptr<hal::StereoCamera> camera = hal::Cameras().Create(selection);
  hal::StereoFrame got;
  ASSERT_EQ(camera->Grab(&got, 100 * kMs), hal::Status::kOk);
  EXPECT_EQ(got.left_capture_ns, 33);
  EXPECT_EQ(camera->intrinsics(hal::Eye::kRight).fx, 102.5);
}

}  // namespace
}  // namespace cubreach::shm_camera
