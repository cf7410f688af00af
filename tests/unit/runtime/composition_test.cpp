// Nodes composed in one process (a ProcessBus): one participant, samples handed over in process
// without serialization or copy, and the same topics for a node outside the bus.
#include <atomic>
#include <chrono>
#include <mutex>
#include <stdexcept>
#include <thread>
#include <type_traits>
#include <vector>

#include <gtest/gtest.h>

#include "flowindi/runtime/component.h"
#include "flowindi/runtime/node.h"
#include "flowindi_msgs/msg/FlowStatePubSubTypes.h"
#include "flowindi_msgs/msg/ImagePubSubTypes.h"
#include "test_support.h"

namespace flowindi::runtime {
namespace {

namespace msg = flowindi_msgs::msg;
using flowindi::testing::TestNodeOptions;

// What one subscription saw.
struct Seen {
  std::mutex mutex;
  std::vector<std::int64_t> stamps;
  std::vector<const void*> addresses;
  std::vector<std::thread::id> threads;
  std::size_t count() {
    std::lock_guard<std::mutex> lock(mutex);
    return stamps.size();
  }
};

template <class Sample>
auto Recorder(Seen* seen) {
  return [seen](const Sample& s, const SampleMeta&) {
    std::lock_guard<std::mutex> lock(seen->mutex);
    if constexpr (std::is_same_v<Sample, msg::Image>) {
      seen->stamps.push_back(s.stamp_ns());
    } else {
      seen->stamps.push_back(s.source_stamp_ns());
    }
    seen->addresses.push_back(&s);
    seen->threads.push_back(std::this_thread::get_id());
  };
}

TEST(Composition, PassesSamplesInProcessOnceAndStillPublishesThemOnDds) {
  // GIVEN an estimator and a controller on one process bus, and a recorder outside it
  const auto options = TestNodeOptions("composition");
  ProcessBus bus("vehicle");
  Node estimator("estimator", options, &bus);
  Node controller("controller", options, &bus);
  Node recorder("recorder", options);
  EXPECT_EQ(&estimator.participant(), &controller.participant());  // one participant

  Seen in_process, outside;
  auto controller_sub = controller.Subscribe<msg::FlowStatePubSubType>(
      topic::kFlowState, Recorder<msg::FlowState>(&in_process));
  auto recorder_sub = recorder.Subscribe<msg::FlowStatePubSubType>(
      topic::kFlowState, Recorder<msg::FlowState>(&outside));
  auto pub = estimator.Advertise<msg::FlowStatePubSubType>(topic::kFlowState);
  ASSERT_TRUE(pub->WaitForReaders(2, 10.0));
  ASSERT_TRUE(detail::WaitFor([&] { return pub->remote_readers() == 1; }, 10.0));
  ASSERT_TRUE(recorder_sub->WaitForWriters(1, 10.0));

  // WHEN the estimator publishes 20 flow states, one every 5 ms (best effort, keep last 4: a
  // burst could overrun the recorder's history)
  std::vector<msg::FlowState> sent(20);
  for (std::size_t i = 0; i < sent.size(); ++i) {
    sent[i].source_stamp_ns(static_cast<std::int64_t>(1000 + i));
    ASSERT_TRUE(pub->Publish(sent[i]));
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }

  // THEN the controller got each once, at once, as the very object published, on the
  // publisher's thread: no serialization, no copy, no hand-off
  ASSERT_EQ(in_process.count(), sent.size());
  for (std::size_t i = 0; i < sent.size(); ++i) {
    EXPECT_EQ(in_process.stamps[i], sent[i].source_stamp_ns());
    EXPECT_EQ(in_process.addresses[i], &sent[i]);
    EXPECT_EQ(in_process.threads[i], std::this_thread::get_id());
  }
  // AND the recorder outside the bus got them over DDS, the same samples
  ASSERT_TRUE(detail::WaitFor([&] { return outside.count() == sent.size(); }, 10.0));
  EXPECT_EQ(outside.stamps, in_process.stamps);
  // AND the controller's DDS reader did not deliver its own process's samples a second time
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_EQ(in_process.count(), sent.size());
  EXPECT_EQ(controller_sub->received(), sent.size());
  EXPECT_EQ(controller.counters().messages_in.load(), sent.size());
}

TEST(Composition, DeliversSamplesFromOutsideTheProcessOverDds) {
  // GIVEN a vision on a process bus, and a camera outside it
  const auto options = TestNodeOptions("composition_in");
  ProcessBus bus("vehicle");
  Node vision("vision", options, &bus);
  Node camera("camera", options);
  Seen seen;
  auto sub = vision.Subscribe<msg::ImagePubSubType>(topic::kCameraBottomImage,
                                                    Recorder<msg::Image>(&seen));
  auto pub = camera.Advertise<msg::ImagePubSubType>(topic::kCameraBottomImage);
  ASSERT_TRUE(pub->WaitForReaders(1, 10.0));
  ASSERT_TRUE(sub->WaitForWriters(1, 10.0));
  // WHEN the camera publishes frames, one a few milliseconds
  for (int i = 0; i < 5; ++i) {
    pub->PublishLoaned([&](msg::Image& image) {
      image.stamp_ns(100 + i);
      image.width(240);
      image.height(240);
      image.step(240);
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  // THEN the vision gets every one, once
  ASSERT_TRUE(detail::WaitFor([&] { return seen.count() == 5; }, 10.0));
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_EQ(seen.count(), 5u);
}

TEST(Composition, WritesNothingOnDdsWhenNoReaderIsOutsideTheProcess) {
  // GIVEN an estimator and a controller composed, no one else on the topic
  const auto options = TestNodeOptions("composition_alone");
  ProcessBus bus("vehicle");
  Node estimator("estimator", options, &bus);
  Node controller("controller", options, &bus);
  Seen seen;
  auto sub = controller.Subscribe<msg::FlowStatePubSubType>(topic::kFlowState,
                                                            Recorder<msg::FlowState>(&seen));
  auto pub = estimator.Advertise<msg::FlowStatePubSubType>(topic::kFlowState);
  ASSERT_TRUE(pub->WaitForReaders(1, 10.0));
  // WHEN it publishes
  msg::FlowState state;
  for (int i = 0; i < 10; ++i) ASSERT_TRUE(pub->Publish(state));
  // THEN the controller has them, and the writer knows of no reader that DDS must serve
  EXPECT_EQ(seen.count(), 10u);
  EXPECT_EQ(pub->remote_readers(), 0);
  EXPECT_EQ(pub->published(), 10u);
  eprosima::fastdds::dds::PublicationMatchedStatus matched;
  pub->writer()->get_publication_matched_status(matched);
  EXPECT_EQ(matched.current_count, 1);  // its own process's reader, fed in process
  // AND a subscription that goes away is no longer called, while one stays
  Seen later;
  auto second = controller.Subscribe<msg::FlowStatePubSubType>(topic::kFlowState,
                                                               Recorder<msg::FlowState>(&later));
  sub.reset();
  ASSERT_TRUE(pub->Publish(state));
  EXPECT_EQ(seen.count(), 10u);
  EXPECT_EQ(later.count(), 1u);
}

TEST(Composition, RefusesComponentsThatDisagreeOnTheParticipant) {
  // GIVEN a process bus made for one domain
  ProcessBus bus("vehicle");
  const auto options = TestNodeOptions("composition_domains");
  Node first("estimator", options, &bus);
  // WHEN a second node comes with another domain THEN it is refused, naming both
  auto other = options;
  other.set_domain_id((options.domain_id() + 1) % 200);
  try {
    Node second("controller", other, &bus);
    FAIL() << "a second domain was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("node.domain_id of controller"), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("of estimator"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace flowindi::runtime
