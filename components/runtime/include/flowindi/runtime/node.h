// A node: one DDS participant with its clock, logger, health publication and typed endpoints.
//
//   Node node("controller", options);
//   auto command = node.Advertise<flowindi_msgs::msg::CommandPubSubType>(topic::kControlCommand);
//   auto flow = node.Subscribe<flowindi_msgs::msg::FlowStatePubSubType>(
//       topic::kFlowState, [&](const FlowState& s, const SampleMeta&) { ... });
//
// Topic names get the vehicle namespace and the rt/ prefix, and each topic its QoS preset, from
// topics.h. Keep endpoints as members declared after the Node so they are destroyed first.
#pragma once

#include <atomic>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <thread>

#include "flowindi/config/node.pb.h"
#include "flowindi/runtime/cli.h"
#include "flowindi/runtime/clock.h"
#include "flowindi/runtime/config.h"
#include "flowindi/runtime/logging.h"
#include "flowindi/runtime/participant.h"
#include "flowindi/runtime/pubsub.h"
#include "flowindi/runtime/time_base.h"
#include "flowindi/runtime/topics.h"

namespace flowindi_msgs::msg {
class ClockPubSubType;
class HealthPubSubType;
}  // namespace flowindi_msgs::msg

namespace flowindi::runtime {

class ProcessBus;

enum class HealthState : std::uint8_t {
  kStarting = 0,
  kOk = 1,
  kDegraded = 2,
  kError = 3,
  kStopping = 4,
};

class Node {
 public:
  // Creates the participant from options.profile(); throws ConfigError for a missing profile
  // and std::runtime_error if DDS refuses it. Starts the health publication. With a bus (a
  // component in a composed process, component.h) the node shares the process's participant,
  // and its endpoints pass samples to the process's other nodes directly (local_bus.h).
  Node(std::string name, const flowindi::config::NodeOptions& options,
       ProcessBus* bus = nullptr);
  ~Node();
  Node(const Node&) = delete;
  Node& operator=(const Node&) = delete;

  template <class PubSubType>
  std::unique_ptr<Publisher<PubSubType>> Advertise(std::string_view topic_name,
                                                   const QosOverrides& overrides = {}) {
    return std::make_unique<Publisher<PubSubType>>(participant_.get(), DdsTopic(topic_name),
                                                   QosFor(topic_name, overrides), &counters_,
                                                   local_);
  }

  template <class PubSubType>
  std::unique_ptr<Subscription<PubSubType>> Subscribe(
      std::string_view topic_name, typename Subscription<PubSubType>::Callback on_sample,
      const QosOverrides& overrides = {}) {
    return std::make_unique<Subscription<PubSubType>>(participant_.get(), DdsTopic(topic_name),
                                                      QosFor(topic_name, overrides), &counters_,
                                                      std::move(on_sample), local_);
  }

  // "rt/<vehicle>/<name>"; throws std::invalid_argument for a name not in topics.h.
  std::string DdsTopic(std::string_view topic_name) const;
  QosSettings QosFor(std::string_view topic_name, const QosOverrides& overrides) const;

  const std::string& name() const { return name_; }
  const std::string& vehicle() const { return options_.vehicle(); }
  const flowindi::config::NodeOptions& options() const { return options_; }
  const Clock& clock() const { return *clock_; }
  const Logger& log() const { return logger_; }
  Participant& participant() { return *participant_; }
  TrafficCounters& counters() { return counters_; }

  // Health publication: state and a one-line detail, sent every health_period_s and at once
  // when the state changes. Once the time base is found wrong (below) the health stays ERROR
  // with that problem as its detail.
  void SetHealth(HealthState state, std::string_view detail);
  void CountFault(std::uint64_t n = 1) { counters_.faults.fetch_add(n); }

  // For a node that compares input stamps with its clock (runtime/time_base.h): call once at
  // set-up, then CheckStamp() with each stamp compared (from any thread, no I/O). The first
  // problem is logged as an error (event "time_base", the line naming the fix) and put on
  // health, which the console shows.
  void WatchTimeBase();
  void CheckStamp(std::int64_t stamp_ns);
  std::optional<TimeBaseProblem> time_base_problem() const { return time_base_.problem(); }

 private:
  void HealthLoop();
  void PublishHealth();
  void NoteTimeBase();  // wakes the health thread when a problem was just found
  void ReportTimeBase();         // health thread: logs the problem once, holds health at ERROR

  std::string name_;
  flowindi::config::NodeOptions options_;
  Logger logger_;
  std::unique_ptr<Clock> clock_;
  SimulationClock* sim_clock_ = nullptr;  // owned by clock_ when use_sim_time
  TrafficCounters counters_;
  std::shared_ptr<Participant> participant_;  // the process's, in a composed process
  LocalBus* local_ = nullptr;                 // the process's, in a composed process
  std::unique_ptr<Publisher<flowindi_msgs::msg::HealthPubSubType>> health_pub_;
  std::unique_ptr<Subscription<flowindi_msgs::msg::ClockPubSubType>> clock_sub_;
  TimeBaseMonitor time_base_;
  // sim/clock for a node on its own clock that watches its time base
  std::unique_ptr<Subscription<flowindi_msgs::msg::ClockPubSubType>> time_base_sub_;
  std::atomic<bool> time_base_found_{false};

  std::mutex health_mutex_;
  std::condition_variable health_cv_;
  HealthState health_state_ = HealthState::kStarting;
  std::string health_detail_ = "starting";
  bool health_dirty_ = true;
  bool stopping_ = false;
  bool time_base_reported_ = false;
  std::uint64_t health_sequence_ = 0;
  std::int64_t started_monotonic_ns_ = 0;
  std::thread health_thread_;
};

// A node's configuration file with its NodeOptions resolved against the command line.
template <class Config>
struct NodeConfig {
  Config config;                       // as read (defaults if no --config was given)
  ConfigLocations locations;           // where each field was set
  flowindi::config::NodeOptions node;  // config.node() with command-line overrides
};

// Reads --config (if given) into Config, which must have a `node` field of NodeOptions, checks
// the node options with their file positions, and applies the command-line overrides.
// The file is `config_path` (empty: defaults), e.g. one of a container's --component files.
template <class Config>
NodeConfig<Config> LoadNodeConfig(const NodeApp& app, const std::string& config_path,
                                  std::string_view component) {
  NodeConfig<Config> out;
  if (!config_path.empty()) LoadTextConfig(config_path, &out.config, &out.locations);
  try {
    ValidateNodeOptions(out.config.node());
  } catch (const std::invalid_argument& error) {
    throw LocateValidationError(out.config, out.locations, component, error);
  }
  out.node = app.ResolveNodeOptions(out.config.node());
  return out;
}
template <class Config>
NodeConfig<Config> LoadNodeConfig(const NodeApp& app, std::string_view component) {
  return LoadNodeConfig<Config>(app, app.config_path(), component);
}

}  // namespace flowindi::runtime
