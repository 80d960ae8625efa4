#include "apps/cubreachd/vision_worker.h"

#include <pthread.h>

#include <chrono>
#include <stdexcept>
#include <utility>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "core/config_schema.h"
#include "vision/color_database.h"
#include "vision/pipeline.h"

namespace cubreach::daemon {

std::unique_ptr<vision::Pipeline> VisionWorker::MakePipeline(const app::VisionConfig& vision) {
  if (vision.objects.size() != 6) {
    throw config::ConfigError("", 0, 0, "vision.objects",
                              fmt::format("the ball and the five hand markers (6 objects) are "
                                          "needed, {} given",
                                          vision.objects.size()));
  }
  const vision::ColorDatabase db = vision::ColorDatabase::Load(vision.colors);
  for (std::size_t i = 0; i < vision.objects.size(); ++i) {
    if (db.Find(vision.objects[i].color) == nullptr) {
      throw config::ConfigError("", 0, 0, fmt::format("vision.objects[{}].color", i),
                                fmt::format("'{}' is not in the colour database {}",
                                            vision.objects[i].color, vision.colors.string()));
    }
  }
  vision::PipelineConfig pipeline;
  pipeline.objects = vision.objects;
  pipeline.method = vision.method;
  try {
    return std::make_unique<vision::Pipeline>(db, pipeline);
  } catch (const std::invalid_argument& e) {
    throw config::ConfigError("", 0, 0, "vision.objects", e.what());
  }
}

VisionWorker::VisionWorker(const app::VisionConfig& vision,
                           std::unique_ptr<vision::Pipeline> pipeline, hal::StereoCamera* cameras,
                           rt::EventLog* events,
                           rt::TripleBuffer<vision::StereoDetections>& detections,
                           rt::TripleBuffer<control::VisionHints>& hints,
                           const std::array<int, 5>& marker_objects)
    : grab_timeout_s_(vision.grab_timeout_s),
      search_windows_at_start_(vision.search_windows),
      window_half_size_px_at_start_(vision.window_half_size_px),
      has_vision_(pipeline != nullptr),
      cameras_(cameras),
      events_(events),
      detections_(detections),
      hints_(hints),
      marker_objects_(marker_objects),
      pipeline_(std::move(pipeline)) {
  if (has_vision_) colors_ = vision.colors.string();
}

VisionWorker::~VisionWorker() {
  Stop();
}

void VisionWorker::Start() {
  if (thread_.joinable() || cameras_ == nullptr || pipeline_ == nullptr) return;
  thread_ = std::jthread([this](std::stop_token stop) { Loop(stop); });
}

void VisionWorker::Stop() {
  if (!thread_.joinable()) return;
  thread_.request_stop();
  thread_.join();
}

void VisionWorker::Loop(std::stop_token stop) {
  pthread_setname_np(pthread_self(), "cubreachd-vis");
  const auto timeout_ns = static_cast<std::int64_t>(grab_timeout_s_ * 1e9);
  hal::StereoFrame frame;
  vision::StereoDetections detections;
  std::array<vision::EyeWindows, 2> windows{};
  bool search_windows = search_windows_at_start_;
  double window_half_size_px = window_half_size_px_at_start_;
  while (!stop.stop_requested()) {
    if (next_pending_.load(std::memory_order_acquire)) {
      std::unique_ptr<Settings> next;
      {
        const std::lock_guard lock(next_mutex_);
        next = std::move(next_);
        next_pending_.store(false, std::memory_order_release);
      }
      if (next != nullptr) {
        std::swap(pipeline_, next->pipeline);  // the old one goes with `next`, here
        search_windows = next->search_windows;
        window_half_size_px = next->window_half_size_px;
        {
          const std::lock_guard lock(info_mutex_);
          colors_ = next->colors;
        }
        spdlog::info("cubreachd: vision: reloaded settings in use from frame {}", frames_.load());
        retunes_.fetch_add(1, std::memory_order_release);
      }
    }
    const hal::Status grabbed = cameras_->Grab(&frame, timeout_ns);
    if (grabbed == hal::Status::kTimeout) {
      grab_timeouts_.fetch_add(1, std::memory_order_relaxed);
      continue;
    }
    if (grabbed != hal::Status::kOk) {
      if (!camera_gone_.load(std::memory_order_relaxed)) {  // only this thread writes it
        std::string why = cameras_->last_error();
        if (why.empty()) why = hal::ToString(grabbed);
        spdlog::error("cubreachd: vision: the cameras failed ({}); asking again every 100 ms", why);
        {
          const std::lock_guard lock(info_mutex_);
          camera_error_ = std::move(why);
        }
        // After the reason: `status` never shows the failure with the previous one (or none).
        camera_gone_.store(true);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      continue;
    }
    if (camera_gone_.exchange(false) && events_ != nullptr) {
      events_->Post(log::Level::kInfo, "vision: frames again from sequence {}",
                    static_cast<double>(frame.sequence));
    }
    hints_.Update();
    const bool use_windows =
        search_windows && control::MarkerSearchWindows(hints_.read_buffer(), marker_objects_,
                                                       window_half_size_px, &windows);
    const auto t0 = std::chrono::steady_clock::now();
    pipeline_->Detect(frame, use_windows ? &windows : nullptr, &detections);
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (ms > detect_ms_max_.load(std::memory_order_relaxed)) detect_ms_max_.store(ms);
    detections_.Write(detections);
    last_capture_ns_.store(frame.capture_ns(), std::memory_order_release);
    frames_.fetch_add(1, std::memory_order_relaxed);
    std::shared_ptr<FrameSink> sink;
    {
      const std::lock_guard lock(sink_mutex_);
      sink = sink_;
    }
    if (sink != nullptr) sink->Offer(frame);
  }
}

void VisionWorker::SetFrameSink(std::shared_ptr<FrameSink> sink) {
  const std::lock_guard lock(sink_mutex_);
  sink_ = std::move(sink);
}

void VisionWorker::RetuneVision(const app::VisionConfig& vision) {
  if (!has_vision_) {  // (pipeline_ is the vision thread's)
    throw config::ConfigError("", 0, 0, "vision.colors",
                              "the daemon started without vision: needs a restart");
  }
  auto next = std::make_unique<Settings>();
  next->pipeline = MakePipeline(vision);
  next->search_windows = vision.search_windows;
  next->window_half_size_px = vision.window_half_size_px;
  next->colors = vision.colors.string();
  const std::lock_guard lock(next_mutex_);
  next_ = std::move(next);  // an earlier one not taken yet is replaced
  next_pending_.store(true, std::memory_order_release);
}

double VisionWorker::age_s(std::int64_t now_ns) const {
  const std::int64_t last = last_capture_ns();
  if (last == std::numeric_limits<std::int64_t>::min()) {
    return std::numeric_limits<double>::infinity();
  }
  return static_cast<double>(now_ns - last) * 1e-9;
}

VisionStats VisionWorker::Stats() const {
  VisionStats s;
  s.running = thread_.joinable();
  s.reloads = retunes_.load(std::memory_order_acquire);
  s.frames = frames_.load();
  s.grab_timeouts = grab_timeouts_.load();
  s.cameras_failed = camera_gone_.load();
  s.detect_ms_max = detect_ms_max_.load();
  const std::lock_guard lock(info_mutex_);
  s.colors = colors_;
  s.camera_error = camera_error_;
  return s;
}

}  // namespace cubreach::daemon
