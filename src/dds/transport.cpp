#include "transport.hpp"

#include <dds/ddsi/ddsi_serdata.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <thread>

namespace pivot::dds::detail {
namespace {

dds_entity_t check(dds_entity_t result, const std::string& what) {
  if (result < 0) {
    throw TransportError("DDS: " + what + " failed: " + dds_strretcode(result));
  }
  return result;
}

}  // namespace

Entity& Entity::operator=(Entity&& other) noexcept {
  if (this != &other) {
    reset();
    handle_ = other.handle_;
    other.handle_ = 0;
  }
  return *this;
}

void Entity::reset() {
  if (handle_ > 0) dds_delete(handle_);
  handle_ = 0;
}

Participant::Participant(int domain_id) : domain_id_(domain_id) {
  if (domain_id < 0 || domain_id > 232) {
    throw TransportError("DDS: domain id " + std::to_string(domain_id) + " is outside 0…232");
  }
  participant_ = Entity(check(dds_create_participant(static_cast<dds_domainid_t>(domain_id), nullptr, nullptr),
                              "create participant on domain " + std::to_string(domain_id) +
                                  " (check CYCLONEDDS_URI)"));
}

dds_entity_t Participant::topic(const dds_topic_descriptor_t* descriptor, const std::string& name) {
  for (const TopicEntry& entry : topics_) {
    if (entry.name == name) {
      if (entry.descriptor != descriptor) {
        throw TransportError("DDS: topic " + name + " is already used with type " + entry.descriptor->m_typename);
      }
      return entry.handle;
    }
  }
  const dds_entity_t handle = check(dds_create_topic(get(), descriptor, name.c_str(), nullptr, nullptr),
                                    "create topic " + name + " (" + descriptor->m_typename + ")");
  topics_.push_back({name, descriptor, handle});
  return handle;
}

std::string rosTopic(const std::string& ros_name) {
  if (ros_name.empty()) return "rt";
  return ros_name.front() == '/' ? "rt" + ros_name : "rt/" + ros_name;
}

dds_qos_t* makeQos(QosProfile profile) {
  dds_qos_t* qos = dds_create_qos();
  dds_qset_durability(qos, DDS_DURABILITY_VOLATILE);
  switch (profile) {
    case QosProfile::kRobot:
      dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
      dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 1);
      break;
    case QosProfile::kSensor:
      dds_qset_reliability(qos, DDS_RELIABILITY_BEST_EFFORT, 0);
      dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 1);
      break;
    case QosProfile::kStatus:
      dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
      dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 10);
      break;
  }
  // ROS 2 (rmw_cyclonedds) speaks XCDR1.
  const dds_data_representation_id_t xcdr1 = DDS_DATA_REPRESENTATION_XCDR1;
  dds_qset_data_representation(qos, 1, &xcdr1);
  return qos;
}

Writer::Writer(Participant& participant, const dds_topic_descriptor_t* descriptor, const std::string& topic,
               QosProfile profile)
    : topic_(topic) {
  dds_qos_t* qos = makeQos(profile);
  const dds_entity_t writer = dds_create_writer(participant.get(), participant.topic(descriptor, topic), qos, nullptr);
  dds_delete_qos(qos);
  writer_ = Entity(check(writer, "create writer on " + topic));
}

void Writer::write(const void* sample) {
  const dds_return_t rc = dds_write(writer_.get(), sample);
  if (rc != DDS_RETCODE_OK) throw TransportError("DDS: write on " + topic_ + " failed: " + dds_strretcode(rc));
}

int Writer::matchedReaders() const {
  dds_publication_matched_status_t status{};
  if (dds_get_publication_matched_status(writer_.get(), &status) != DDS_RETCODE_OK) return 0;
  return static_cast<int>(status.current_count);
}

Reader::Reader(Participant& participant, const dds_topic_descriptor_t* descriptor, const std::string& topic,
               QosProfile profile, Callback on_data)
    : on_data_(std::move(on_data)) {
  dds_qos_t* qos = makeQos(profile);
  const dds_entity_t reader = dds_create_reader(participant.get(), participant.topic(descriptor, topic), qos, nullptr);
  dds_delete_qos(qos);
  reader_ = Entity(check(reader, "create reader on " + topic));
  // The listener is attached once the handle is stored; samples that came before are drained here.
  dds_listener_t* listener = dds_create_listener(this);
  dds_lset_data_available(listener, &Reader::onDataAvailable);
  check(dds_set_listener(reader_.get(), listener), "set listener on " + topic);
  dds_delete_listener(listener);
  drain();
}

Reader::~Reader() {
  // dds_delete waits for a running listener to return, so on_data_ outlives every call.
  reader_.reset();
}

int Reader::matchedWriters() const {
  dds_subscription_matched_status_t status{};
  if (dds_get_subscription_matched_status(reader_.get(), &status) != DDS_RETCODE_OK) return 0;
  return static_cast<int>(status.current_count);
}

void Reader::onDataAvailable(dds_entity_t reader, void* arg) {
  (void)reader;
  static_cast<Reader*>(arg)->drain();
}

void Reader::drain() {
  if (reader_.get() <= 0) return;
  for (;;) {
    void* samples[1] = {nullptr};
    dds_sample_info_t infos[1];
    const dds_return_t n = dds_take(reader_.get(), samples, infos, 1, 1);
    if (n <= 0) return;
    if (infos[0].valid_data) on_data_(samples[0], infos[0]);
    dds_return_loan(reader_.get(), samples, n);
  }
}

std::vector<std::uint8_t> serializeSample(Participant& participant, const dds_topic_descriptor_t* descriptor,
                                          const void* sample) {
  static std::atomic<int> counter{0};
  const std::string topic = "pivot_serialize_" + std::to_string(counter++);
  dds_qos_t* qos = makeQos(QosProfile::kStatus);
  const dds_entity_t topic_handle = participant.topic(descriptor, topic);
  Entity reader(check(dds_create_reader(participant.get(), topic_handle, qos, nullptr), "create reader"));
  Entity writer(check(dds_create_writer(participant.get(), topic_handle, qos, nullptr), "create writer"));
  dds_delete_qos(qos);
  check(dds_write(writer.get(), sample), "write");
  struct ddsi_serdata* serdata = nullptr;
  dds_sample_info_t info;
  dds_return_t n = 0;
  for (int attempt = 0; attempt < 1000 && n == 0; ++attempt) {
    n = dds_takecdr(reader.get(), &serdata, 1, &info, DDS_ANY_STATE);
    if (n == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  if (n <= 0) throw TransportError("DDS: serialized sample did not arrive on " + topic);
  std::vector<std::uint8_t> bytes(ddsi_serdata_size(serdata));
  ddsi_serdata_to_ser(serdata, 0, bytes.size(), bytes.data());
  ddsi_serdata_unref(serdata);
  return bytes;
}

}  // namespace pivot::dds::detail
