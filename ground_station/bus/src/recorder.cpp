#include "flowindi/ground_station/recorder.h"

#include <unistd.h>

#include <chrono>
#include <cstring>
#include <functional>
#include <stdexcept>

#include "flowindi/ground_station/flight_mcap.h"
#include "flowindi/ground_station/log_catalog.h"
#include "flowindi/ground_station/topic_types.h"
#include "flowindi/runtime/in_place_sample.h"

#ifndef FLOWINDI_VERSION
#define FLOWINDI_VERSION "unknown"
#endif

namespace flowindi::ground_station {
namespace {

namespace rt = flowindi::runtime;
namespace msgs = flowindi_msgs::msg;

std::int64_t UnixNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::string HostName() {
  char name[256] = {};
  if (::gethostname(name, sizeof(name) - 1) != 0) return "unknown";
  return name;
}

class FlogSink final : public RecordSink {
 public:
  FlogSink(const std::string& path, const flowindi::log::LogHeader& header)
      : writer_(path, header) {}
  bool Write(const flowindi::log::LogRecord& record) override {
    writer_.Write(record);
    return true;
  }
  void Flush() override { writer_.Flush(); }
  void Close() override { writer_.Close(); }
  std::uint64_t bytes_written() const override { return writer_.bytes_written(); }

 private:
  LogWriter writer_;
};

class McapSink final : public RecordSink {
 public:
  McapSink(const std::string& path, const flowindi::log::LogHeader& header)
      : writer_(path, header, McapWriterOptions{}) {}
  bool Write(const flowindi::log::LogRecord& record) override {
    return writer_.Write(record, &error_);
  }
  // Closes the open chunk: a crash after this loses only the summary.
  void Flush() override { writer_.Flush(); }
  void Close() override { writer_.Close(); }
  std::uint64_t bytes_written() const override { return writer_.bytes_written(); }

 private:
  FlightMcapWriter writer_;
  std::string error_;
};

}  // namespace

Recorder::Recorder(rt::Node* node, const RecorderOptions& options)
    : node_(node), options_(options) {
  flowindi::log::LogHeader header = BuildLogCatalog(node->vehicle());
  header.set_start_time_unix_ns(UnixNowNs());
  header.set_host(HostName());
  header.set_flowindi_version(FLOWINDI_VERSION);
  for (const auto& config : options_.configs) *header.add_configs() = config;
  for (const std::string& name : options_.exclude_topics) {
    if (!rt::FindTopic(name)) {
      throw std::invalid_argument("recorder.exclude_topics: unknown topic '" + name + "'");
    }
  }
  if (options_.format == RecordFormat::kMcap) {
    writer_ = std::make_unique<McapSink>(options_.output_path, header);
  } else {
    writer_ = std::make_unique<FlogSink>(options_.output_path, header);
  }

  for (const auto& topic : header.topics()) {
    TopicState state;
    state.name = topic.name();
    state.counts.topic = topic.name();
    topics_.push_back(std::move(state));
  }
  writer_thread_ = std::thread([this] { WriterLoop(); });

  std::uint32_t index = 0;
  for (const rt::TopicSpec& spec : rt::AllTopics()) {
    const std::string name(spec.name);
    const std::uint32_t i = index++;
    if (options_.exclude_topics.count(name) != 0) continue;
    VisitTopicType(spec, [&]<class PubSubType>() { SubscribeTopic<PubSubType>(i, name); });
  }
}

Recorder::~Recorder() {
  try {
    Stop();
  } catch (const std::exception& error) {
    node_->log().Error("recorder_stop_failed", {{"error", error.what()}});
  }
}

namespace {

// A reader of one topic for the recorder. Unlike runtime::Subscription it turns data-sharing
// off: a data-sharing reader takes samples straight from the writer's pool, which holds only
// the writer's history depth (one camera frame), so a recorder starved of CPU for one frame
// period loses samples. Through the shared-memory transport the samples wait in the
// transport's segment and this reader's own, deeper history instead.
template <class PubSubType>
class RecorderReader final : public eprosima::fastdds::dds::DataReaderListener {
 public:
  using Data = typename PubSubType::type;
  using OnSample = std::function<void(const Data&, const rt::SampleMeta&)>;

  RecorderReader(rt::Participant* participant, const std::string& dds_topic,
                 const rt::QosSettings& settings, OnSample on_sample)
      : participant_(participant), on_sample_(std::move(on_sample)) {
    namespace dds = eprosima::fastdds::dds;
    dds::Topic* topic = participant->GetTopic(dds_topic, new PubSubType());
    dds::DataReaderQos qos = participant->ReaderQos(settings);
    qos.data_sharing().off();
    reader_ = participant->subscriber()->create_datareader(topic, qos, this,
                                                           dds::StatusMask::data_available());
    if (reader_ == nullptr) throw std::runtime_error("cannot create DDS reader on " + dds_topic);
  }
  ~RecorderReader() override {
    reader_->set_listener(nullptr);
    std::lock_guard<std::mutex> lock(take_mutex_);
    participant_->subscriber()->delete_datareader(reader_);
  }
  RecorderReader(const RecorderReader&) = delete;
  RecorderReader& operator=(const RecorderReader&) = delete;

 private:
  void on_data_available(eprosima::fastdds::dds::DataReader* reader) override {
    std::lock_guard<std::mutex> lock(take_mutex_);
    eprosima::fastdds::dds::LoanableSequence<Data> samples;
    eprosima::fastdds::dds::SampleInfoSeq infos;
    while (reader->take(samples, infos) == ReturnCode_t::RETCODE_OK) {
      for (eprosima::fastdds::dds::LoanableCollection::size_type i = 0; i < infos.length(); ++i) {
        if (!infos[i].valid_data) continue;
        rt::SampleMeta meta;
        meta.source_timestamp_ns = rt::detail::ToNs(infos[i].source_timestamp);
        meta.reception_timestamp_ns = rt::detail::ToNs(infos[i].reception_timestamp);
        meta.writer_sequence = infos[i].sample_identity.sequence_number().to64long();
        const auto& guid = infos[i].sample_identity.writer_guid();
        std::memcpy(meta.writer_guid, guid.guidPrefix.value, 12);
        std::memcpy(meta.writer_guid + 12, guid.entityId.value, 4);
        on_sample_(lent_.Of(samples.buffer()[i]), meta);
      }
      reader->return_loan(samples, infos);
    }
  }

  rt::Participant* participant_;
  OnSample on_sample_;
  eprosima::fastdds::dds::DataReader* reader_ = nullptr;
  std::mutex take_mutex_;
  rt::InPlaceSamples<Data> lent_;  // guarded by take_mutex_
};

}  // namespace

template <class PubSubType>
void Recorder::SubscribeTopic(std::uint32_t index, const std::string& name) {
  using Data = typename PubSubType::type;
  // Callbacks of one reader never overlap, so each owns one type and one buffer.
  struct Serializer {
    PubSubType type;
    eprosima::fastrtps::rtps::SerializedPayload_t payload;
    Serializer() : payload(PubSubType().m_typeSize) {}
  };
  auto serializer = std::make_shared<Serializer>();
  const bool is_clock = name == rt::topic::kSimClock;
  rt::QosOverrides overrides;
  overrides.history_depth = options_.reader_history_depth;
  overrides.deadline_s = 0.0;  // the recorder asks for no deadline: it takes what comes
  rt::TrafficCounters* counters = &node_->counters();
  auto reader = std::make_unique<RecorderReader<PubSubType>>(
      &node_->participant(), node_->DdsTopic(name), node_->QosFor(name, overrides),
      [this, index, serializer, is_clock, counters](const Data& sample,
                                                    const rt::SampleMeta& meta) {
        counters->messages_in.fetch_add(1, std::memory_order_relaxed);
        Queued record;
        record.topic_index = index;
        record.receive_time_ns = meta.reception_timestamp_ns;
        record.source_timestamp_ns = meta.source_timestamp_ns;
        record.writer_sequence = meta.writer_sequence;
        record.writer_guid.assign(reinterpret_cast<const char*>(meta.writer_guid), 16);
        serializer->payload.length = 0;
        if (serializer->type.serialize(const_cast<Data*>(&sample), &serializer->payload)) {
          record.payload.assign(reinterpret_cast<const char*>(serializer->payload.data),
                                serializer->payload.length);
        }
        if constexpr (std::is_same_v<Data, msgs::Clock>) {
          if (is_clock && (sample.state() == msgs::CLOCK_STATE_FINISHED ||
                           sample.state() == msgs::CLOCK_STATE_ERROR)) {
            simulation_finished_.store(true);
          }
        }
        Enqueue(index, std::move(record));
      });
  subscriptions_.push_back(std::move(reader));
}

void Recorder::Enqueue(std::uint32_t index, Queued record) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    TopicState& topic = topics_[index];
    ++topic.counts.received;
    topic.counts.bytes += record.payload.size();
    auto [it, first] = topic.last_sequence.try_emplace(record.writer_guid, record.writer_sequence);
    if (first) {
      ++topic.counts.writers;
    } else {
      if (record.writer_sequence > it->second + 1) {
        topic.counts.sequence_gaps += record.writer_sequence - it->second - 1;
      }
      it->second = std::max(it->second, record.writer_sequence);
    }
    if (stopping_ || queue_.size() >= options_.queue_capacity) {
      ++topic.counts.queue_dropped;
      return;
    }
    queue_.push_back(std::move(record));
  }
  queue_cv_.notify_one();
}

void Recorder::WriterLoop() {
  flowindi::log::LogRecord record;
  std::vector<std::uint32_t> unwritable;  // topic index of each record left out, this batch
  auto last_flush = std::chrono::steady_clock::now();
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    queue_cv_.wait_for(lock, std::chrono::milliseconds(200),
                       [this] { return stopping_ || !queue_.empty(); });
    if (queue_.empty() && stopping_) break;
    std::deque<Queued> batch;
    batch.swap(queue_);
    lock.unlock();
    try {
      for (Queued& q : batch) {
        record.Clear();
        record.set_topic_index(q.topic_index);
        record.set_receive_time_ns(q.receive_time_ns);
        record.set_source_timestamp_ns(q.source_timestamp_ns);
        record.set_writer_sequence(q.writer_sequence);
        record.set_writer_guid(std::move(q.writer_guid));
        record.set_payload(std::move(q.payload));
        if (!writer_->Write(record)) unwritable.push_back(q.topic_index);
      }
      const auto now = std::chrono::steady_clock::now();
      if (now - last_flush > std::chrono::milliseconds(500)) {
        writer_->Flush();
        last_flush = now;
      }
      bytes_written_.store(writer_->bytes_written());
    } catch (const std::exception& error) {
      lock.lock();
      write_error_ = error.what();
      stopping_ = true;
      queue_.clear();
      break;
    }
    lock.lock();
    for (const Queued& q : batch) ++topics_[q.topic_index].counts.written;
    for (const std::uint32_t index : unwritable) {
      --topics_[index].counts.written;
      ++topics_[index].counts.unwritable;
    }
    unwritable.clear();
  }
}

void Recorder::Stop() {
  if (stopped_) return;
  stopped_ = true;
  subscriptions_.clear();  // no callback runs after this
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  queue_cv_.notify_all();
  if (writer_thread_.joinable()) writer_thread_.join();
  const std::string error = write_error();
  if (!error.empty()) throw std::runtime_error("recorder: " + error);
  writer_->Close();
  bytes_written_.store(writer_->bytes_written());
}

std::vector<TopicCounts> Recorder::Counts() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<TopicCounts> counts;
  for (const TopicState& topic : topics_) counts.push_back(topic.counts);
  return counts;
}

std::string Recorder::write_error() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return write_error_;
}

}  // namespace flowindi::ground_station
