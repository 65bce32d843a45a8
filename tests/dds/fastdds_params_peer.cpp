// Parameter services the rmw_fastrtps way, from eProsima Fast DDS (the DDS under ROS 2's
// default RMW), run by test_param_services.py inside a private network namespace:
//   fastdds_params_peer NAME START_VALUE NEW_VALUE
// gets parameter NAME (a double), sets it to NEW_VALUE, then to -1 and to a string, gets it
// again, and describes it with three others and an unknown name; then publishes a SpeedBump on /speed_bump and reads the advice for it on
// /speed_advisory. As rmw_fastrtps does, a request has no payload header and carries the
// related-sample-identity inline QoS naming the client's reply reader; a reply belongs to
// the request whose writer GUID (or reply reader GUID) and sequence number its
// related-sample-identity carries. Prints one JSON object; every wait is bounded.
//
// The samples are raw CDR built and read here (no fastddsgen), under the ROS 2 type names.
#include <chrono>
#include <cstdint>
#include <cstring>
#include <iostream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/TopicDataType.hpp>
#include <fastdds/rtps/common/WriteParams.h>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>

using namespace eprosima::fastdds::dds;
using eprosima::fastrtps::rtps::GUID_t;
using eprosima::fastrtps::rtps::SerializedPayload_t;
using eprosima::fastrtps::rtps::WriteParams;

namespace
{

// One sample: its CDR bytes, encapsulation header included.
struct Raw
{
  std::vector<uint8_t> bytes;
};

// A type whose samples are raw CDR: serialization is a copy.
class RawType : public TopicDataType
{
public:
  explicit RawType(const std::string & name)
  {
    setName(name.c_str());
    m_typeSize = 1 << 16;  // room for any sample of this test
    m_isGetKeyDefined = false;
  }
  bool serialize(void * data, SerializedPayload_t * payload) override
  {
    const auto & bytes = static_cast<Raw *>(data)->bytes;
    if (bytes.size() > payload->max_size) {
      return false;
    }
    std::memcpy(payload->data, bytes.data(), bytes.size());
    payload->length = static_cast<uint32_t>(bytes.size());
    return true;
  }
  bool deserialize(SerializedPayload_t * payload, void * data) override
  {
    auto & bytes = static_cast<Raw *>(data)->bytes;
    bytes.assign(payload->data, payload->data + payload->length);
    return true;
  }
  std::function<uint32_t()> getSerializedSizeProvider(void * data) override
  {
    return [data]() {return static_cast<uint32_t>(static_cast<Raw *>(data)->bytes.size());};
  }
  void * createData() override {return new Raw();}
  void deleteData(void * data) override {delete static_cast<Raw *>(data);}
  bool getKey(void *, eprosima::fastrtps::rtps::InstanceHandle_t *, bool) override {return false;}
};

// Little-endian plain CDR, aligned from the end of the 4-byte encapsulation header.
class CdrOut
{
public:
  CdrOut() : bytes_{0x00, 0x01, 0x00, 0x00} {}
  void u8(uint8_t v) {bytes_.push_back(v);}
  void u32(uint32_t v) {put(&v, 4);}
  void i64(int64_t v) {put(&v, 8);}
  void f64(double v) {put(&v, 8);}
  void str(const std::string & s)
  {
    u32(static_cast<uint32_t>(s.size() + 1));
    bytes_.insert(bytes_.end(), s.begin(), s.end());
    bytes_.push_back(0);
  }
  std::vector<uint8_t> take() {return bytes_;}

private:
  void put(const void * v, size_t n)
  {
    while ((bytes_.size() - 4) % n != 0) {
      bytes_.push_back(0);
    }
    const auto * p = static_cast<const uint8_t *>(v);
    bytes_.insert(bytes_.end(), p, p + n);
  }
  std::vector<uint8_t> bytes_;
};

class CdrIn
{
public:
  explicit CdrIn(const std::vector<uint8_t> & bytes) : bytes_(bytes), at_(4)
  {
    if (bytes_.size() < 4 || bytes_[1] != 0x01) {
      throw std::runtime_error("not little-endian CDR");
    }
  }
  uint8_t u8() {uint8_t v; get(&v, 1); return v;}
  uint32_t u32() {uint32_t v; get(&v, 4); return v;}
  int64_t i64() {int64_t v; get(&v, 8); return v;}
  double f64() {double v; get(&v, 8); return v;}
  std::string str()
  {
    const uint32_t n = u32();
    if (n == 0 || at_ + n > bytes_.size()) {
      throw std::runtime_error("bad string");
    }
    std::string s(bytes_.begin() + at_, bytes_.begin() + at_ + n - 1);
    at_ += n;
    return s;
  }

private:
  void get(void * v, size_t n)
  {
    while ((at_ - 4) % n != 0) {
      ++at_;
    }
    if (at_ + n > bytes_.size()) {
      throw std::runtime_error("sample too short");
    }
    std::memcpy(v, bytes_.data() + at_, n);
    at_ += n;
  }
  const std::vector<uint8_t> & bytes_;
  size_t at_;
};

constexpr uint8_t PARAMETER_DOUBLE = 3;
constexpr uint8_t PARAMETER_STRING = 4;

// rcl_interfaces/ParameterValue with only the type and one scalar set.
void parameter_value(CdrOut & out, uint8_t type, double d, const std::string & s)
{
  out.u8(type);
  out.u8(0);  // bool_value
  out.i64(0);  // integer_value
  out.f64(d);
  out.str(s);
  for (int i = 0; i < 5; ++i) {
    out.u32(0);  // the five array values, empty
  }
}

// Reads a ParameterValue; returns it as JSON {"type", "double", "string"}.
std::string read_parameter_value(CdrIn & in)
{
  const uint8_t type = in.u8();
  in.u8();
  in.i64();
  const double d = in.f64();
  const std::string s = in.str();
  const uint32_t bytes = in.u32();
  for (uint32_t i = 0; i < bytes; ++i) {in.u8();}
  const uint32_t bools = in.u32();
  for (uint32_t i = 0; i < bools; ++i) {in.u8();}
  const uint32_t ints = in.u32();
  for (uint32_t i = 0; i < ints; ++i) {in.i64();}
  const uint32_t doubles = in.u32();
  for (uint32_t i = 0; i < doubles; ++i) {in.f64();}
  const uint32_t strings = in.u32();
  for (uint32_t i = 0; i < strings; ++i) {in.str();}
  std::ostringstream o;
  o.precision(17);
  o << "{\"type\": " << int(type) << ", \"double\": " << d << ", \"string\": \"" << s << "\"}";
  return o.str();
}

std::string json_string(const std::string & s)
{
  std::string o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {o += '\\';}
    o += c;
  }
  return o + "\"";
}

struct Service
{
  DataWriter * writer;
  DataReader * reader;
};

class Peer
{
public:
  Peer()
  {
    DomainParticipantQos qos = PARTICIPANT_QOS_DEFAULT;
    // UDP only: RustDDS has no shared-memory transport.
    qos.transport().use_builtin_transports = false;
    qos.transport().user_transports.push_back(
      std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>());
    qos.name("fastdds_params_peer");
    participant_ = DomainParticipantFactory::get_instance()->create_participant(0, qos);
    if (!participant_) {throw std::runtime_error("create_participant");}
    publisher_ = participant_->create_publisher(PUBLISHER_QOS_DEFAULT);
    subscriber_ = participant_->create_subscriber(SUBSCRIBER_QOS_DEFAULT);
  }
  ~Peer()
  {
    participant_->delete_contained_entities();
    DomainParticipantFactory::get_instance()->delete_participant(participant_);
  }

  // rmw_fastrtps's topics and type names of service /speed_advisor/NAME of type TYPE.
  Service service(const std::string & name, const std::string & type)
  {
    const std::string base = "rcl_interfaces::srv::dds_::" + type;
    TypeSupport request_type(new RawType(base + "_Request_"));
    TypeSupport reply_type(new RawType(base + "_Response_"));
    request_type.register_type(participant_);
    reply_type.register_type(participant_);
    Topic * rq = participant_->create_topic(
      "rq/speed_advisor/" + name + "Request", request_type.get_type_name(), TOPIC_QOS_DEFAULT);
    Topic * rr = participant_->create_topic(
      "rr/speed_advisor/" + name + "Reply", reply_type.get_type_name(), TOPIC_QOS_DEFAULT);
    DataWriterQos wqos = DATAWRITER_QOS_DEFAULT;
    wqos.reliability().kind = RELIABLE_RELIABILITY_QOS;
    wqos.durability().kind = VOLATILE_DURABILITY_QOS;
    DataReaderQos rqos = DATAREADER_QOS_DEFAULT;
    rqos.reliability().kind = RELIABLE_RELIABILITY_QOS;
    rqos.durability().kind = VOLATILE_DURABILITY_QOS;
    return Service{publisher_->create_datawriter(rq, wqos), subscriber_->create_datareader(rr, rqos)};
  }

  // Sends a request the rmw_fastrtps way; the reply's CDR, or empty after timeout.
  std::vector<uint8_t> call(Service & s, std::vector<uint8_t> request, std::string & mismatch)
  {
    Raw sample{std::move(request)};
    WriteParams params;
    params.related_sample_identity().writer_guid() = s.reader->guid();
    if (!s.writer->write(&sample, params)) {
      throw std::runtime_error("write failed");
    }
    const auto sent = params.sample_identity();
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (std::chrono::steady_clock::now() < until) {
      Raw reply;
      SampleInfo info;
      while (s.reader->take_next_sample(&reply, &info) == ReturnCode_t::RETCODE_OK) {
        if (!info.valid_data) {continue;}
        const auto & related = info.related_sample_identity;
        const bool ours = (related.writer_guid() == sent.writer_guid() ||
          related.writer_guid() == s.reader->guid()) &&
          related.sequence_number() == sent.sequence_number();
        if (ours) {
          return reply.bytes;
        }
        std::ostringstream o;
        o << related.writer_guid() << " seq " << related.sequence_number();
        mismatch = o.str();
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return {};
  }

  // A plain ROS 2 topic: rt/NAME of speed_advisor_msgs type TYPE, reliable and volatile.
  DataWriter * topic_writer(const std::string & name, const std::string & type)
  {
    DataWriterQos qos = DATAWRITER_QOS_DEFAULT;
    qos.reliability().kind = RELIABLE_RELIABILITY_QOS;
    qos.durability().kind = VOLATILE_DURABILITY_QOS;
    return publisher_->create_datawriter(topic(name, type), qos);
  }
  DataReader * topic_reader(const std::string & name, const std::string & type)
  {
    DataReaderQos qos = DATAREADER_QOS_DEFAULT;
    qos.reliability().kind = RELIABLE_RELIABILITY_QOS;
    qos.durability().kind = VOLATILE_DURABILITY_QOS;
    return subscriber_->create_datareader(topic(name, type), qos);
  }

  bool matched(const Service & s)
  {
    PublicationMatchedStatus p;
    SubscriptionMatchedStatus r;
    s.writer->get_publication_matched_status(p);
    s.reader->get_subscription_matched_status(r);
    return p.current_count > 0 && r.current_count > 0;
  }

private:
  Topic * topic(const std::string & name, const std::string & type)
  {
    TypeSupport support(new RawType("speed_advisor_msgs::msg::dds_::" + type + "_"));
    support.register_type(participant_);
    return participant_->create_topic("rt/" + name, support.get_type_name(), TOPIC_QOS_DEFAULT);
  }

  DomainParticipant * participant_ = nullptr;
  Publisher * publisher_ = nullptr;
  Subscriber * subscriber_ = nullptr;
};

std::vector<uint8_t> get_request(const std::string & name)
{
  CdrOut out;
  out.u32(1);
  out.str(name);
  return out.take();
}

std::vector<uint8_t> set_request(const std::string & name, uint8_t type, double d, const std::string & s)
{
  CdrOut out;
  out.u32(1);
  out.str(name);
  parameter_value(out, type, d, s);
  return out.take();
}

std::string get_reply(const std::vector<uint8_t> & bytes)
{
  CdrIn in(bytes);
  const uint32_t n = in.u32();
  std::string o = "[";
  for (uint32_t i = 0; i < n; ++i) {
    o += (i ? ", " : "") + read_parameter_value(in);
  }
  return o + "]";
}

std::string set_reply(const std::vector<uint8_t> & bytes)
{
  CdrIn in(bytes);
  const uint32_t n = in.u32();
  std::string o = "[";
  for (uint32_t i = 0; i < n; ++i) {
    const bool ok = in.u8() != 0;
    const std::string reason = in.str();
    o += std::string(i ? ", " : "") + "{\"successful\": " + (ok ? "true" : "false") +
      ", \"reason\": " + json_string(reason) + "}";
  }
  return o + "]";
}

std::vector<uint8_t> describe_request(const std::vector<std::string> & names)
{
  CdrOut out;
  out.u32(static_cast<uint32_t>(names.size()));
  for (const auto & name : names) {
    out.str(name);
  }
  return out.take();
}

// rcl_interfaces/ParameterDescriptor sequence as JSON, the fields by their .msg names; the
// ranges as [[from, to, step]].
std::string describe_reply(const std::vector<uint8_t> & bytes)
{
  CdrIn in(bytes);
  const uint32_t n = in.u32();
  std::ostringstream o;
  o.precision(17);
  o << "[";
  for (uint32_t i = 0; i < n; ++i) {
    const std::string name = in.str();
    const uint8_t type = in.u8();
    const std::string description = in.str();
    const std::string constraints = in.str();
    const bool read_only = in.u8() != 0;
    const bool dynamic_typing = in.u8() != 0;
    o << (i ? ", " : "") << "{\"name\": " << json_string(name) << ", \"type\": " << int(type) <<
      ", \"description\": " << json_string(description) << ", \"additional_constraints\": " <<
      json_string(constraints) << ", \"read_only\": " << (read_only ? "true" : "false") <<
      ", \"dynamic_typing\": " << (dynamic_typing ? "true" : "false") << ", \"floating_point_range\": [";
    const uint32_t floats = in.u32();
    for (uint32_t k = 0; k < floats; ++k) {
      const double from = in.f64();
      const double to = in.f64();
      const double step = in.f64();
      o << (k ? ", " : "") << "[" << from << ", " << to << ", " << step << "]";
    }
    o << "], \"integer_range\": [";
    const uint32_t ints = in.u32();
    for (uint32_t k = 0; k < ints; ++k) {
      const int64_t from = in.i64();
      const int64_t to = in.i64();
      const uint64_t step = static_cast<uint64_t>(in.i64());
      o << (k ? ", " : "") << "[" << from << ", " << to << ", " << step << "]";
    }
    o << "]}";
  }
  o << "]";
  return o.str();
}

// A SpeedBump (std_msgs/Header stamp zero, frame "base_link") of a field of COUNT bumps.
std::vector<uint8_t> speed_bump(uint32_t id, uint32_t count)
{
  CdrOut out;
  out.u32(0);  // header.stamp.sec (int32)
  out.u32(0);  // header.stamp.nanosec
  out.str("base_link");
  out.u32(id);
  out.u8(0);  // shape: trapezoid
  out.f64(0.015);  // height
  out.f64(0.5);  // width
  out.f64(0.5);  // spacing
  out.f64(0.0);  // ramp
  out.u32(count);
  out.f64(40.0);  // distance
  out.f64(12.0);  // ego_speed
  float confidence = 0.9f;
  uint32_t bits;
  std::memcpy(&bits, &confidence, 4);
  out.u32(bits);
  return out.take();
}

// The leading fields of a SpeedAdvisory as JSON {"bump_id", "status", "speed"}.
std::string advisory(const std::vector<uint8_t> & bytes)
{
  CdrIn in(bytes);
  in.u32();  // header.stamp
  in.u32();
  in.str();  // header.frame_id
  const uint32_t bump_id = in.u32();
  const uint8_t status = in.u8();
  const double speed = in.f64();
  std::ostringstream o;
  o.precision(17);
  o << "{\"bump_id\": " << bump_id << ", \"status\": " << int(status) << ", \"speed\": " << speed << "}";
  return o.str();
}

}  // namespace

int main(int argc, char ** argv)
{
  if (argc != 4) {
    std::cerr << "usage: fastdds_params_peer NAME START_VALUE NEW_VALUE\n";
    return 2;
  }
  const std::string name = argv[1];
  const double new_value = std::stod(argv[3]);
  try {
    Peer peer;
    Service get = peer.service("get_parameters", "GetParameters");
    Service set = peer.service("set_parameters", "SetParameters");
    Service describe = peer.service("describe_parameters", "DescribeParameters");
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(15);
    while (!(peer.matched(get) && peer.matched(set) && peer.matched(describe))) {
      if (std::chrono::steady_clock::now() > until) {
        std::cout << "{\"errors\": [\"no match with the node's parameter services within 15 s\"]}\n";
        return 1;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    using Decode = std::string (*)(const std::vector<uint8_t> &);
    struct Call {const char * kind; Service * s; std::vector<uint8_t> request; Decode decode;};
    std::vector<Call> calls = {
      {"get_before", &get, get_request(name), get_reply},
      {"set_valid", &set, set_request(name, PARAMETER_DOUBLE, new_value, ""), set_reply},
      {"set_negative", &set, set_request(name, PARAMETER_DOUBLE, -1.0, ""), set_reply},
      {"set_string", &set, set_request(name, PARAMETER_STRING, 0.0, "fast"), set_reply},
      {"get_after", &get, get_request(name), get_reply},
      // The parameters test_param_services.py describes the rmw_cyclonedds way too.
      {"describe", &describe, describe_request({name, "node.first_advice_budget_s",
        "node.warm_start_cache_size", "node.input_topic", "no.such_parameter"}), describe_reply},
    };
    std::string out = "{\"errors\": [], \"calls\": [";
    for (size_t i = 0; i < calls.size(); ++i) {
      std::string mismatch;
      const auto reply = peer.call(*calls[i].s, calls[i].request, mismatch);
      const std::string decoded = reply.empty() ? "null" : calls[i].decode(reply);
      out += std::string(i ? ", " : "") + "{\"kind\": \"" + calls[i].kind + "\", \"reply\": " +
        decoded + ", \"other_replies\": " + (mismatch.empty() ? "[]" : "[" + json_string(mismatch) + "]") + "}";
    }
    out += "], \"advisories\": [";
    // Topics both ways: a field to the node, its advice back (the new limit in force).
    DataWriter * bumps = peer.topic_writer("speed_bump", "SpeedBump");
    DataReader * advice = peer.topic_reader("speed_advisory", "SpeedAdvisory");
    const auto match_until = std::chrono::steady_clock::now() + std::chrono::seconds(15);
    for (;;) {
      PublicationMatchedStatus p;
      SubscriptionMatchedStatus r;
      bumps->get_publication_matched_status(p);
      advice->get_subscription_matched_status(r);
      if (p.current_count > 0 && r.current_count > 0) {break;}
      if (std::chrono::steady_clock::now() > match_until) {
        throw std::runtime_error("no match with the node's speed_bump reader and speed_advisory writer within 15 s");
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    Raw bump{speed_bump(1, 6)};
    if (!bumps->write(&bump)) {throw std::runtime_error("SpeedBump write failed");}
    const auto advice_until = std::chrono::steady_clock::now() + std::chrono::seconds(15);
    size_t advisories = 0;
    while (advisories == 0 && std::chrono::steady_clock::now() < advice_until) {
      Raw sample;
      SampleInfo info;
      while (advice->take_next_sample(&sample, &info) == ReturnCode_t::RETCODE_OK) {
        if (!info.valid_data) {continue;}
        out += std::string(advisories++ ? ", " : "") + advisory(sample.bytes);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    std::cout << out << "]}\n";
  } catch (const std::exception & e) {
    std::cout << "{\"errors\": [" << json_string(e.what()) << "]}\n";
    return 1;
  }
  return 0;
}
