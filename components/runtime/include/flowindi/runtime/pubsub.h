// Typed publisher and subscription on a topic of the system, with the topic's QoS preset.
// Created by Node::Advertise / Node::Subscribe; both must be destroyed before their Node.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstring>
#include <functional>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <typeindex>

#include <fastdds/dds/core/LoanableSequence.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/rtps/common/InstanceHandle.h>

#include "flowindi/runtime/in_place_sample.h"
#include "flowindi/runtime/local_bus.h"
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
inline std::int64_t RealtimeNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}
inline void CopyGuid(const eprosima::fastrtps::rtps::GUID_t& guid, std::uint8_t* out) {
  std::memcpy(out, guid.guidPrefix.value, 12);
  std::memcpy(out + 12, guid.entityId.value, 4);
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

  // With `local` (a composed process, local_bus.h) a sample goes to the process's own
  // subscriptions directly, and through DDS only when a reader outside the process has matched
  // or the topic is durable (a later reader must find it).
  Publisher(Participant* participant, const std::string& dds_topic, const QosSettings& qos,
            TrafficCounters* counters, LocalBus* local = nullptr)
      : participant_(participant),
        counters_(counters),
        dds_topic_(dds_topic),
        local_(local),
        always_to_dds_(qos.transient_local) {
    eprosima::fastdds::dds::Topic* topic = participant->GetTopic(dds_topic, new PubSubType());
    eprosima::fastdds::dds::StatusMask mask =
        eprosima::fastdds::dds::StatusMask::publication_matched()
        << eprosima::fastdds::dds::StatusMask::offered_incompatible_qos();
    writer_ =
        participant->publisher()->create_datawriter(topic, participant->WriterQos(qos), this, mask);
    if (writer_ == nullptr) throw std::runtime_error("cannot create DDS writer on " + dds_topic);
    if (local_ != nullptr) {
      channel_ = local_->ChannelOf(dds_topic);
      detail::CopyGuid(writer_->guid(), local_guid_);
    }
  }
  ~Publisher() override {
    writer_->set_listener(nullptr);
    participant_->publisher()->delete_datawriter(writer_);
  }
  Publisher(const Publisher&) = delete;
  Publisher& operator=(const Publisher&) = delete;

  // Writes one sample; false if DDS refused it (the sample is dropped and counted as a fault).
  bool Publish(const Data& sample) {
    const bool ok = !DeliverLocally(sample) || writer_->write(const_cast<Data*>(&sample));
    Count(ok);
    return ok;
  }

  // Fills a sample in place and writes it: zero-copy from a loan when the type is plain and the
  // loan is aligned for it, otherwise through a buffer of this publisher, written with one copy
  // (in_place_sample.h: Fast DDS 2.9 lends 8-byte types misaligned).
  template <class Fill>
  bool PublishLoaned(Fill&& fill) {
    void* loan = nullptr;
    if (writer_->loan_sample(loan) == ReturnCode_t::RETCODE_OK && !IsAlignedFor<Data>(loan)) {
      writer_->discard_loan(loan);
      copied_loans_.fetch_add(1, std::memory_order_relaxed);
      loan = nullptr;
    }
    if (loan != nullptr) {
      Data* sample = static_cast<Data*>(loan);
      fill(*sample);
      if (!DeliverLocally(*sample)) {
        writer_->discard_loan(loan);
        Count(true);
        return true;
      }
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
  // Of those, the readers in other processes (all of them without a LocalBus).
  std::int32_t remote_readers() const { return remote_matched_.load(); }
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
  // PublishLoaned calls whose loan was misaligned for Data and that wrote a copy instead.
  std::uint64_t copied_loans() const { return copied_loans_.load(); }
  const std::string& dds_topic() const { return dds_topic_; }
  eprosima::fastdds::dds::DataWriter* writer() const { return writer_; }

 private:
  void on_publication_matched(
      eprosima::fastdds::dds::DataWriter*,
      const eprosima::fastdds::dds::PublicationMatchedStatus& status) override {
    matched_.store(status.current_count);
    const eprosima::fastrtps::rtps::GUID_t reader =
        eprosima::fastrtps::rtps::iHandle2GUID(status.last_subscription_handle);
    if (local_ == nullptr || !local_->IsLocal(reader.guidPrefix.value)) {
      remote_matched_.fetch_add(status.current_count_change);
    }
  }
  // Hands the sample to the process's own subscriptions (a composed process); true if DDS must
  // carry it as well.
  bool DeliverLocally(const Data& sample) {
    if (local_ == nullptr) return true;
    SampleMeta meta;
    meta.source_timestamp_ns = detail::RealtimeNs();
    meta.reception_timestamp_ns = meta.source_timestamp_ns;
    meta.writer_sequence = local_sequence_.fetch_add(1, std::memory_order_relaxed) + 1;
    std::memcpy(meta.writer_guid, local_guid_, sizeof(local_guid_));
    local_->Publish(channel_, std::type_index(typeid(Data)), &sample, meta);
    return always_to_dds_ || remote_matched_.load(std::memory_order_relaxed) > 0;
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
  std::atomic<std::int32_t> remote_matched_{0};
  std::atomic<std::uint64_t> published_{0};
  std::atomic<std::uint64_t> copied_loans_{0};
  LocalBus* local_ = nullptr;
  LocalBus::Channel* channel_ = nullptr;
  bool always_to_dds_ = false;
  std::uint8_t local_guid_[16] = {};
  std::atomic<std::uint64_t> local_sequence_{0};
  std::mutex fallback_mutex_;
  std::unique_ptr<Data> fallback_;
};

// Calls `on_sample` for every valid sample, on a Fast DDS listener thread. Callbacks of one
// subscription never run concurrently with each other; callbacks of different subscriptions
// may, so a node that shares state between them locks it. With a LocalBus (a composed process)
// the samples of the process's own publishers come from it, on the publisher's thread, and
// their DDS copies are dropped.
template <class PubSubType>
class Subscription final : public eprosima::fastdds::dds::DataReaderListener {
 public:
  using Data = typename PubSubType::type;
  using Callback = std::function<void(const Data&, const SampleMeta&)>;
  using DeadlineCallback = std::function<void(std::int32_t total_missed)>;
  // A matched writer's liveliness changed: how many are alive and how many were lost now.
  using LivelinessCallback = std::function<void(std::int32_t alive, std::int32_t lost_now)>;

  Subscription(Participant* participant, const std::string& dds_topic, const QosSettings& qos,
               TrafficCounters* counters, Callback on_sample, LocalBus* local = nullptr)
      : participant_(participant),
        counters_(counters),
        dds_topic_(dds_topic),
        on_sample_(std::move(on_sample)),
        local_(local) {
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
    if (local_ != nullptr) {
      channel_ = local_->ChannelOf(dds_topic);
      target_ = local_->Attach(channel_, std::type_index(typeid(Data)),
                               [this](const void* sample, const SampleMeta& meta) {
                                 std::lock_guard<std::mutex> lock(take_mutex_);
                                 Receive(*static_cast<const Data*>(sample), meta);
                               });
    }
  }
  ~Subscription() override {
    if (local_ != nullptr) local_->Detach(channel_, target_);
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
  // Samples taken from DDS that were misaligned for Data and copied (in_place_sample.h).
  std::uint64_t copied_samples() {
    std::lock_guard<std::mutex> lock(take_mutex_);
    return lent_.copies();
  }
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
        const auto& guid = infos[i].sample_identity.writer_guid();
        // Delivered already, by the local bus.
        if (local_ != nullptr && local_->IsLocal(guid.guidPrefix.value)) continue;
        SampleMeta meta;
        meta.source_timestamp_ns = detail::ToNs(infos[i].source_timestamp);
        meta.reception_timestamp_ns = detail::ToNs(infos[i].reception_timestamp);
        meta.writer_sequence = infos[i].sample_identity.sequence_number().to64long();
        detail::CopyGuid(guid, meta.writer_guid);
        Receive(lent_.Of(samples.buffer()[i]), meta);
      }
      reader->return_loan(samples, infos);
    }
  }
  // take_mutex_ held.
  void Receive(const Data& sample, const SampleMeta& meta) {
    received_.fetch_add(1, std::memory_order_relaxed);
    counters_->messages_in.fetch_add(1, std::memory_order_relaxed);
    on_sample_(sample, meta);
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
  LocalBus* local_ = nullptr;
  LocalBus::Channel* channel_ = nullptr;
  std::shared_ptr<LocalBus::Target> target_;
  std::mutex take_mutex_;
  InPlaceSamples<Data> lent_;  // guarded by take_mutex_
  std::mutex deadline_mutex_;  // guards on_deadline_ and on_liveliness_
  std::atomic<std::int32_t> matched_{0};
  std::atomic<std::uint64_t> received_{0};
  std::atomic<std::int32_t> deadlines_missed_{0};
};

}  // namespace flowindi::runtime
