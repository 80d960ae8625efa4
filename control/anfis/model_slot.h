#pragma once

/// @file
/// Hands trained or adapted models from a non-real-time thread to the real-time thread by
/// pointer exchange. The RT side never allocates, frees, locks or waits: models it stops using
/// are passed back to the publishing side, which frees them on its next Publish (or at
/// destruction).

#include <atomic>
#include <memory>

#include "control/anfis/model.h"
#include "rt/spsc_ring.h"

namespace cubreach::anfis {

/// One publisher thread, one RT reader thread. Not copyable or movable.
///
///   publisher:  slot.Publish(std::make_unique<Model>(trained));
///   RT cycle:   const Model* m = slot.Acquire();   // newest published model, or null
///               if (m != nullptr && workspace.Fits(*m)) y = m->Evaluate(x, &workspace);
///
/// The pointer returned by Acquire() stays valid until the next Acquire() on the RT thread.
class ModelSlot {
 public:
  ModelSlot() = default;
  ~ModelSlot();
  ModelSlot(const ModelSlot&) = delete;
  ModelSlot& operator=(const ModelSlot&) = delete;

  /// Publisher: makes `model` the newest. Frees models the reader has retired, and a previously
  /// published model the reader never picked up. Not real-time.
  void Publish(std::unique_ptr<const Model> model);

  /// Reader (RT-safe, wait-free): switches to the newest published model if there is one and
  /// returns the current model (null before the first Publish).
  const Model* Acquire() noexcept;

  /// Reader: the current model without checking for a newer one.
  const Model* current() const noexcept { return current_; }

 private:
  void CollectRetired();

  std::atomic<const Model*> pending_{nullptr};
  const Model* current_{nullptr};  // reader-owned
  // Models the reader stopped using, waiting for the publisher to free them. Each Publish
  // drains it before it can make a new retirement possible, so it never holds more than two.
  rt::SpscRing<const Model*, 8> retired_;
  const Model* overflow_{nullptr};  // reader-owned fallback if the ring were ever full
};

inline ModelSlot::~ModelSlot() {
  CollectRetired();
  delete pending_.exchange(nullptr);
  delete current_;
  delete overflow_;
}

inline void ModelSlot::CollectRetired() {
  const Model* m = nullptr;
  while (retired_.TryPop(&m)) delete m;
}

inline void ModelSlot::Publish(std::unique_ptr<const Model> model) {
  CollectRetired();
  const Model* never_read = pending_.exchange(model.release(), std::memory_order_acq_rel);
  delete never_read;  // the reader never saw it: exchanging it out made it ours again
}

inline const Model* ModelSlot::Acquire() noexcept {
  // A plain load first: the common case (nothing new) costs no read-modify-write.
  if (pending_.load(std::memory_order_relaxed) == nullptr) return current_;
  const Model* fresh = pending_.exchange(nullptr, std::memory_order_acq_rel);
  if (fresh != nullptr) {
    if (current_ != nullptr && !retired_.TryPush(current_)) {
      // Cannot happen with one publisher draining before each Publish; keep rather than free.
      if (overflow_ == nullptr) overflow_ = current_;
    }
    current_ = fresh;
  }
  return current_;
}

}  // namespace cubreach::anfis
