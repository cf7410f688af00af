// The estimator component (flowindi_estimator alone, or in a container): subscribes flow/raw (vision), publishes flow/state (controller): the
// filtered optical flow y, its derivative y-dot and their validity, one flow/state per
// flow/raw with that sample's source stamp (DESIGN.md §7 lockstep).
#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>

#include "estimator_component.h"
#include "estimator_config.h"
#include "flowindi/config/estimator.pb.h"
#include "flowindi/estimator/flow_estimator.h"
#include "flowindi/runtime/node.h"
#include "flowindi/runtime/shutdown.h"
#include "flowindi_msgs/msg/FlowRawPubSubTypes.h"
#include "flowindi_msgs/msg/FlowStatePubSubTypes.h"

namespace {

namespace rt = flowindi::runtime;
namespace msg = flowindi_msgs::msg;
using flowindi::estimator::FlowEstimate;
using flowindi::estimator::FlowEstimator;
using flowindi::estimator::FlowEstimatorParams;
using flowindi::estimator::FlowMeasurement;
using flowindi::estimator::FlowStatus;

static_assert(static_cast<std::uint8_t>(FlowStatus::kValid) == msg::FLOW_INVALID_NONE);
static_assert(static_cast<std::uint8_t>(FlowStatus::kFirstFrame) == msg::FLOW_INVALID_FIRST_FRAME);
static_assert(static_cast<std::uint8_t>(FlowStatus::kLowTexture) == msg::FLOW_INVALID_LOW_TEXTURE);
static_assert(static_cast<std::uint8_t>(FlowStatus::kTrackingLost) ==
              msg::FLOW_INVALID_TRACKING_LOST);
static_assert(static_cast<std::uint8_t>(FlowStatus::kBadTiming) == msg::FLOW_INVALID_BAD_TIMING);
static_assert(static_cast<std::uint8_t>(FlowStatus::kBadImage) == msg::FLOW_INVALID_BAD_IMAGE);
static_assert(static_cast<std::uint8_t>(FlowStatus::kDivergence) == msg::FLOW_INVALID_DIVERGENCE);
static_assert(static_cast<std::uint8_t>(FlowStatus::kStale) == msg::FLOW_INVALID_STALE);
static_assert(static_cast<std::uint8_t>(FlowStatus::kOutlier) == msg::FLOW_INVALID_OUTLIER);
static_assert(static_cast<std::uint8_t>(FlowStatus::kNoRotation) == msg::FLOW_INVALID_NO_ROTATION);

FlowStatus StatusOf(const msg::FlowRaw& raw) {
  if (raw.valid() != 0) return FlowStatus::kValid;
  // An invalid sample without a known reason still must not be used.
  return raw.invalid_reason() > 0 && raw.invalid_reason() < flowindi::estimator::kFlowStatusCount
             ? static_cast<FlowStatus>(raw.invalid_reason())
             : FlowStatus::kBadImage;
}

struct Stats {
  std::uint64_t in = 0;
  std::uint64_t valid_out = 0;
  std::uint64_t invalid_out = 0;
  std::uint64_t last_reported_in = 0;
  std::uint64_t repeats = 0;  // flow/raw of the frame answered last, answered again
  std::uint64_t out_of_order = 0;  // flow/raw stamped before the last one: refused, unanswered
  FlowStatus last_status = FlowStatus::kFirstFrame;
  bool last_valid = false;
};

int Run(const rt::NodeConfig<flowindi::config::EstimatorConfig>& cfg,
        const FlowEstimatorParams& params, rt::ProcessBus* bus) {
  rt::Node node("estimator", cfg.node, bus);
  FlowEstimator estimator(params);
  std::mutex mutex;
  Stats stats;
  std::int64_t epoch_ns = 0;  // stamps become seconds relative to the first one
  std::uint64_t sequence = 0;
  msg::FlowState state;

  auto publisher = node.Advertise<msg::FlowStatePubSubType>(rt::topic::kFlowState);
  auto subscription = node.Subscribe<msg::FlowRawPubSubType>(
      rt::topic::kFlowRaw, [&](const msg::FlowRaw& raw, const rt::SampleMeta&) {
        std::lock_guard<std::mutex> lock(mutex);
        // The same frame again (a simulator repeats frame 0 until it is answered): the same
        // answer, and the filter left as it was, so a repeat changes nothing downstream.
        if (stats.in > 0 && raw.source_stamp_ns() == state.source_stamp_ns()) {
          ++stats.repeats;
          publisher->Publish(state);
          return;
        }
        if (stats.in == 0) epoch_ns = raw.source_stamp_ns();
        ++stats.in;
        FlowMeasurement m;
        m.stamp_s = static_cast<double>(raw.source_stamp_ns() - epoch_ns) * 1e-9;
        m.flow_radps =
            Eigen::Vector3d(raw.flow_radps()[0], raw.flow_radps()[1], raw.flow_radps()[2]);
        m.status = StatusOf(raw);
        const std::uint32_t refused_before = estimator.estimate().refused_count;
        const FlowEstimate& e = estimator.Step(m);
        // A broken sample (non-finite or implausible flow flagged valid, a stamp before the
        // last: reordered, or the source's clock gone back) is a fault on health. One stamped
        // before the last is not answered: a flow/state of an older frame would reach the
        // controller out of order.
        if (e.refused_count != refused_before) node.CountFault(e.refused_count - refused_before);
        if (e.status == FlowStatus::kBadTiming && e.refused_count != refused_before) {
          ++stats.out_of_order;
          return;
        }

        state.stamp_ns(raw.stamp_ns());
        state.source_stamp_ns(raw.source_stamp_ns());
        state.sequence_number(sequence++);
        for (int i = 0; i < 3; ++i) {
          const auto j = static_cast<std::size_t>(i);
          state.flow_radps()[j] = e.flow_radps(i);
          state.flow_rate_radps2()[j] = e.flow_rate_radps2(i);
          state.raw_flow_radps()[j] = raw.flow_radps()[j];
        }
        state.age_s(e.age_s);
        state.rejected_count(e.rejected_count);
        state.valid(e.valid ? 1 : 0);
        state.invalid_reason(static_cast<std::uint8_t>(e.status));
        publisher->Publish(state);
        if (e.valid) {
          ++stats.valid_out;
        } else {
          ++stats.invalid_out;
        }
        stats.last_status = e.status;
        stats.last_valid = e.valid;
      });

  node.log().Info("started", {{"lateral_cutoff_hz", params.filter.lateral_cutoff_hz},
                              {"divergence_cutoff_hz", params.filter.divergence_cutoff_hz},
                              {"derivative", params.derivative.method ==
                                                     flowindi::estimator::DerivativeMethod::kKalman
                                                 ? "kalman"
                                                 : "filtered_difference"},
                              {"timeout_s", params.validity.timeout_s}});
  node.SetHealth(rt::HealthState::kStarting, "waiting for flow/raw");
  auto next_report = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (!rt::ShutdownRequested()) {
    rt::WaitForShutdown(std::chrono::milliseconds(200));
    std::lock_guard<std::mutex> lock(mutex);
    if (stats.in == 0) continue;
    const std::string reason(flowindi::estimator::FlowStatusName(stats.last_status));
    if (stats.last_valid) {
      node.SetHealth(rt::HealthState::kOk, "flow valid");
    } else {
      node.SetHealth(rt::HealthState::kDegraded, "flow invalid: " + reason);
    }
    if (std::chrono::steady_clock::now() >= next_report) {
      next_report += std::chrono::seconds(5);
      node.log().Info("progress", {{"flow_raw_in", stats.in},
                                   {"valid_out", stats.valid_out},
                                   {"invalid_out", stats.invalid_out},
                                   {"rejected", estimator.estimate().rejected_count},
                                   {"restarts", estimator.estimate().restart_count},
                                   {"last_status", reason}});
    }
  }
  std::lock_guard<std::mutex> lock(mutex);
  node.log().Info("stopped", {{"flow_raw_in", stats.in},
                              {"repeated_frames", stats.repeats},
                              {"valid_out", stats.valid_out},
                              {"invalid_out", stats.invalid_out},
                              {"rejected", estimator.estimate().rejected_count},
                              {"refused", estimator.estimate().refused_count},
                              {"out_of_order", stats.out_of_order}});
  return rt::kExitOk;
}

}  // namespace

namespace flowindi::estimator {

const rt::ComponentSpec& EstimatorComponent() {
  static const rt::ComponentSpec spec{
      "estimator", "flowindi_estimator",
      "Optical-flow estimator: filters the raw flow of each frame (flow/raw, from the vision) "
      "with a second-order Butterworth low-pass, gates outliers of the divergence, derives the "
      "rate y-dot that INDI needs, and publishes flow/state for the controller, one sample per "
      "raw sample, with its source stamp. Runs with built-in defaults without --config; see "
      "deploy/config/estimator.pbtxt for every setting.",
      false, [](const rt::ComponentContext& context) -> rt::ComponentRun {
        // Shared by the run: a NodeConfig is not copied.
        const auto cfg = std::make_shared<rt::NodeConfig<flowindi::config::EstimatorConfig>>(
            rt::LoadNodeConfig<flowindi::config::EstimatorConfig>(*context.app, context.config_path, "estimator"));
        const FlowEstimatorParams params = ToParams(cfg->config);
        try {
          params.Validate();
        } catch (const std::invalid_argument& error) {
          throw rt::LocateValidationError(cfg->config, cfg->locations, "estimator", error);
        }
        return [cfg, params, bus = context.bus] { return Run(*cfg, params, bus); };
      }};
  return spec;
}

}  // namespace flowindi::estimator
