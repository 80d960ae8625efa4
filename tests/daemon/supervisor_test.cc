// The supervisor's transition table: every request in every state is accepted into the
// documented state or refused with a reason; a fault forces FAULT from every state, and only
// a command leaves it; every transition is kept and logged.

#include "apps/cubreachd/supervisor.h"

#include <gtest/gtest.h>
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

namespace cubreach::daemon {
namespace {

using S = SupervisorState;
using T = Trigger;

constexpr S kAllStates[] = {S::kIdle,     S::kBabbling, S::kTraining, S::kReady,
                            S::kTracking, S::kReaching, S::kHold,     S::kFault};
constexpr T kAllRequests[] = {T::kBabble,         T::kTrain,    T::kTrack,        T::kReach,
                              T::kHold,           T::kIdle,     T::kBabblingDone, T::kTrainingDone,
                              T::kTrainingFailed, T::kReachDone};

// Brings a supervisor (with a dataset and a model) into `state` the way the daemon would.
Supervisor InState(S state) {
  Supervisor s;
  s.SetDatasetAvailable(true);
  s.SetModelAvailable(true);
  auto request = [&](T t) { ASSERT_TRUE(s.Request(t, 0).accepted) << ToString(t); };
  switch (state) {
    case S::kIdle:
      break;
    case S::kBabbling:
      request(T::kBabble);
      break;
    case S::kTraining:
      request(T::kTrain);
      break;
    case S::kReady:
      request(T::kTrain);
      request(T::kTrainingDone);
      break;
    case S::kTracking:
      request(T::kTrack);
      break;
    case S::kReaching:
      request(T::kReach);
      break;
    case S::kHold:
      request(T::kHold);
      break;
    case S::kFault:
      s.OnFault(control::FaultCause::kJointFault, 0);
      break;
  }
  EXPECT_EQ(s.state(), state);
  return s;
}

// The table as docs/daemon.md states it: the state a request leads to, or nothing when it is
// refused (dataset and model available).
std::optional<S> Expected(S from, T request) {
  using Row = std::map<T, S>;
  static const std::map<S, Row> kAllowed{
      {S::kIdle,
       {{T::kBabble, S::kBabbling},
        {T::kTrain, S::kTraining},
        {T::kTrack, S::kTracking},
        {T::kReach, S::kReaching},
        {T::kHold, S::kHold},
        {T::kIdle, S::kIdle}}},
      {S::kBabbling, {{T::kHold, S::kHold}, {T::kIdle, S::kIdle}, {T::kBabblingDone, S::kHold}}},
      {S::kTraining,
       {{T::kHold, S::kHold},
        {T::kIdle, S::kIdle},
        {T::kTrainingDone, S::kReady},
        {T::kTrainingFailed, S::kHold}}},
      {S::kReady,
       {{T::kBabble, S::kBabbling},
        {T::kTrain, S::kTraining},
        {T::kTrack, S::kTracking},
        {T::kReach, S::kReaching},
        {T::kHold, S::kHold},
        {T::kIdle, S::kIdle}}},
      {S::kTracking, {{T::kReach, S::kReaching}, {T::kHold, S::kHold}, {T::kIdle, S::kIdle}}},
      {S::kReaching,
       {{T::kTrack, S::kTracking},
        {T::kHold, S::kHold},
        {T::kIdle, S::kIdle},
        {T::kReachDone, S::kHold}}},
      {S::kHold,
       {{T::kBabble, S::kBabbling},
        {T::kTrain, S::kTraining},
        {T::kTrack, S::kTracking},
        {T::kReach, S::kReaching},
        {T::kHold, S::kHold},
        {T::kIdle, S::kIdle}}},
      {S::kFault, {{T::kHold, S::kHold}, {T::kIdle, S::kIdle}}},
  };
  const Row& row = kAllowed.at(from);
  const auto it = row.find(request);
  if (it == row.end()) return std::nullopt;
  return it->second;
}

TEST(Supervisor, StartsIdleWithNoHistory) {
  Supervisor s;
  EXPECT_EQ(s.state(), S::kIdle);
  EXPECT_EQ(s.num_transitions(), 0u);
  std::array<Transition, 4> out{};
  EXPECT_EQ(s.RecentTransitions(out), 0u);
}

TEST(Supervisor, EveryRequestInEveryStateFollowsTheTable) {
  int accepted = 0, refused = 0;
  for (S from : kAllStates) {
    for (T request : kAllRequests) {
      Supervisor s = InState(from);
      const std::uint64_t before = s.num_transitions();
      const Decision d = s.Request(request, 100);
      const std::optional<S> expected = Expected(from, request);
      const std::string where = std::string(ToString(request)) + " in " + ToString(from);
      ASSERT_EQ(d.accepted, expected.has_value()) << where << ": " << d.reason;
      if (d.accepted) {
        ++accepted;
        EXPECT_EQ(d.state, *expected) << where;
        EXPECT_EQ(s.state(), *expected) << where;
        // A transition is recorded exactly when the state changed.
        EXPECT_EQ(s.num_transitions(), before + (*expected != from ? 1 : 0)) << where;
        if (*expected == from) {
          EXPECT_STRNE(d.reason, "") << where << " says why nothing changed";
        }
      } else {
        ++refused;
        EXPECT_EQ(s.state(), from) << where;
        EXPECT_EQ(d.state, from) << where;
        EXPECT_EQ(s.num_transitions(), before) << where;
        EXPECT_STRNE(d.reason, "") << where << " is refused without a reason";
      }
    }
  }
  EXPECT_EQ(accepted + refused, 80);
  EXPECT_EQ(accepted, 34);
}

TEST(Supervisor, RefusalsSayWhy) {
  EXPECT_STREQ(InState(S::kBabbling).Request(T::kBabble, 0).reason, "already babbling");
  EXPECT_STREQ(InState(S::kTracking).Request(T::kBabble, 0).reason,
               "tracking is running: hold or idle first");
  EXPECT_STREQ(InState(S::kFault).Request(T::kReach, 0).reason,
               "in FAULT: acknowledge it with hold or idle first");
  EXPECT_STREQ(InState(S::kIdle).Request(T::kReachDone, 0).reason, "no reach is running");
  EXPECT_NE(std::string(InState(S::kTraining).Request(T::kTrack, 0).reason).find("training"),
            std::string::npos);
}

TEST(Supervisor, TrainingNeedsADatasetAndReachingAModel) {
  Supervisor s;
  Decision d = s.Request(T::kTrain, 1);
  EXPECT_FALSE(d.accepted);
  EXPECT_STREQ(d.reason, "no babbling dataset: babble first");
  d = s.Request(T::kReach, 1);
  EXPECT_FALSE(d.accepted);
  EXPECT_STREQ(d.reason, "no trained model: train first");
  // The gaze needs no model: tracking is open from the start.
  ASSERT_TRUE(s.Request(T::kTrack, 1).accepted);
  ASSERT_TRUE(s.Request(T::kIdle, 1).accepted);
  // Babbling to its end provides the dataset; training to its end the model.
  ASSERT_TRUE(s.Request(T::kBabble, 2).accepted);
  ASSERT_TRUE(s.Request(T::kBabblingDone, 3).accepted);
  EXPECT_TRUE(s.has_dataset());
  EXPECT_EQ(s.state(), S::kHold);
  EXPECT_FALSE(s.Request(T::kReach, 4).accepted);
  ASSERT_TRUE(s.Request(T::kTrain, 5).accepted);
  ASSERT_TRUE(s.Request(T::kTrainingDone, 6).accepted);
  EXPECT_TRUE(s.has_model());
  EXPECT_EQ(s.state(), S::kReady);
  EXPECT_TRUE(s.Request(T::kTrack, 7).accepted);
  EXPECT_TRUE(s.Request(T::kReach, 8).accepted);
  EXPECT_EQ(s.state(), S::kReaching);
  // A failed training does not make a model.
  Supervisor f;
  f.SetDatasetAvailable(true);
  ASSERT_TRUE(f.Request(T::kTrain, 1).accepted);
  ASSERT_TRUE(f.Request(T::kTrainingFailed, 2).accepted);
  EXPECT_FALSE(f.has_model());
  EXPECT_EQ(f.state(), S::kHold);
}

TEST(Supervisor, AFaultForcesFaultFromEveryStateAndKeepsItsCause) {
  for (S from : kAllStates) {
    Supervisor s = InState(from);
    const std::uint64_t before = s.num_transitions();
    s.OnFault(control::FaultCause::kStaleVision, 42);
    EXPECT_EQ(s.state(), S::kFault) << ToString(from);
    std::array<Transition, 1> last{};
    ASSERT_EQ(s.RecentTransitions(last), 1u);
    if (from == S::kFault) {
      // Already in FAULT: no new transition, the first cause stays.
      EXPECT_EQ(s.num_transitions(), before);
      EXPECT_EQ(last[0].fault_cause, control::FaultCause::kJointFault);
    } else {
      EXPECT_EQ(s.num_transitions(), before + 1) << ToString(from);
      EXPECT_EQ(last[0].from, from);
      EXPECT_EQ(last[0].to, S::kFault);
      EXPECT_EQ(last[0].trigger, T::kFault);
      EXPECT_EQ(last[0].fault_cause, control::FaultCause::kStaleVision);
      EXPECT_EQ(last[0].cycle, 42u);
    }
  }
}

TEST(Supervisor, OnlyACommandLeavesFault) {
  Supervisor s = InState(S::kReaching);
  s.OnFault(control::FaultCause::kModelOutput, 10);
  // Neither the activities' completions nor other requests leave FAULT.
  for (T t : kAllRequests) {
    if (t == T::kHold || t == T::kIdle) continue;
    EXPECT_FALSE(s.Request(t, 11).accepted) << ToString(t);
    EXPECT_EQ(s.state(), S::kFault) << ToString(t);
  }
  EXPECT_FALSE(s.Evaluate(T::kFault).accepted);
  const Decision d = s.Request(T::kIdle, 12);
  EXPECT_TRUE(d.accepted);
  EXPECT_EQ(s.state(), S::kIdle);
  std::array<Transition, 1> last{};
  s.RecentTransitions(last);
  EXPECT_EQ(last[0].from, S::kFault);
  EXPECT_EQ(last[0].to, S::kIdle);
  EXPECT_EQ(last[0].trigger, T::kIdle);
}

TEST(Supervisor, EvaluateDecidesWithoutActing) {
  Supervisor s;
  const Decision d = s.Evaluate(T::kHold);
  EXPECT_TRUE(d.accepted);
  EXPECT_EQ(d.state, S::kHold);
  EXPECT_EQ(s.state(), S::kIdle);
  EXPECT_EQ(s.num_transitions(), 0u);
}

TEST(Supervisor, KeepsTheLastTransitionsNewestFirst) {
  Supervisor s;
  // 20 transitions: IDLE -> HOLD -> IDLE -> …
  for (std::uint64_t c = 1; c <= 20; ++c)
    ASSERT_TRUE(s.Request(c % 2 ? T::kHold : T::kIdle, c).accepted);
  EXPECT_EQ(s.num_transitions(), 20u);
  std::array<Transition, 32> out{};
  ASSERT_EQ(s.RecentTransitions(out), kTransitionHistory);
  for (std::size_t i = 0; i < kTransitionHistory; ++i) {
    EXPECT_EQ(out[i].cycle, 20u - i) << i;
    EXPECT_EQ(out[i].to, (20 - i) % 2 ? S::kHold : S::kIdle) << i;
  }
  std::array<Transition, 3> few{};
  ASSERT_EQ(s.RecentTransitions(few), 3u);
  EXPECT_EQ(few[2].cycle, 18u);
}

TEST(Supervisor, EveryTransitionAndRefusalIsLoggedByNameOutsideTheCycle) {
  std::ostringstream text;
  auto logger = std::make_shared<spdlog::logger>(
      "supervisor-test", std::make_shared<spdlog::sinks::ostream_sink_mt>(text));
  logger->set_pattern("%v");
  logger->set_level(spdlog::level::trace);
  const auto previous = spdlog::default_logger();
  spdlog::set_default_logger(logger);

  rt::EventLog events;
  Supervisor s(&events);
  s.Request(T::kHold, 7);
  s.Request(T::kBabble, 8);
  s.Request(T::kBabble, 9);
  s.OnFault(control::FaultCause::kJointFault, 10);
  s.Request(T::kIdle, 11);
  EXPECT_EQ(text.str(), "") << "nothing is formatted before the drain";
  EXPECT_EQ(events.Drain(), 5u);
  spdlog::set_default_logger(previous);

  const std::string log = text.str();
  for (const char* line : {"supervisor: IDLE -> HOLD (command 'hold') at cycle 7",
                           "supervisor: HOLD -> BABBLING (command 'babble') at cycle 8",
                           "supervisor: command 'babble' refused in BABBLING at cycle 9",
                           "supervisor: BABBLING -> FAULT (joint fault) at cycle 10",
                           "supervisor: FAULT -> IDLE (command 'idle') at cycle 11"}) {
    EXPECT_NE(log.find(line), std::string::npos) << line << "\nin:\n" << log;
  }
}

}  // namespace
}  // namespace cubreach::daemon
