#include "drivers/shm_camera/frame_ring.h"

#include <iterator>

#include <fmt/format.h>

namespace cubreach::shm_camera {

std::optional<std::string> CheckHeader(const RingHeader& h, std::uint64_t mapped_bytes) {
  if (mapped_bytes < sizeof(RingHeader)) {
    return fmt::format("{} bytes, smaller than the {}-byte header of a frame ring", mapped_bytes,
                       sizeof(RingHeader));
  }
  const std::uint64_t magic = h.magic.load(std::memory_order_acquire);
  if (magic == 0) return std::string("not initialised (no magic yet)");
  if (magic != kRingMagic) {
    return fmt::format("not a cubreach frame ring (magic {:#018x}, expected {:#018x})", magic,
                       kRingMagic);
  }
  if (h.version != kRingVersion) {
    return fmt::format("layout version {}, this reader knows version {}", h.version, kRingVersion);
  }
  if (h.header_bytes != sizeof(RingHeader)) {
    return fmt::format("header of {} bytes, expected {}", h.header_bytes, sizeof(RingHeader));
  }
  if (h.image_type != kTypeBgr8) {
    return fmt::format("image type {}, expected {} (CV_8UC3, BGR)", h.image_type, kTypeBgr8);
  }
  if (h.width <= 0 || h.height <= 0 || h.width > 16384 || h.height > 16384) {
    return fmt::format("image size {}x{} out of range", h.width, h.height);
  }
  if (h.num_slots < 2 || h.num_slots > 64) {
    return fmt::format("{} slots (2..64 expected)", h.num_slots);
  }
  RingGeometry g;
  g.width = h.width;
  g.height = h.height;
  g.num_slots = static_cast<int>(h.num_slots);
  if (h.row_bytes != static_cast<std::uint32_t>(h.width) * 3 || h.image_bytes != ImageBytes(g) ||
      h.slot_bytes != SlotBytes(g) || h.slots_offset != AlignUp64(sizeof(RingHeader)) ||
      h.total_bytes != RingBytes(g)) {
    return fmt::format(
        "inconsistent sizes for {}x{} with {} slots (row {}, image {}, slot {}, "
        "offset {}, total {})",
        h.width, h.height, h.num_slots, h.row_bytes, h.image_bytes, h.slot_bytes, h.slots_offset,
        h.total_bytes);
  }
  if (mapped_bytes < h.total_bytes) {
    return fmt::format("object of {} bytes, its header says {}", mapped_bytes, h.total_bytes);
  }
  return std::nullopt;
}

namespace {
// The ring's intrinsics and the HAL's have the same fields (the ring's are of fixed layout).
template <typename To, typename From>
To CopyIntrinsics(const From& from) {
  To to{};
  hal::CopyPinhole(from, &to);
  static_assert(sizeof(from.distortion) == sizeof(to.distortion));
  for (std::size_t i = 0; i < std::size(to.distortion); ++i) to.distortion[i] = from.distortion[i];
  return to;
}
}  // namespace

hal::CameraIntrinsics FromRing(const RingIntrinsics& r) {
  return CopyIntrinsics<hal::CameraIntrinsics>(r);
}

RingIntrinsics ToRing(const hal::CameraIntrinsics& c) {
  return CopyIntrinsics<RingIntrinsics>(c);
}

RingGeometry GeometryOf(const RingHeader& h) {
  RingGeometry g;
  g.width = h.width;
  g.height = h.height;
  g.num_slots = static_cast<int>(h.num_slots);
  g.left = FromRing(h.intrinsics[0]);
  g.right = FromRing(h.intrinsics[1]);
  return g;
}

namespace {
bool SameIntrinsics(const hal::CameraIntrinsics& a, const hal::CameraIntrinsics& b) {
  return a.width == b.width && a.height == b.height && a.fx == b.fx && a.fy == b.fy &&
         a.cx == b.cx && a.cy == b.cy && a.distortion == b.distortion;
}
}  // namespace

bool SameGeometry(const RingGeometry& a, const RingGeometry& b) {
  // The slot count is the writer's business: a reader copies one pair at a time.
  return a.width == b.width && a.height == b.height && SameIntrinsics(a.left, b.left) &&
         SameIntrinsics(a.right, b.right);
}

std::optional<std::string> CheckName(const std::string& name) {
  if (name.size() < 2 || name.size() > 255 || name[0] != '/' ||
      name.find('/', 1) != std::string::npos) {
    return fmt::format(
        "shared-memory name '{}' must be '/NAME' (one leading slash and no other, "
        "2 to 255 characters)",
        name);
  }
  return std::nullopt;
}

}  // namespace cubreach::shm_camera
