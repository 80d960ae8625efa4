#include "control/babbling/babbler.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

namespace cubreach::control {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kRad = kPi / 180.0;
constexpr int kArmJoints = 7;
std::size_t Sz(int i) { return static_cast<std::size_t>(i); }

// A counter-based generator (SplitMix64 finaliser): the uniform sample of (index, dimension)
// needs no state, so a resumed session draws the same poses as an uninterrupted one.
double UniformAt(std::uint64_t seed, std::uint64_t index, int dim) noexcept {
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ull * (index * 8 + static_cast<std::uint64_t>(dim) + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  return static_cast<double>(z >> 11) * (1.0 / 9007199254740992.0);  // [0, 1)
}

// `q` within [lo, hi] joint by joint: never a set-point beyond the limits less the margin,
// whatever the box says.
std::array<double, kArmJoints> Clamped(const std::array<double, kArmJoints>& q,
                                       const std::array<double, kArmJoints>& lo,
                                       const std::array<double, kArmJoints>& hi) noexcept {
  std::array<double, kArmJoints> out{};
  for (std::size_t j = 0; j < out.size(); ++j) out[j] = std::clamp(q[j], lo[j], hi[j]);
  return out;
}

}  // namespace

bool PassesGate(const vision::Detection& d, const MarkerQualityGate& gate) noexcept {
  if (!d.found) return false;
  if (d.area_px < gate.min_area_px) return false;
  if (d.boundary_points < gate.min_boundary_points) return false;
  if (d.fit_rms_px > gate.max_fit_rms_px) return false;
  if (d.border_fraction > gate.max_border_fraction) return false;
  if (d.inlier_fraction < gate.min_inlier_fraction) return false;
  if (!(d.semi_minor_px > 0.0) || d.semi_major_px > gate.max_axis_ratio * d.semi_minor_px) return false;
  return std::isfinite(d.u_px) && std::isfinite(d.v_px);
}

void ExtractMarkers(const vision::StereoDetections& detections,
                    std::span<const int> marker_objects, const MarkerQualityGate& gate,
                    Capture* capture) noexcept {
  const int n = static_cast<int>(std::min<std::size_t>(marker_objects.size(), Sz(kMaxMarkers)));
  capture->num_markers = n;
  capture->capture_ns = std::max(detections.eyes[0].capture_ns, detections.eyes[1].capture_ns);
  for (int m = 0; m < n; ++m) {
    MarkerCapture& mc = capture->markers[Sz(m)];
    mc = MarkerCapture{};
    const int object = marker_objects[Sz(m)];
    for (int e = 0; e < 2; ++e) {
      const vision::EyeDetections& eye = detections.eyes[Sz(e)];
      if (object < 0 || object >= eye.num_objects || object >= vision::kMaxObjects) continue;
      const vision::Detection& d = eye.objects[Sz(object)];
      if (!PassesGate(d, gate)) continue;
      mc.seen[Sz(e)] = true;
      mc.u_px[Sz(e)] = d.u_px;
      mc.v_px[Sz(e)] = d.v_px;
    }
  }
}

hal::Status ApplyArmCommand(const ArmCommand& command, hal::JointGroup* arm) noexcept {
  if (!command.new_target) return hal::Status::kOk;
  const hal::Status speeds = arm->SetReferenceVelocities(command.reference_speed);
  if (speeds != hal::Status::kOk && speeds != hal::Status::kUnsupported) return speeds;
  return arm->WritePositions(command.position);
}

const char* ToString(BabblerPhase phase) {
  switch (phase) {
    case BabblerPhase::kIdle: return "idle";
    case BabblerPhase::kMoving: return "moving";
    case BabblerPhase::kSettling: return "settling";
    case BabblerPhase::kCapturing: return "capturing";
    case BabblerPhase::kDone: return "done";
  }
  return "?";
}

Babbler::Babbler(const BabblingConfig& config, std::span<const hal::JointLimits> arm_limits,
                 FeatureModel* predictor, std::array<hal::CameraIntrinsics, 2> cameras,
                 const HandGazeAim* hand_gaze, const WorkspaceGuard* guard)
    : config_(config),
      predictor_(predictor),
      cameras_(cameras),
      hand_gaze_(hand_gaze),
      guard_(guard) {
  auto fail = [](const std::string& key, const std::string& message) {
    throw std::invalid_argument(fmt::format("babbling: {}: {}", key, message));
  };
  if (config.gaze_follows_hand && hand_gaze == nullptr) {
    fail("gaze_follows_hand", "needs where to look for the hand (the arm's kinematics)");
  }
  if (arm_limits.size() != Sz(kArmJoints)) {
    fail("arm", fmt::format("expected the 7 limits of the arm, got {}", arm_limits.size()));
  }
  const double margin = config.limit_margin_deg * kRad;
  if (!(margin >= 0.0)) fail("limit_margin_deg", "must be ≥ 0");
  for (int j = 0; j < kArmJoints; ++j) {
    limit_min_[Sz(j)] = arm_limits[Sz(j)].min_position + margin;
    limit_max_[Sz(j)] = arm_limits[Sz(j)].max_position - margin;
    max_velocity_[Sz(j)] = std::max(arm_limits[Sz(j)].max_velocity, 0.0);
    if (!(limit_min_[Sz(j)] <= limit_max_[Sz(j)])) {
      fail("limit_margin_deg", fmt::format("leaves no room on joint {}", j));
    }
  }
  for (int j = 0; j < kNumModelJoints; ++j) {
    const double lo = config.box_min_deg[Sz(j)] * kRad;
    const double hi = config.box_max_deg[Sz(j)] * kRad;
    if (!std::isfinite(lo) || !std::isfinite(hi) || lo > hi) {
      fail(fmt::format("box_min_deg[{}]", j), "must be finite and ≤ box_max_deg");
    }
    box_min_[j] = std::max(lo, limit_min_[Sz(j)]);
    box_max_[j] = std::min(hi, limit_max_[Sz(j)]);
    if (!(box_min_[j] <= box_max_[j])) {
      fail(fmt::format("box_min_deg[{}]", j),
           fmt::format("the box [{}, {}] deg lies outside the joint's limits less the margin "
                       "[{:.1f}, {:.1f}] deg",
                       config.box_min_deg[Sz(j)], config.box_max_deg[Sz(j)],
                       limit_min_[Sz(j)] / kRad, limit_max_[Sz(j)] / kRad));
    }
  }
  wrist_yaw_ = config.wrist_yaw_deg * kRad;
  if (!(wrist_yaw_ >= limit_min_[6] && wrist_yaw_ <= limit_max_[6])) {
    fail("wrist_yaw_deg", fmt::format("{} deg is outside the wrist yaw's limits less the margin "
                                      "[{:.1f}, {:.1f}] deg",
                                      config.wrist_yaw_deg, limit_min_[6] / kRad,
                                      limit_max_[6] / kRad));
  }
  if (config.marker_objects.empty() || config.marker_objects.size() > Sz(kMaxMarkers)) {
    fail("marker_objects", fmt::format("expected 1 to {} entries", kMaxMarkers));
  }
  for (int o : config.marker_objects) {
    if (o < 0 || o >= vision::kMaxObjects) {
      fail("marker_objects", fmt::format("object index {} is not in [0, {})", o, vision::kMaxObjects));
    }
  }
  if (config.num_poses < 0) fail("num_poses", "must be ≥ 0");
  if (!(config.reference_speed_deg_s > 0.0)) fail("reference_speed_deg_s", "must be > 0");
  if (config.predicted_in_view && predictor == nullptr) {
    fail("predicted_in_view", "needs a feature model to predict with");
  }
  marker_objects_ = config.marker_objects;
}

JointVector Babbler::PoseAt(std::int64_t index) const noexcept {
  std::array<double, kNumModelJoints> unit{};
  if (config_.sampling == BabblingSampling::kSobol) {
    SobolSequence s = sobol_;
    s.Seek(static_cast<std::uint64_t>(std::max<std::int64_t>(index, 0)));
    s.Next(unit);
  } else {
    for (int j = 0; j < kNumModelJoints; ++j) {
      unit[Sz(j)] = UniformAt(config_.seed, static_cast<std::uint64_t>(index), j);
    }
  }
  JointVector q;
  for (int j = 0; j < kNumModelJoints; ++j) {
    q[j] = std::clamp(box_min_[j] + unit[Sz(j)] * (box_max_[j] - box_min_[j]), box_min_[j], box_max_[j]);
  }
  return q;
}

bool BabblingConfig::head_moves() const {
  return gaze_follows_hand ||
         std::any_of(head_range_deg.begin(), head_range_deg.end(), [](double r) { return r > 0.0; });
}

void Babbler::Start(std::int64_t first_index, std::int64_t num_poses) noexcept {
  first_index_ = std::max<std::int64_t>(first_index, 0);
  index_ = first_index_;
  end_index_ = first_index_ + (num_poses < 0 ? config_.num_poses : num_poses);
  sobol_.Seek(static_cast<std::uint64_t>(index_));
  head_ref_valid_ = false;
  pending_valid_ = false;
  next_index_.store(index_, std::memory_order_relaxed);
  session_first_.store(first_index_, std::memory_order_relaxed);
  session_end_.store(end_index_, std::memory_order_relaxed);
  for (auto* c : {&poses_visited_, &captures_, &skipped_, &skipped_unsafe_, &empty_,
                  &unreached_count_, &timeouts_, &head_waits_, &ring_full_, &contacts_}) {
    c->store(0, std::memory_order_relaxed);
  }
  last_contact_joint_.store(-1, std::memory_order_relaxed);
  last_contact_error_.store(0.0, std::memory_order_relaxed);
  backing_off_ = false;
  // The first Cycle picks the first target.
  phase_start_ns_ = 0;
  phase_.store(index_ < end_index_ ? BabblerPhase::kCapturing : BabblerPhase::kDone,
               std::memory_order_release);
  // kCapturing with no pose in hand means "pick the next target" (see Cycle).
  unreached_ = false;
  capture_after_ns_ = -1;
}

void Babbler::Stop() noexcept { phase_.store(BabblerPhase::kIdle, std::memory_order_release); }

bool Babbler::InView(const JointVector& q) noexcept {
  predictor_->Predict(q, &predicted_, nullptr);
  const int n = std::min<int>(static_cast<int>(marker_objects_.size()), kNumMarkers);
  int in_view = 0;
  const double margin = config_.view_margin_px;
  for (int m = 0; m < n; ++m) {
    bool both = true;
    for (int e = 0; e < 2; ++e) {
      const double u = predicted_[FeatureIndex(m, 2 * e)];
      const double v = predicted_[FeatureIndex(m, 2 * e + 1)];
      const hal::CameraIntrinsics& k = cameras_[Sz(e)];
      both = both && std::isfinite(u) && std::isfinite(v) && u >= margin &&
             u <= k.width - 1 - margin && v >= margin && v <= k.height - 1 - margin;
    }
    if (both) ++in_view;
  }
  return in_view >= config_.min_markers_in_view;
}

bool Babbler::NextTarget(const BabblerInput& input, ArmCommand* command) noexcept {
  // A path check is a posture check (2 µs, bench/reach/workspace_guard_bench) every 3° of the
  // longest joint's move: up to ~100 µs across the whole range, so one per cycle.
  constexpr int kMaxPathChecksPerCycle = 1;
  int path_checks = 0;
  for (int tries = 0; index_ < end_index_; ++tries) {
    if (tries >= std::max(config_.max_skips_per_cycle, 1)) return false;  // go on next cycle
    std::array<double, kNumModelJoints> unit{};
    if (config_.sampling == BabblingSampling::kSobol) {
      sobol_.Seek(static_cast<std::uint64_t>(index_));
      sobol_.Next(unit);
    } else {
      for (int j = 0; j < kNumModelJoints; ++j) {
        unit[Sz(j)] = UniformAt(config_.seed, static_cast<std::uint64_t>(index_), j);
      }
    }
    JointVector q;
    for (int j = 0; j < kNumModelJoints; ++j) {
      q[j] = std::clamp(box_min_[j] + unit[Sz(j)] * (box_max_[j] - box_min_[j]), box_min_[j],
                        box_max_[j]);
    }
    next_index_.store(index_, std::memory_order_relaxed);
    if (config_.predicted_in_view && !InView(q)) {
      Bump(skipped_);
      ++index_;
      continue;
    }
    for (int j = 0; j < kNumModelJoints; ++j) target_[Sz(j)] = q[j];
    target_[6] = wrist_yaw_;
    if (guard_ != nullptr && guard_->enabled()) {
      if (path_checks++ >= kMaxPathChecksPerCycle) return false;  // go on next cycle
      if (!guard_->CheckPath(input.arm_position.first(Sz(kArmJoints)),
                             Clamped(target_, limit_min_, limit_max_))
               .safe) {
        Bump(skipped_unsafe_);
        ++index_;
        continue;
      }
    }
    MoveToTarget(input, command);
    if (config_.head_moves()) {
      // Looking at the hand (from where babbling started, so that a resumed session finds the
      // same posture), then spread: its own stream of the seeded uniform samples (joints 6 … 11
      // of the pose), so that a resumed session draws the same head postures.
      const std::array<double, 6> centre =
          config_.gaze_follows_hand && hand_gaze_ != nullptr
              ? hand_gaze_->HeadFor(std::span<const double, 7>(target_), head_ref_)
              : head_ref_;
      for (int i = 0; i < 6; ++i) {
        const double head_unit = UniformAt(config_.seed, static_cast<std::uint64_t>(index_),
                                           kNumModelJoints + i);
        head_target_[Sz(i)] =
            centre[Sz(i)] + (2.0 * head_unit - 1.0) * config_.head_range_deg[Sz(i)] * kRad;
      }
      if (config_.gaze_follows_hand && hand_gaze_ != nullptr) {
        head_target_ = hand_gaze_->Clamp(head_target_);
      }
      command->new_head_target = true;
      command->head_position = head_target_;
    }
    return true;
  }
  return false;
}

void Babbler::MoveToTarget(const BabblerInput& input, ArmCommand* command) noexcept {
  // Scale the speeds so that all joints arrive together (a straight line in joint space).
  double longest = 0.0;
  target_ = Clamped(target_, limit_min_, limit_max_);
  for (int j = 0; j < kArmJoints; ++j) {
    move_start_[Sz(j)] = input.arm_position[Sz(j)];
    longest = std::max(longest, std::fabs(target_[Sz(j)] - move_start_[Sz(j)]));
  }
  const double v_max = config_.reference_speed_deg_s * kRad;
  const double v_min = std::min(config_.min_reference_speed_deg_s * kRad, v_max);
  for (int j = 0; j < kArmJoints; ++j) {
    const double share =
        longest > 0.0 ? std::fabs(target_[Sz(j)] - move_start_[Sz(j)]) / longest : 1.0;
    move_speed_[Sz(j)] = std::max(v_max * share, v_min);
    command->reference_speed[Sz(j)] = move_speed_[Sz(j)];
    command->position[Sz(j)] = target_[Sz(j)];
  }
  command->new_target = true;
  // When the move should be over: the longest joint at its speed, plus time to accelerate.
  move_duration_s_ = (v_max > 0.0 ? longest / v_max : 0.0) + 0.25;
}

double Babbler::WorstLag(const BabblerInput& input, double elapsed_s, int* joint) const noexcept {
  double worst = 0.0;
  *joint = -1;
  for (int j = 0; j < kArmJoints; ++j) {
    const double distance = target_[Sz(j)] - move_start_[Sz(j)];
    double reference = 0.0;
    if (input.arm_setpoint.size() >= Sz(kArmJoints)) {
      reference = input.arm_setpoint[Sz(j)];
    } else {
      // The board's trajectory runs at the reference speed, capped by the joint's own limit.
      const double speed = max_velocity_[Sz(j)] > 0.0
                               ? std::min(move_speed_[Sz(j)], max_velocity_[Sz(j)])
                               : move_speed_[Sz(j)];
      const double travelled = std::min(std::fabs(distance), speed * elapsed_s);
      reference = move_start_[Sz(j)] + std::copysign(travelled, distance);
    }
    // Behind: short of the reference in the direction of travel.
    const double lag = std::copysign(1.0, distance) * (reference - input.arm_position[Sz(j)]);
    if (lag > worst) {
      worst = lag;
      *joint = j;
    }
  }
  return worst;
}

BabblerPhase Babbler::Cycle(const BabblerInput& input, ArmCommand* command) noexcept {
  command->new_target = false;
  command->new_head_target = false;
  BabblerPhase phase = phase_.load(std::memory_order_relaxed);
  if (phase == BabblerPhase::kIdle || phase == BabblerPhase::kDone) return phase;
  if (input.arm_position.size() < Sz(kArmJoints) || input.arm_velocity.size() < Sz(kArmJoints)) {
    return phase;  // nothing sensible to do without the arm's state
  }
  if (!head_ref_valid_ && input.head_position.size() >= 6) {
    for (int i = 0; i < 6; ++i) head_ref_[Sz(i)] = input.head_position[Sz(i)];
    head_target_ = head_ref_;
    head_ref_valid_ = true;
  }
  auto head_at_target = [&]() {
    bool ok = head_ref_valid_ && input.head_position.size() >= 6;
    for (int i = 0; i < 6 && ok; ++i) {
      ok = std::fabs(input.head_position[Sz(i)] - head_target_[Sz(i)]) <=
           config_.head_tolerance_deg * kRad;
    }
    return ok;
  };
  const std::int64_t now = input.now_ns;
  auto set_phase = [&](BabblerPhase p) {
    phase = p;
    phase_start_ns_ = now;
    phase_.store(p, std::memory_order_release);
  };
  auto max_speed = [&]() {
    double v = 0.0;
    for (int j = 0; j < kArmJoints; ++j) v = std::max(v, std::fabs(input.arm_velocity[Sz(j)]));
    return v;
  };
  auto next_pose = [&]() {
    if (pending_valid_ || capture_after_ns_ >= 0) {
      // The pose just finished (captured, empty or given up).
      Bump(poses_visited_);
      ++index_;
      next_index_.store(index_, std::memory_order_relaxed);
    }
    pending_valid_ = false;
    capture_after_ns_ = -1;
    unreached_ = false;
    backing_off_ = false;
    if (index_ >= end_index_) {
      set_phase(BabblerPhase::kDone);
      return;
    }
    if (NextTarget(input, command)) {
      set_phase(BabblerPhase::kMoving);
    } else if (index_ >= end_index_) {
      set_phase(BabblerPhase::kDone);
    }
    // else: every candidate this cycle was out of view; try more next cycle (still kCapturing
    // with nothing pending).
  };

  const double settle_speed = config_.settle_speed_deg_s * kRad;
  switch (phase) {
    case BabblerPhase::kMoving: {
      bool arrived = max_speed() < settle_speed;
      for (int j = 0; j < kArmJoints && arrived; ++j) {
        arrived = std::fabs(input.arm_position[Sz(j)] - target_[Sz(j)]) <= config_.arrive_tolerance_deg * kRad;
      }
      const double elapsed_s = static_cast<double>(now - phase_start_ns_) * 1e-9;
      if (backing_off_) {
        // Back where the move began (or as far as it gets): the pose is given up.
        if (arrived || elapsed_s > move_duration_s_ + config_.move_timeout_s) {
          capture_after_ns_ = 0;  // mark the pose as finished
          next_pose();
        }
        break;
      }
      int joint = -1;
      const double lag = WorstLag(input, elapsed_s, &joint);
      if (config_.contact_error_deg > 0.0 && lag > config_.contact_error_deg * kRad) {
        Bump(contacts_);
        last_contact_joint_.store(joint, std::memory_order_relaxed);
        last_contact_error_.store(lag / kRad, std::memory_order_relaxed);
        target_ = move_start_;
        MoveToTarget(input, command);
        backing_off_ = true;
        set_phase(BabblerPhase::kMoving);
        break;
      }
      if (arrived) {
        set_phase(BabblerPhase::kSettling);
        settle_start_ns_ = now;
      } else if (elapsed_s > move_duration_s_ && max_speed() < settle_speed) {
        // Stopped short of the target after the move should have ended (gravity against a
        // stiff-enough loop, or the table): capture it where it is; the angles are measured.
        unreached_ = true;
        set_phase(BabblerPhase::kSettling);
        settle_start_ns_ = now;
      } else if (elapsed_s > move_duration_s_ + config_.move_timeout_s) {
        Bump(timeouts_);  // still moving long after it should have arrived: give the pose up
        capture_after_ns_ = 0;  // mark the pose as finished
        next_pose();
      }
      break;
    }
    case BabblerPhase::kSettling: {
      // A moving head settles with the arm: the frames must be taken from the pose's posture.
      if (max_speed() >= settle_speed || (config_.head_moves() && !head_at_target())) {
        settle_start_ns_ = now;
      }
      if (static_cast<double>(now - settle_start_ns_) * 1e-9 >= config_.settle_s) {
        set_phase(BabblerPhase::kCapturing);
        capture_after_ns_ = now;
        if (unreached_) Bump(unreached_count_);
      } else if (static_cast<double>(now - phase_start_ns_) * 1e-9 > config_.move_timeout_s) {
        // Never still for settle_s (a hand pressed against an obstacle jitters): give the pose
        // up rather than wait for ever.
        Bump(timeouts_);
        capture_after_ns_ = 0;  // mark the pose as finished
        next_pose();
      }
      break;
    }
    case BabblerPhase::kCapturing: {
      if (capture_after_ns_ < 0 && !pending_valid_) {
        next_pose();  // no pose in hand: pick one
        break;
      }
      if (!pending_valid_) {
        const vision::StereoDetections* d = input.detections;
        const bool fresh = d != nullptr && d->eyes[0].capture_ns >= capture_after_ns_ &&
                           d->eyes[1].capture_ns >= capture_after_ns_ && d->sequence != 0;
        if (!fresh) {
          if (static_cast<double>(now - phase_start_ns_) * 1e-9 > config_.capture_timeout_s) {
            Bump(timeouts_);
            next_pose();
          }
          break;
        }
        if (!head_at_target()) {
          Bump(head_waits_);
          if (static_cast<double>(now - phase_start_ns_) * 1e-9 > config_.capture_timeout_s) {
            Bump(timeouts_);  // the head did not come back: give the pose up
            next_pose();
          }
          break;
        }
        pending_.pose = index_;
        for (int j = 0; j < kNumModelJoints; ++j) pending_.q[Sz(j)] = input.arm_position[Sz(j)];
        for (int i = 0; i < 6; ++i) {
          pending_.head[Sz(i)] = Sz(i) < input.head_position.size() ? input.head_position[Sz(i)] : 0.0;
        }
        ExtractMarkers(*d, marker_objects_, config_.gate, &pending_);
        pending_valid_ = true;
        if (pending_.num_seen() < config_.min_markers_seen) {
          Bump(empty_);
          next_pose();
          break;
        }
      }
      if (!ring_.TryPush(pending_)) {
        Bump(ring_full_);  // the writer is behind: hold the pose and try again next cycle
        break;
      }
      Bump(captures_);
      next_pose();
      break;
    }
    case BabblerPhase::kIdle:
    case BabblerPhase::kDone:
      break;
  }
  return phase;
}

BabblerStats Babbler::stats() const {
  BabblerStats s;
  s.next_index = next_index_.load(std::memory_order_relaxed);
  s.poses_visited = poses_visited_.load(std::memory_order_relaxed);
  s.captures = captures_.load(std::memory_order_relaxed);
  s.skipped_out_of_view = skipped_.load(std::memory_order_relaxed);
  s.skipped_unsafe = skipped_unsafe_.load(std::memory_order_relaxed);
  s.empty = empty_.load(std::memory_order_relaxed);
  s.unreached = unreached_count_.load(std::memory_order_relaxed);
  s.timeouts = timeouts_.load(std::memory_order_relaxed);
  s.head_waits = head_waits_.load(std::memory_order_relaxed);
  s.ring_full = ring_full_.load(std::memory_order_relaxed);
  s.contacts = contacts_.load(std::memory_order_relaxed);
  s.last_contact_joint = last_contact_joint_.load(std::memory_order_relaxed);
  s.last_contact_error_deg = last_contact_error_.load(std::memory_order_relaxed);
  return s;
}

double Babbler::progress() const {
  // Nothing to visit: done once a session of no poses ended, and 0 before any session ran
  // (a babbler not yet started has visited nothing).
  const std::int64_t first = session_first_.load(std::memory_order_relaxed);
  const std::int64_t total = session_end_.load(std::memory_order_relaxed) - first;
  if (total <= 0) return done() ? 1.0 : 0.0;
  const std::int64_t at = next_index_.load(std::memory_order_relaxed) - first;
  return std::clamp(static_cast<double>(at) / static_cast<double>(total), 0.0, 1.0);
}

}  // namespace cubreach::control

namespace cubreach::config {

void Schema<control::MarkerQualityGate>::Describe(Fields<control::MarkerQualityGate>* f) {
  using G = control::MarkerQualityGate;
  f->Add("min_area_px", &G::min_area_px, "Smallest blob learnt from [px]", Range(1, 1 << 24));
  f->Add("min_boundary_points", &G::min_boundary_points, "Fewest boundary points of the fit",
         Range(5, 1 << 24));
  f->Add("max_fit_rms_px", &G::max_fit_rms_px, "Largest RMS boundary distance to the ellipse [px]",
         Positive{});
  f->Add("max_border_fraction", &G::max_border_fraction,
         "Largest share of the blob's boundary on the image border", Range(0.0, 1.0));
  f->Add("min_inlier_fraction", &G::min_inlier_fraction,
         "Smallest share of the boundary the robust fit keeps", Range(0.0, 1.0));
  f->Add("max_axis_ratio", &G::max_axis_ratio, "Largest semi-major / semi-minor axis ratio",
         Range(1.0, 100.0));
}

void Schema<control::BabblingConfig>::Describe(Fields<control::BabblingConfig>* f) {
  using B = control::BabblingConfig;
  f->Add("box_min_deg", &B::box_min_deg,
         "Lower corner of the joint box, q0 … q5 in board order [deg]");
  f->Add("box_max_deg", &B::box_max_deg, "Upper corner of the joint box [deg]");
  f->Add("limit_margin_deg", &B::limit_margin_deg,
         "The box is clipped to the joint limits less this margin [deg]", Range(0.0, 45.0));
  f->Add("wrist_yaw_deg", &B::wrist_yaw_deg, "Where the wrist yaw is held [deg]");
  f->Add("sampling", &B::sampling, "Pose sequence: sobol (low discrepancy) or uniform (seeded)");
  f->Add("seed", &B::seed, "Seed of the uniform samples");
  f->Add("num_poses", &B::num_poses, "Poses per session", Range(0, 10000000));
  f->Add("reference_speed_deg_s", &B::reference_speed_deg_s,
         "Speed of the longest joint move; the others arrive at the same time [deg/s]",
         Range(0.1, 500.0));
  f->Add("min_reference_speed_deg_s", &B::min_reference_speed_deg_s,
         "Slowest reference speed given to a joint [deg/s]", Range(0.01, 500.0));
  f->Add("arrive_tolerance_deg", &B::arrive_tolerance_deg,
         "A move has arrived when every joint is this close to its target [deg]", Positive{});
  f->Add("move_timeout_s", &B::move_timeout_s,
         "A move still under way this long after it should have ended is given up [s]",
         Positive{});
  f->Add("contact_error_deg", &B::contact_error_deg,
         "A joint this far behind its set-point while moving is a contact: the arm backs off "
         "and the pose is given up [deg]; 0 = off",
         Range(0.0, 90.0));
  f->Add("settle_s", &B::settle_s, "Time every joint must be still before a capture [s]",
         Range(0.0, 10.0));
  f->Add("settle_speed_deg_s", &B::settle_speed_deg_s, "Still means slower than this [deg/s]",
         Positive{});
  f->Add("capture_timeout_s", &B::capture_timeout_s,
         "A pose with no usable frame after this is skipped [s]", Positive{});
  f->Add("predicted_in_view", &B::predicted_in_view,
         "Skip poses whose markers a feature model predicts outside the images");
  f->Add("min_markers_in_view", &B::min_markers_in_view,
         "With predicted_in_view: markers that must be predicted in both images", Range(1, 8));
  f->Add("view_margin_px", &B::view_margin_px, "Predicted markers this close to the border count "
         "as out of view [px]", Range(0.0, 1000.0));
  f->Add("max_skips_per_cycle", &B::max_skips_per_cycle,
         "Poses predicted out of view skipped per control cycle at most", Range(1, 100000));
  f->Add("min_markers_seen", &B::min_markers_seen,
         "A capture with fewer markers seen is not recorded", Range(1, 8));
  f->Add("marker_objects", &B::marker_objects,
         "Vision object index (in the pipeline's objects) of each hand marker, in marker order",
         EachInRange(0, 7));
  f->Add("gate", &B::gate, "When a marker detection is good enough to learn from");
  f->Add("head_tolerance_deg", &B::head_tolerance_deg,
         "How far the head may be from its posture for the pose before captures wait [deg]",
         Positive{});
  f->Add("head_range_deg", &B::head_range_deg,
         "Each pose also moves the head within ± this of where babbling started, per head joint "
         "(a version-2 dataset) [deg]; all 0 = the head held",
         EachInRange(0.0, 30.0));
  f->Add("head_speed_deg_s", &B::head_speed_deg_s,
         "The head's set-point speed towards a pose's head posture [deg/s]", Range(0.1, 200.0));
  f->Add("gaze_follows_hand", &B::gaze_follows_hand,
         "Each pose also turns the head to look at the hand there (a version-2 dataset)");
  f->Validate([](const B& b) -> std::optional<Problem> {
    for (std::size_t j = 0; j < b.box_min_deg.size(); ++j) {
      if (b.box_min_deg[j] > b.box_max_deg[j]) {
        return Problem{"box_min_deg", fmt::format("element {} ({}) is above box_max_deg's ({})", j,
                                                  b.box_min_deg[j], b.box_max_deg[j])};
      }
    }
    if (b.marker_objects.empty() || b.marker_objects.size() > 8) {
      return Problem{"marker_objects", "expected 1 to 8 object indices"};
    }
    return std::nullopt;
  });
}

}  // namespace cubreach::config
