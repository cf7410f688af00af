// Typed publisher and subscription on a topic of the system, with the topic's QoS preset.
// Created by Node::Advertise / Node::Subscribe; both must be destroyed before their Node.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstring>
#include <functional>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>

#include <fastdds/dds/core/LoanableSequence.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>

#include "flowindi/runtime/participant.h"

namespace flowindi::runtime {

// Counts shared by a node's endpoints, reported on its health topic.
struct TrafficCounters {
  std::atomic<std::uint64_t> messages_in{0};
  std::atomic<std::uint64_t> messages_out{0};
  std::atomic<std::uint64_t> faults{0};
};

// What DDS tells about a received sample besides its data.
struct SampleMeta {
  std::int64_t source_timestamp_ns = 0;     // writer's clock at write()
  std::int64_t reception_timestamp_ns = 0;  // reader's clock at arrival
  std::uint64_t writer_sequence = 0;        // RTPS sequence number of the writer
  std::uint8_t writer_guid[16] = {};        // writer's GUID (prefix + entity id)
};

namespace detail {
inline std::int64_t ToNs(const eprosima::fastrtps::rtps::Time_t& t) {
  return static_cast<std::int64_t>(t.seconds()) * 1'000'000'000 +
         static_cast<std::int64_t>(t.nanosec());
}
inline bool WaitFor(const std::function<bool()>& done, double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (!done()) {
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return true;
}
}  // namespace detail

template <class PubSubType>
class Publisher final : public eprosima::fastdds::dds::DataWriterListener {
 public:
  using Data = typename PubSubType::type;

  Publisher(Participant* participant, const std::string& dds_topic, const QosSettings& qos,
            TrafficCounters* counters)
      : participant_(participant), counters_(counters), dds_topic_(dds_topic) {
    eprosima::fastdds::dds::Topic* topic = participant->GetTopic(dds_topic, new PubSubType());
    eprosima::fastdds::dds::StatusMask mask =
        eprosima::fastdds::dds::StatusMask::publication_matched()
        << eprosima::fastdds::dds::StatusMask::offered_incompatible_qos();
    writer_ =
        participant->publisher()->create_datawriter(topic, participant->WriterQos(qos), this, mask);
    if (writer_ == nullptr) throw std::runtime_error("cannot create DDS writer on " + dds_topic);
  }
  ~Publisher() override {
    writer_->set_listener(nullptr);
    participant_->publisher()->delete_datawriter(writer_);
  }
  Publisher(const Publisher&) = delete;
  Publisher& operator=(const Publisher&) = delete;

  // Writes one sample; false if DDS refused it (the sample is dropped and counted as a fault).
  bool Publish(const Data& sample) {
    const bool ok = writer_->write(const_cast<Data*>(&sample));
    Count(ok);
    return ok;
  }

  // Fills a sample in place and writes it: zero-copy from a data-sharing loan when the type is
  // plain and the profile allows it, otherwise through a buffer of this publisher.
  template <class Fill>
  bool PublishLoaned(Fill&& fill) {
    void* loan = nullptr;
    if (writer_->loan_sample(loan) == ReturnCode_t::RETCODE_OK) {
      Data* sample = static_cast<Data*>(loan);
      fill(*sample);
      const bool ok = writer_->write(sample);
      if (!ok) writer_->discard_loan(loan);
      Count(ok);
      return ok;
    }
    std::lock_guard<std::mutex> lock(fallback_mutex_);
    if (!fallback_) fallback_ = std::make_unique<Data>();
    fill(*fallback_);
    return Publish(*fallback_);
  }

  std::int32_t matched_readers() const { return matched_.load(); }
  bool WaitForReaders(std::int32_t count, double timeout_s) const {
    return detail::WaitFor([&] { return matched_.load() >= count; }, timeout_s);
  }
  // Reliable topics: true once every matched reader acknowledged everything written.
  bool WaitForAcknowledgments(double timeout_s) {
    const auto whole = static_cast<std::int32_t>(timeout_s);
    const auto nanos = static_cast<std::uint32_t>((timeout_s - whole) * 1e9);
    return writer_->wait_for_acknowledgments(eprosima::fastrtps::Duration_t(whole, nanos)) ==
           ReturnCode_t::RETCODE_OK;
  }
  std::uint64_t published() const { return published_.load(); }
  const std::string& dds_topic() const { return dds_topic_; }
  eprosima::fastdds::dds::DataWriter* writer() const { return writer_; }

 private:
  void on_publication_matched(
      eprosima::fastdds::dds::DataWriter*,
      const eprosima::fastdds::dds::PublicationMatchedStatus& status) override {
    matched_.store(status.current_count);
  }
  void on_offered_incompatible_qos(
      eprosima::fastdds::dds::DataWriter*,
      const eprosima::fastdds::dds::OfferedIncompatibleQosStatus& status) override {
    participant_->OnIncompatibleQos(dds_topic_, true, status);
  }
  void Count(bool ok) {
    if (ok) {
      published_.fetch_add(1, std::memory_order_relaxed);
      counters_->messages_out.fetch_add(1, std::memory_order_relaxed);
    } else {
      counters_->faults.fetch_add(1, std::memory_order_relaxed);
    }
  }

  Participant* participant_;
  TrafficCounters* counters_;
  std::string dds_topic_;
  eprosima::fastdds::dds::DataWriter* writer_ = nullptr;
  std::atomic<std::int32_t> matched_{0};
  std::atomic<std::uint64_t> published_{0};
  std::mutex fallback_mutex_;
  std::unique_ptr<Data> fallback_;
};

// Calls `on_sample` for every valid sample, on a Fast DDS listener thread. Callbacks of one
// subscription never run concurrently with each other; callbacks of different subscriptions
// may, so a node that shares state between them locks it.
template <class PubSubType>
class Subscription final : public eprosima::fastdds::dds::DataReaderListener {
 public:
  using Data = typename PubSubType::type;
  using Callback = std::function<void(const Data&, const SampleMeta&)>;
  using DeadlineCallback = std::function<void(std::int32_t total_missed)>;
  // A matched writer's liveliness changed: how many are alive and how many were lost now.
  using LivelinessCallback = std::function<void(std::int32_t alive, std::int32_t lost_now)>;

  Subscription(Participant* participant, const std::string& dds_topic, const QosSettings& qos,
               TrafficCounters* counters, Callback on_sample)
      : participant_(participant),
        counters_(counters),
        dds_topic_(dds_topic),
        on_sample_(std::move(on_sample)) {
    eprosima::fastdds::dds::Topic* topic = participant->GetTopic(dds_topic, new PubSubType());
    eprosima::fastdds::dds::StatusMask mask =
        eprosima::fastdds::dds::StatusMask::data_available()
        << eprosima::fastdds::dds::StatusMask::subscription_matched()
        << eprosima::fastdds::dds::StatusMask::requested_deadline_missed()
        << eprosima::fastdds::dds::StatusMask::requested_incompatible_qos()
        << eprosima::fastdds::dds::StatusMask::liveliness_changed();
    reader_ = participant->subscriber()->create_datareader(topic, participant->ReaderQos(qos), this,
                                                           mask);
    if (reader_ == nullptr) throw std::runtime_error("cannot create DDS reader on " + dds_topic);
  }
  ~Subscription() override {
    reader_->set_listener(nullptr);
    std::lock_guard<std::mutex> lock(take_mutex_);
    participant_->subscriber()->delete_datareader(reader_);
  }
  Subscription(const Subscription&) = delete;
  Subscription& operator=(const Subscription&) = delete;

  // Called (from a DDS thread) when the writer's offered deadline passes without a sample.
  void OnDeadlineMissed(DeadlineCallback callback) {
    std::lock_guard<std::mutex> lock(deadline_mutex_);
    on_deadline_ = std::move(callback);
  }

  // Called (from a DDS thread) when a matched writer becomes alive or loses its liveliness.
  void OnLivelinessChanged(LivelinessCallback callback) {
    std::lock_guard<std::mutex> lock(deadline_mutex_);
    on_liveliness_ = std::move(callback);
  }

  std::int32_t matched_writers() const { return matched_.load(); }
  bool WaitForWriters(std::int32_t count, double timeout_s) const {
    return detail::WaitFor([&] { return matched_.load() >= count; }, timeout_s);
  }
  std::uint64_t received() const { return received_.load(); }
  std::int32_t deadlines_missed() const { return deadlines_missed_.load(); }
  const std::string& dds_topic() const { return dds_topic_; }
  eprosima::fastdds::dds::DataReader* reader() const { return reader_; }

 private:
  void on_data_available(eprosima::fastdds::dds::DataReader* reader) override {
    std::lock_guard<std::mutex> lock(take_mutex_);
    eprosima::fastdds::dds::LoanableSequence<Data> samples;
    eprosima::fastdds::dds::SampleInfoSeq infos;
    while (reader->take(samples, infos) == ReturnCode_t::RETCODE_OK) {
      for (eprosima::fastdds::dds::LoanableCollection::size_type i = 0; i < infos.length(); ++i) {
        if (!infos[i].valid_data) continue;
        SampleMeta meta;
        meta.source_timestamp_ns = detail::ToNs(infos[i].source_timestamp);
        meta.reception_timestamp_ns = detail::ToNs(infos[i].reception_timestamp);
        meta.writer_sequence = infos[i].sample_identity.sequence_number().to64long();
        const auto& guid = infos[i].sample_identity.writer_guid();
        std::memcpy(meta.writer_guid, guid.guidPrefix.value, 12);
        std::memcpy(meta.writer_guid + 12, guid.entityId.value, 4);
        received_.fetch_add(1, std::memory_order_relaxed);
        counters_->messages_in.fetch_add(1, std::memory_order_relaxed);
        on_sample_(samples[i], meta);
      }
      reader->return_loan(samples, infos);
    }
  }
  void on_subscription_matched(
      eprosima::fastdds::dds::DataReader*,
      const eprosima::fastdds::dds::SubscriptionMatchedStatus& status) override {
    matched_.store(status.current_count);
  }
  void on_requested_deadline_missed(
      eprosima::fastdds::dds::DataReader*,
      const eprosima::fastdds::dds::RequestedDeadlineMissedStatus& status) override {
    const auto total = static_cast<std::int32_t>(status.total_count);
    deadlines_missed_.store(total);
    std::lock_guard<std::mutex> lock(deadline_mutex_);
    if (on_deadline_) on_deadline_(total);
  }
  void on_liveliness_changed(eprosima::fastdds::dds::DataReader*,
                             const eprosima::fastdds::dds::LivelinessChangedStatus& status) override {
    std::lock_guard<std::mutex> lock(deadline_mutex_);
    if (on_liveliness_) {
      on_liveliness_(status.alive_count,
                     status.not_alive_count_change > 0 ? status.not_alive_count_change : 0);
    }
  }
  void on_requested_incompatible_qos(
      eprosima::fastdds::dds::DataReader*,
      const eprosima::fastdds::dds::RequestedIncompatibleQosStatus& status) override {
    participant_->OnIncompatibleQos(dds_topic_, false, status);
  }

  Participant* participant_;
  TrafficCounters* counters_;
  std::string dds_topic_;
  Callback on_sample_;
  DeadlineCallback on_deadline_;
  LivelinessCallback on_liveliness_;
  eprosima::fastdds::dds::DataReader* reader_ = nullptr;
  std::mutex take_mutex_;
  std::mutex deadline_mutex_;  // guards on_deadline_ and on_liveliness_
  std::atomic<std::int32_t> matched_{0};
  std::atomic<std::uint64_t> received_{0};
  std::atomic<std::int32_t> deadlines_missed_{0};
};

}  // namespace flowindi::runtime
