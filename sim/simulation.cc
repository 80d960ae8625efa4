#include "sim/simulation.h"

#include <pthread.h>
#include <time.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include <fmt/format.h>

#include "rt/clock.h"
#include "sim/ode_util.h"

namespace cubreach::sim {

namespace {

constexpr std::int64_t kTruthPeriodNs = 10'000'000;  // paced: publish the truth every 10 ms

std::uint64_t SplitMix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

}  // namespace

Simulation::Simulation(const Scenario& scenario, const SimulationOptions& options)
    : world_(scenario), options_(options) {
  if (options_.paced && !(options_.real_time_factor > 0.0)) {
    throw std::invalid_argument(
        fmt::format("real-time factor must be > 0, got {}", options_.real_time_factor));
  }
  if (options_.paced) options_.render_thread = options_.render;
  for (std::size_t g = 0; g < world_.num_groups(); ++g) {
    initial_commands_.push_back(world_.command(g));
    commands_.push_back(std::make_unique<rt::TripleBuffer<GroupCommand>>(world_.command(g)));
    GroupState state;
    world_.GetState(g, &state);
    states_.push_back(std::make_unique<rt::TripleBuffer<GroupState>>(state));
  }
  frame_period_ns_ = std::llround(1e9 / scenario.cameras.rate_hz);
  truth_ = world_.MakeGroundTruth();
  world_.CapturePose(&pose_);
  world_.ComputeGroundTruth(&truth_);
  published_pose_ = pose_;
  published_truth_ = truth_;
  latest_truth_ = truth_;
  pending_.pose = pose_;
  pending_.truth = truth_;
  now_ns_.store(world_.time_ns());
  if (options_.render) {
    renderer_ = std::make_unique<Renderer>(world_.scene());
    const EyeCameraConfig& c = scenario.cameras;
    if (c.noise_stddev > 0.0) {
      const std::size_t bytes =
          static_cast<std::size_t>(c.width) * static_cast<std::size_t>(c.height) * 3;
      noise_.resize(2 * bytes + 4096);
      std::mt19937_64 rng(SplitMix64(scenario.seed));
      std::normal_distribution<double> normal(0.0, c.noise_stddev);
      for (std::int16_t& v : noise_) {
        v = static_cast<std::int16_t>(std::clamp(std::lround(normal(rng)), -255L, 255L));
      }
    }
    if (options_.render_thread && !options_.paced) {
      render_thread_ = std::thread(&Simulation::RenderingThread, this);
    }
    if (!options_.paced) ProduceFrame();  // frame 0, at time 0
  }
}

Simulation::~Simulation() {
  Stop();
  if (render_thread_.joinable()) {
    {
      std::lock_guard lock(mutex_);
      stop_ = true;
    }
    render_wanted_.notify_all();
    render_taken_.notify_all();
    render_thread_.join();
  }
}

std::string Simulation::failure() const {
  std::lock_guard lock(mutex_);
  return failure_text_;
}

World& Simulation::world() {
  if (options_.paced && running_.load()) {
    throw std::logic_error("Simulation::world(): the stepping thread owns the world while paced");
  }
  return world_;
}

void Simulation::WriteCommand(std::size_t group, const GroupCommand& command) {
  rt::TripleBuffer<GroupCommand>& box = *commands_[group];
  box.write_buffer() = command;
  box.Publish();
}

void Simulation::ReadState(std::size_t group, GroupState* state) {
  rt::TripleBuffer<GroupState>& box = *states_[group];
  box.Update();
  *state = box.read_buffer();
}

void Simulation::PublishStates() {
  for (std::size_t g = 0; g < states_.size(); ++g) {
    world_.GetState(g, &states_[g]->write_buffer());
    states_[g]->Publish();
  }
}

void Simulation::PublishTruth() {
  world_.CapturePose(&pose_);
  world_.ComputeGroundTruth(&truth_);
  std::lock_guard lock(mutex_);
  published_pose_ = pose_;
  published_truth_ = truth_;
}

Eigen::Vector3d Simulation::BallAside(const Scenario& scenario) {
  return {-1.0, 0.0, scenario.ball.radius};
}

Eigen::Vector3d Simulation::BallHome(const Scenario& scenario) {
  return {scenario.ball.position[0], scenario.ball.position[1], scenario.ball.position[2]};
}

Simulation::BallMove Simulation::MoveBall(const Eigen::Vector3d& p_World,
                                          std::chrono::nanoseconds timeout) {
  std::uint64_t ticket = 0;
  {
    const std::lock_guard lock(mutex_);
    ball_move_to_ = p_World;
    ticket = ++ball_move_requests_;
    ball_move_pending_.store(true, std::memory_order_release);
  }
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (true) {
    const std::uint64_t taken = ball_move_taken_.load(std::memory_order_acquire);
    if (taken / 2 == ticket) return taken % 2 == 1 ? BallMove::kMoved : BallMove::kRefused;
    if (taken / 2 > ticket || std::chrono::steady_clock::now() >= deadline || !healthy()) {
      return BallMove::kPending;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
}

const char* ToString(Simulation::BallMove move) {
  switch (move) {
    case Simulation::BallMove::kMoved:
      return "moved";
    case Simulation::BallMove::kRefused:
      return "refused: the place overlaps something (the arm?); the ball stays";
    case Simulation::BallMove::kPending:
      return "not taken: no physics step within the time given (it may move later)";
  }
  return "?";
}

bool Simulation::StepOnce() {
  for (std::size_t g = 0; g < commands_.size(); ++g) {
    if (commands_[g]->Update()) world_.SetCommand(g, commands_[g]->read_buffer());
  }
  if (ball_move_pending_.exchange(false, std::memory_order_acq_rel)) {
    Eigen::Vector3d to;
    std::uint64_t ticket = 0;
    {
      const std::lock_guard lock(mutex_);
      to = ball_move_to_;
      ticket = ball_move_requests_;
    }
    const bool moved = world_.SetBallPosition(to);
    (moved ? ball_moves_ : ball_moves_refused_).fetch_add(1);
    ball_move_taken_.store(2 * ticket + (moved ? 1 : 0), std::memory_order_release);
  }
  const bool ok = world_.Step();
  now_ns_.store(world_.time_ns(), std::memory_order_release);
  if (!ok) {
    {
      std::lock_guard lock(mutex_);
      failure_text_ = world_.failure();
    }
    failed_.store(true, std::memory_order_release);
    PublishStates();  // the faults
    frame_ready_.notify_all();
    return false;
  }
  if (options_.render &&
      world_.time_ns() >= static_cast<std::int64_t>(next_frame_) * frame_period_ns_) {
    ProduceFrame();
  }
  return true;
}

bool Simulation::Advance(std::int64_t period_ns) {
  if (options_.paced) return healthy();
  if (!healthy()) return false;
  carry_ns_ += period_ns;
  const std::int64_t step = world_.step_ns();
  bool ok = true;
  while (carry_ns_ >= step) {
    carry_ns_ -= step;
    if (!StepOnce()) {
      ok = false;
      break;
    }
  }
  PublishStates();
  return ok;
}

void Simulation::ProduceFrame() {
  const std::uint64_t index = next_frame_++;
  world_.CapturePose(&pose_);
  world_.ComputeGroundTruth(&truth_);
  {
    std::unique_lock lock(mutex_);
    published_pose_ = pose_;
    published_truth_ = truth_;
    if (options_.render_thread && !options_.paced) {
      // Lock-step renders every frame: the physics runs on while the previous frame renders,
      // but not past the next one.
      render_taken_.wait(lock, [&] { return !pending_.ready || stop_.load(); });
    }
    if (options_.render_thread) {
      pending_.pose = pose_;
      pending_.truth = truth_;
      pending_.index = index;
      pending_.ready = true;
    }
  }
  if (options_.render_thread) {
    render_wanted_.notify_one();
  } else {
    Deliver(pose_, truth_, index);
  }
}

Renderer& Simulation::renderer() {
  if (!renderer_) renderer_ = std::make_unique<Renderer>(world_.scene());
  return *renderer_;
}

void Simulation::AddNoise(cv::Mat* image, std::uint64_t frame_index, int eye) const {
  if (noise_.empty()) return;
  const std::size_t bytes = image->total() * image->elemSize();
  if (bytes + 1 > noise_.size()) return;
  const std::uint64_t key = SplitMix64(world_.scenario().seed) ^
                            SplitMix64(frame_index * 2 + static_cast<std::uint64_t>(eye));
  const std::size_t offset = static_cast<std::size_t>(SplitMix64(key) % (noise_.size() - bytes));
  unsigned char* p = image->ptr<unsigned char>();
  const std::int16_t* n = noise_.data() + offset;
  for (std::size_t i = 0; i < bytes; ++i) {
    p[i] = static_cast<unsigned char>(std::clamp(static_cast<int>(p[i]) + n[i], 0, 255));
  }
}

void Simulation::Deliver(const ScenePose& pose, const GroundTruth& truth, std::uint64_t index) {
  {
    std::lock_guard render_lock(render_mutex_);
    renderer().RenderStereo(pose, &render_left_, &render_right_);
  }
  AddNoise(&render_left_, index, 0);
  AddNoise(&render_right_, index, 1);
  hal::StereoFrame frame;
  frame.left = render_left_;
  frame.right = render_right_;
  frame.left_capture_ns = pose.time_ns;
  frame.right_capture_ns = pose.time_ns;
  frame.sequence = index + 1;
  {
    std::lock_guard lock(mutex_);
    render_left_.copyTo(latest_.left);
    render_right_.copyTo(latest_.right);
    latest_.left_capture_ns = latest_.right_capture_ns = pose.time_ns;
    latest_.sequence = frame.sequence;
    latest_truth_ = truth;
  }
  frame_ready_.notify_all();
  std::function<void(const hal::StereoFrame&, const GroundTruth&)> callback;
  {
    std::lock_guard lock(mutex_);
    callback = callback_;
  }
  if (callback) callback(frame, truth);
}

hal::Status Simulation::WaitFrame(std::uint64_t after_sequence, std::int64_t timeout_ns,
                                  hal::StereoFrame* frame, GroundTruth* truth) {
  if (!options_.render) return hal::Status::kFault;
  std::unique_lock lock(mutex_);
  frame_ready_.wait_for(lock, std::chrono::nanoseconds(std::max<std::int64_t>(timeout_ns, 0)),
                        [&] { return latest_.sequence > after_sequence || !healthy(); });
  if (latest_.sequence > after_sequence) {
    latest_.left.copyTo(frame->left);
    latest_.right.copyTo(frame->right);
    frame->left_capture_ns = latest_.left_capture_ns;
    frame->right_capture_ns = latest_.right_capture_ns;
    frame->sequence = latest_.sequence;
    if (truth != nullptr) *truth = latest_truth_;
    return hal::Status::kOk;
  }
  return healthy() ? hal::Status::kTimeout : hal::Status::kFault;
}

void Simulation::SetFrameCallback(
    std::function<void(const hal::StereoFrame&, const GroundTruth&)> callback) {
  std::lock_guard lock(mutex_);
  callback_ = std::move(callback);
}

GroundTruth Simulation::Truth() {
  if (!options_.paced || !running_.load()) {
    GroundTruth t = world_.MakeGroundTruth();
    world_.ComputeGroundTruth(&t);
    return t;
  }
  std::lock_guard lock(mutex_);
  return published_truth_;
}

Snapshot Simulation::TakeSnapshot() {
  Snapshot s;
  ScenePose pose;
  if (!options_.paced || !running_.load()) {
    world_.CapturePose(&pose);
    s.truth = world_.MakeGroundTruth();
    world_.ComputeGroundTruth(&s.truth);
  } else {
    std::lock_guard lock(mutex_);
    pose = published_pose_;
    s.truth = published_truth_;
  }
  s.time_ns = pose.time_ns;
  std::lock_guard render_lock(render_mutex_);
  Renderer& r = renderer();
  r.Render(pose, WorldView(world_.scene()), &s.world);
  r.RenderStereo(pose, &s.left, &s.right);
  return s;
}

void Simulation::Start() {
  if (!options_.paced || running_.load()) return;
  stop_ = false;
  running_ = true;
  stepper_ = std::thread(&Simulation::SteppingThread, this);
  if (options_.render) render_thread_ = std::thread(&Simulation::RenderingThread, this);
}

void Simulation::Stop() {
  if (!options_.paced || !running_.load()) return;
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  render_wanted_.notify_all();
  if (stepper_.joinable()) stepper_.join();
  if (render_thread_.joinable()) render_thread_.join();
  running_ = false;
}

void Simulation::SteppingThread() {
  pthread_setname_np(pthread_self(), "sim-step");  // for top -H, ps -L
  ode::EnsureInitialised();
  const double factor = options_.real_time_factor;
  const std::int64_t wall0 = rt::MonotonicNanos();
  const std::int64_t sim0 = world_.time_ns();
  const std::int64_t step = world_.step_ns();
  std::int64_t next_truth = sim0;
  if (options_.render && next_frame_ == 0) ProduceFrame();
  while (!stop_.load(std::memory_order_relaxed)) {
    const std::int64_t sim_next = world_.time_ns() + step;
    const auto due =
        wall0 + static_cast<std::int64_t>(static_cast<double>(sim_next - sim0) / factor);
    const std::int64_t now = rt::MonotonicNanos();
    if (now < due) {
      const timespec t = rt::ToTimespec(due);
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &t, nullptr);
      continue;
    }
    if (now - due > max_lag_ns_.load(std::memory_order_relaxed)) {
      max_lag_ns_.store(now - due, std::memory_order_relaxed);
    }
    if (!StepOnce()) break;
    PublishStates();
    if (world_.time_ns() >= next_truth) {
      PublishTruth();
      next_truth += kTruthPeriodNs;
    }
  }
}

void Simulation::RenderingThread() {
  pthread_setname_np(pthread_self(), "sim-render");
  Pending local;
  while (true) {
    {
      std::unique_lock lock(mutex_);
      render_wanted_.wait(lock, [&] { return pending_.ready || stop_.load(); });
      if (!pending_.ready) break;  // stopping, nothing left to render
      std::swap(local.pose, pending_.pose);
      std::swap(local.truth, pending_.truth);
      local.index = pending_.index;
      pending_.ready = false;
    }
    render_taken_.notify_one();
    Deliver(local.pose, local.truth, local.index);
  }
}

}  // namespace cubreach::sim
