#pragma once
// Internal: thin RAII wrappers over the Cyclone DDS C API (participant, topic, writer, reader with a
// data-available callback) and the QoS profiles ROS 2 nodes use. Not installed; public headers never
// include it.

#include <pivot/dds/domain.hpp>

#include <dds/dds.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace pivot::dds::detail {

/// A DDS call failed (creation of an entity, write); the message names the call and the return code.
using TransportError = DdsError;

/// QoS as ROS 2 nodes use them (README, "DDS backends").
enum class QosProfile {
  kRobot,   ///< joint states and commands: reliable, volatile, keep-last 1
  kSensor,  ///< images and camera_info: best-effort, volatile, keep-last 1
  kStatus,  ///< pivot's status and requests: reliable, volatile, keep-last 10
};

/// Owns one DDS entity handle; deletes it (and its children) on destruction.
class Entity {
 public:
  Entity() = default;
  explicit Entity(dds_entity_t handle) : handle_(handle) {}
  ~Entity() { reset(); }
  Entity(const Entity&) = delete;
  Entity& operator=(const Entity&) = delete;
  Entity(Entity&& other) noexcept : handle_(other.handle_) { other.handle_ = 0; }
  Entity& operator=(Entity&& other) noexcept;
  dds_entity_t get() const { return handle_; }
  void reset();

 private:
  dds_entity_t handle_ = 0;
};

/// A domain participant on @p domain_id (the configuration comes from CYCLONEDDS_URI).
class Participant {
 public:
  explicit Participant(int domain_id);
  dds_entity_t get() const { return participant_.get(); }
  int domainId() const { return domain_id_; }
  /// The topic of @p name with @p descriptor, created once per participant.
  dds_entity_t topic(const dds_topic_descriptor_t* descriptor, const std::string& name);

 private:
  Entity participant_;
  int domain_id_;
  struct TopicEntry {
    std::string name;
    const dds_topic_descriptor_t* descriptor;
    dds_entity_t handle;
  };
  std::vector<TopicEntry> topics_;
};

/// The ROS 2 topic name: "rt" + the ROS name ("/lbr/state" → "rt/lbr/state").
std::string rosTopic(const std::string& ros_name);

/// A data writer; writes XCDR1 (ROS 2's representation).
class Writer {
 public:
  Writer(Participant& participant, const dds_topic_descriptor_t* descriptor, const std::string& topic,
         QosProfile qos);
  /// @throws TransportError when the write fails.
  void write(const void* sample);
  /// Number of readers matched (for start-up waits and tests).
  int matchedReaders() const;
  dds_entity_t get() const { return writer_.get(); }

 private:
  Entity writer_;
  std::string topic_;
};

/// A data reader; @p on_data runs on Cyclone's receive thread for every arriving sample (taken, valid
/// samples only). The sample pointer is valid during the call only.
class Reader {
 public:
  using Callback = std::function<void(const void* sample, const dds_sample_info_t& info)>;
  Reader(Participant& participant, const dds_topic_descriptor_t* descriptor, const std::string& topic,
         QosProfile qos, Callback on_data);
  ~Reader();
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;
  int matchedWriters() const;
  dds_entity_t get() const { return reader_.get(); }

 private:
  static void onDataAvailable(dds_entity_t reader, void* arg);
  void drain();
  Callback on_data_;
  Entity reader_;
};

/// The QoS of @p profile (caller deletes with dds_delete_qos).
dds_qos_t* makeQos(QosProfile profile);

/// The serialized form of @p sample exactly as a writer of this library puts it on the wire: the 4-byte
/// encapsulation header followed by the XCDR1 body. Written through a writer and taken back as CDR by a
/// reader on the same participant (dds_takecdr + ddsi_serdata_to_ser).
std::vector<std::uint8_t> serializeSample(Participant& participant, const dds_topic_descriptor_t* descriptor,
                                          const void* sample);

}  // namespace pivot::dds::detail
