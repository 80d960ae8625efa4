#pragma once

/// @file
/// The `shm` camera backend: a hal::StereoCamera reading the pairs another process (the
/// simulator, `cubreach sim --shm NAME`) publishes into a shared-memory frame ring
/// (frame_ring.h, docs/shm-camera.md).

#include <sys/types.h>

#include <cstdint>
#include <string>

#include "core/config_schema.h"
#include "drivers/shm_camera/frame_ring.h"
#include "hal/stereo_camera.h"

namespace cubreach::shm_camera {

/// Options of the `shm` camera backend (`cameras: {backend: shm, options: {...}}`).
struct ShmCameraOptions {
  std::string name{"/cubreach-sim"};  ///< the shared-memory object, as `cubreach sim --shm`
  /// How long the constructor waits for the writer to create the ring [s].
  double open_timeout_s{5.0};
  /// A writer whose heartbeat is older than this is taken for dead [s].
  double writer_timeout_s{0.5};
};

/// Not copyable. Grab from one thread at a time (the vision thread); intrinsics from any.
class ShmStereoCamera final : public hal::StereoCamera {
 public:
  /// Maps the ring, waiting up to `open_timeout_s` for it to exist and be initialised.
  /// std::runtime_error saying why when it does not come or its header is not a valid ring
  /// (std::invalid_argument for bad options).
  explicit ShmStereoCamera(const ShmCameraOptions& options);
  ~ShmStereoCamera() override;

  hal::CameraIntrinsics intrinsics(hal::Eye eye) const override;

  /// The newest complete pair newer than `frame->sequence`, copied into `frame`'s buffers
  /// (never a torn one: the slot's seqlock is the same before and after the copy). kTimeout
  /// when none came in time; kFault when the ring was closed or unlinked, its writer died, or
  /// a restarted writer has another geometry (last_error() says which). A writer restarted
  /// with the same geometry is followed; its sequences are shifted so that they keep
  /// increasing.
  hal::Status Grab(hal::StereoFrame* frame, std::int64_t timeout_ns) override;

  /// Why the last Grab faulted (empty after a good one).
  std::string last_error() const override { return error_; }
  const RingGeometry& geometry() const { return geometry_; }

 private:
  struct Mapping {
    std::uint8_t* base{nullptr};
    std::size_t bytes{0};
    ino_t inode{0};
    const RingHeader* header() const { return reinterpret_cast<const RingHeader*>(base); }
  };
  /// Maps `/name` once; the reason in `*why` when it is not (yet) a valid ring.
  static bool Map(const std::string& name, Mapping* out, std::string* why);
  static void Unmap(Mapping* m);
  bool TryCopy(std::uint64_t latest, hal::StereoFrame* frame);
  /// Whether the writer is still there; follows a restarted one. Sets error_ when not.
  bool CheckWriter();

  ShmCameraOptions options_;
  Mapping map_;
  RingGeometry geometry_;
  std::uint64_t writer_id_{0};
  std::uint64_t offset_{0};  ///< added to the ring's sequences (restarted writers)
  std::uint64_t last_returned_{0};
  std::int64_t next_check_ns_{0};  ///< when CheckWriter is due
  std::string error_;
};

/// Registers the backend "shm" with hal::Cameras().
void RegisterBackend();

}  // namespace cubreach::shm_camera

namespace cubreach::config {
template <>
struct Schema<shm_camera::ShmCameraOptions> {
  static void Describe(Fields<shm_camera::ShmCameraOptions>* f);
};
}  // namespace cubreach::config
