#pragma once

/// @file
/// The layout of the shared-memory stereo frame ring (docs/shm-camera.md): one POSIX
/// shared-memory object `/NAME` written by one ShmFramePublisher and read by any number of
/// ShmStereoCamera. Both sides are on one machine, so the layout is in native byte order.
///
///   [RingHeader][Slot 0][Slot 1]...[Slot N-1]
///   Slot = [SlotHeader][left image][right image], each part 64-byte aligned.
///
/// Every slot is a seqlock: the writer makes `lock` odd, writes, makes it even; a reader that
/// sees the same even `lock` before and after its copy has a whole pair. `latest` names the
/// newest complete pair, written only after its slot's lock went even.

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

#include "hal/stereo_camera.h"

namespace cubreach::shm_camera {

/// "CUBRRING" in memory: the header's first 8 bytes, written last when the ring is created.
inline constexpr std::uint64_t kRingMagic = 0x474E495252425543ULL;
inline constexpr std::uint32_t kRingVersion = 1;
/// OpenCV's CV_8UC3 (8-bit BGR), the only image type a StereoFrame carries.
inline constexpr std::int32_t kTypeBgr8 = 16;
inline constexpr std::uint32_t kRingOpen = 1;    ///< the writer publishes
inline constexpr std::uint32_t kRingClosed = 2;  ///< the writer closed it (it is unlinked too)

/// One eye's intrinsics in a fixed layout (hal::CameraIntrinsics).
struct RingIntrinsics {
  std::int32_t width;
  std::int32_t height;
  double fx, fy, cx, cy;
  double distortion[5];
};

struct alignas(64) RingHeader {
  std::atomic<std::uint64_t>
      magic;  ///< kRingMagic once the rest of the header is in place (release)
  std::uint32_t version;
  std::uint32_t header_bytes;  ///< sizeof(RingHeader)
  std::uint64_t total_bytes;   ///< the object's size
  std::int32_t width;
  std::int32_t height;
  std::int32_t image_type;  ///< kTypeBgr8
  std::uint32_t row_bytes;  ///< width * 3: images are stored without padding
  std::uint64_t image_bytes;
  std::uint32_t num_slots;
  std::uint32_t reserved0;
  std::uint64_t slot_bytes;      ///< stride between slots
  std::uint64_t slots_offset;    ///< of slot 0 from the header's start
  RingIntrinsics intrinsics[2];  ///< left, right
  std::int32_t writer_pid;
  std::uint32_t reserved1;
  std::uint64_t writer_id;  ///< random per publisher: a restarted writer has another
  /// CLOCK_MONOTONIC of the writer's last sign of life (at least every heartbeat period).
  std::atomic<std::int64_t> heartbeat_ns;
  std::atomic<std::uint64_t> latest;  ///< sequence of the newest complete pair; 0 = none yet
  std::atomic<std::uint32_t> state;   ///< kRingOpen, kRingClosed
};

struct alignas(64) SlotHeader {
  std::atomic<std::uint64_t> lock;  ///< seqlock: odd while the writer writes the slot
  std::uint64_t sequence;           ///< the pair's sequence (1, 2, ...)
  std::int64_t left_capture_ns;     ///< on the robot's clock (the simulated time)
  std::int64_t right_capture_ns;
};

static_assert(std::atomic<std::int64_t>::is_always_lock_free);
static_assert(std::atomic<std::uint64_t>::is_always_lock_free);
static_assert(std::atomic<std::uint32_t>::is_always_lock_free);

/// The ring's shape, decided by the writer.
struct RingGeometry {
  int width{320};
  int height{240};
  int num_slots{4};
  hal::CameraIntrinsics left{};
  hal::CameraIntrinsics right{};
};

inline constexpr std::uint64_t AlignUp64(std::uint64_t n) {
  return (n + 63) & ~std::uint64_t{63};
}
inline std::uint64_t ImageBytes(const RingGeometry& g) {
  return static_cast<std::uint64_t>(g.width) * 3 * static_cast<std::uint64_t>(g.height);
}
inline std::uint64_t SlotBytes(const RingGeometry& g) {
  return AlignUp64(sizeof(SlotHeader)) + 2 * AlignUp64(ImageBytes(g));
}
inline std::uint64_t RingBytes(const RingGeometry& g) {
  return AlignUp64(sizeof(RingHeader)) + static_cast<std::uint64_t>(g.num_slots) * SlotBytes(g);
}

/// Why a mapped object of `mapped_bytes` is not a usable ring (nullopt when it is one).
/// The magic is read with acquire, so a header found valid is complete.
std::optional<std::string> CheckHeader(const RingHeader& header, std::uint64_t mapped_bytes);

/// The geometry a valid header describes.
RingGeometry GeometryOf(const RingHeader& header);

/// Why `name` cannot name a shared-memory object ("/NAME": one leading slash, no other,
/// 2..255 characters), nullopt when it can.
std::optional<std::string> CheckName(const std::string& name);

hal::CameraIntrinsics FromRing(const RingIntrinsics& r);
RingIntrinsics ToRing(const hal::CameraIntrinsics& c);
bool SameGeometry(const RingGeometry& a, const RingGeometry& b);

}  // namespace cubreach::shm_camera
