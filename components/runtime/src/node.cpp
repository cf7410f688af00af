#include "flowindi/runtime/node.h"

#include <algorithm>
#include <chrono>

#include "flowindi/runtime/component.h"
#include "flowindi_msgs/msg/ClockPubSubTypes.h"
#include "flowindi_msgs/msg/HealthPubSubTypes.h"

namespace flowindi::runtime {
namespace {

template <std::size_t N>
void CopyString(std::array<char, N>* out, std::string_view text) {
  out->fill('\0');
  std::copy_n(text.begin(), std::min(text.size(), N - 1), out->begin());
}

}  // namespace

Node::Node(std::string name, const flowindi::config::NodeOptions& options, ProcessBus* bus)
    : name_(std::move(name)),
      options_(options),
      logger_(name_),
      time_base_(options.use_sim_time()) {
  ValidateVehicleNamespace(options_.vehicle());
  if (options_.use_sim_time()) {
    auto sim = std::make_unique<SimulationClock>();
    sim_clock_ = sim.get();
    clock_ = std::move(sim);
  } else {
    clock_ = std::make_unique<MonotonicClock>();
  }
  started_monotonic_ns_ = MonotonicClock().NowNs();
  if (bus != nullptr) {
    participant_ = bus->ParticipantFor(options_, name_);
    local_ = &bus->local();
  } else {
    participant_ = std::make_shared<Participant>(name_, options_);
  }
  health_pub_ = Advertise<flowindi_msgs::msg::HealthPubSubType>(topic::kHealth);
  if (sim_clock_ != nullptr) {
    clock_sub_ = Subscribe<flowindi_msgs::msg::ClockPubSubType>(
        topic::kSimClock, [this](const flowindi_msgs::msg::Clock& sample, const SampleMeta&) {
          sim_clock_->Advance(sample.stamp_ns());
        });
  }
  logger_.Info("node_started", {{"vehicle", options_.vehicle()},
                                {"domain", options_.domain_id()},
                                {"profile", participant_->profile().file},
                                {"sim_time", options_.use_sim_time()},
                                {"security_role", participant_->security_role().empty()
                                                      ? std::string("none")
                                                      : participant_->security_role()}});
  health_thread_ = std::thread([this] { HealthLoop(); });
}

Node::~Node() {
  {
    std::lock_guard<std::mutex> lock(health_mutex_);
    health_state_ = HealthState::kStopping;
    health_detail_ = "stopping";
    stopping_ = true;
  }
  health_cv_.notify_all();
  if (health_thread_.joinable()) health_thread_.join();
  PublishHealth();
  time_base_sub_.reset();
  clock_sub_.reset();
  health_pub_.reset();
  participant_.reset();
  logger_.Info("node_stopped", {{"messages_in", counters_.messages_in.load()},
                                {"messages_out", counters_.messages_out.load()},
                                {"faults", counters_.faults.load()}});
}

std::string Node::DdsTopic(std::string_view topic_name) const {
  if (!FindTopic(topic_name)) {
    throw std::invalid_argument("unknown topic '" + std::string(topic_name) + "'");
  }
  return DdsTopicName(options_.vehicle(), topic_name);
}

QosSettings Node::QosFor(std::string_view topic_name, const QosOverrides& overrides) const {
  const std::optional<TopicSpec> spec = FindTopic(topic_name);
  if (!spec) throw std::invalid_argument("unknown topic '" + std::string(topic_name) + "'");
  return WithOverrides(SettingsOf(spec->qos), overrides);
}

void Node::SetHealth(HealthState state, std::string_view detail) {
  bool changed = false;
  std::string held_detail;
  {
    std::lock_guard<std::mutex> lock(health_mutex_);
    if (time_base_reported_ && state != HealthState::kStopping) {
      state = HealthState::kError;
      held_detail = time_base_.problem()->health;
      detail = held_detail;
    }
    changed = state != health_state_;
    health_state_ = state;
    health_detail_ = std::string(detail);
    health_dirty_ = health_dirty_ || changed;
  }
  if (changed) {
    health_cv_.notify_all();
    const LogLevel level = state == HealthState::kError      ? LogLevel::kError
                           : state == HealthState::kDegraded ? LogLevel::kWarn
                                                             : LogLevel::kInfo;
    logger_.Log(level, "health", {{"state", static_cast<int>(state)}, {"detail", detail}});
  }
}

void Node::HealthLoop() {
  const auto period = std::chrono::duration<double>(options_.health_period_s());
  std::unique_lock<std::mutex> lock(health_mutex_);
  while (!stopping_) {
    health_cv_.wait_for(lock, period, [this] { return stopping_ || health_dirty_; });
    if (stopping_) break;
    health_dirty_ = false;
    const bool report_time_base = time_base_found_.load() && !time_base_reported_;
    lock.unlock();
    if (report_time_base) ReportTimeBase();
    PublishHealth();
    lock.lock();
  }
}

void Node::WatchTimeBase() {
  if (options_.use_sim_time() || time_base_sub_) return;
  time_base_sub_ = Subscribe<flowindi_msgs::msg::ClockPubSubType>(
      topic::kSimClock, [this](const flowindi_msgs::msg::Clock& sample, const SampleMeta&) {
        time_base_.OnSimClock(sample.stamp_ns(), MonotonicClock().NowNs());
        NoteTimeBase();
      });
}

void Node::CheckStamp(std::int64_t stamp_ns) {
  if (time_base_found_.load(std::memory_order_relaxed)) return;
  time_base_.OnStamp(stamp_ns, clock_->NowNs(), clock_->Started());
  NoteTimeBase();
}

void Node::NoteTimeBase() {
  if (time_base_found_.load() || !time_base_.has_problem()) return;
  time_base_found_.store(true);
  {
    std::lock_guard<std::mutex> lock(health_mutex_);
    health_dirty_ = true;
  }
  health_cv_.notify_all();
}

void Node::ReportTimeBase() {
  const TimeBaseProblem problem = *time_base_.problem();
  logger_.Error("time_base", {{"detail", problem.detail}});
  {
    std::lock_guard<std::mutex> lock(health_mutex_);
    time_base_reported_ = true;
  }
  SetHealth(HealthState::kError, problem.health);
}

void Node::PublishHealth() {
  if (!health_pub_) return;
  flowindi_msgs::msg::Health health;
  {
    std::lock_guard<std::mutex> lock(health_mutex_);
    health.sequence_number(health_sequence_++);
    health.state(static_cast<std::uint8_t>(health_state_));
    CopyString(&health.detail(), health_detail_);
  }
  health.stamp_ns(clock_->NowNs());
  health.messages_in(counters_.messages_in.load());
  health.messages_out(counters_.messages_out.load());
  health.faults(counters_.faults.load());
  health.incompatible_qos(static_cast<std::uint32_t>(participant_->incompatible_qos_events()));
  health.uptime_s(static_cast<double>(MonotonicClock().NowNs() - started_monotonic_ns_) * 1e-9);
  CopyString(&health.node(), name_);
  health_pub_->Publish(health);
}

}  // namespace flowindi::runtime
