// For every message type: the bytes a pivot writer puts on the wire for a fixed sample (4-byte
// encapsulation header + XCDR1 body) equal bytes built here by hand from the ROS 2 field list,
// alignment and padding included. Also the ROS 2 type names.
#include "dds_test_env.hpp"
#include "messages.hpp"
#include "transport.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

namespace pivot::dds {
namespace {

/// XCDR1 little-endian by hand: primitives aligned to their size (8 for float64) from the body start;
/// strings as uint32 length (with the NUL) + bytes + NUL; sequences as uint32 count + elements.
class Cdr {
 public:
  void align(std::size_t n) {
    while (body_.size() % n != 0) body_.push_back(0);
  }
  template <class T>
  void put(T value) {
    align(sizeof(T));
    std::uint8_t raw[sizeof(T)];
    std::memcpy(raw, &value, sizeof(T));  // the test machine is little-endian (x86-64, aarch64)
    body_.insert(body_.end(), raw, raw + sizeof(T));
  }
  void u8(std::uint8_t v) { put(v); }
  void i8(std::int8_t v) { put(v); }
  void u32(std::uint32_t v) { put(v); }
  void i32(std::int32_t v) { put(v); }
  void f64(double v) { put(v); }
  void str(const std::string& s) {
    u32(static_cast<std::uint32_t>(s.size() + 1));
    body_.insert(body_.end(), s.begin(), s.end());
    body_.push_back(0);
  }
  void time(std::int32_t sec, std::uint32_t nanosec) {
    i32(sec);
    u32(nanosec);
  }
  /// Header (4 bytes: CDR_LE = 00 01, options with the count of padding bytes appended to reach a
  /// multiple of 4) + body + padding.
  std::vector<std::uint8_t> bytes() const {
    std::vector<std::uint8_t> body = body_;
    std::uint8_t pad = 0;
    while (body.size() % 4 != 0) {
      body.push_back(0);
      ++pad;
    }
    std::vector<std::uint8_t> out = {0x00, 0x01, 0x00, pad};
    out.insert(out.end(), body.begin(), body.end());
    return out;
  }

 private:
  std::vector<std::uint8_t> body_;
};

class DdsLayout : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { test::useLoopback(); }
  void SetUp() override { participant_ = std::make_unique<detail::Participant>(test::testDomainId()); }
  std::vector<std::uint8_t> wire(const dds_topic_descriptor_t* descriptor, const void* sample) {
    return detail::serializeSample(*participant_, descriptor, sample);
  }
  std::unique_ptr<detail::Participant> participant_;
};

std::string hex(const std::vector<std::uint8_t>& bytes) {
  static const char* digits = "0123456789abcdef";
  std::string s;
  for (std::size_t i = 0; i < bytes.size(); ++i) {
    if (i % 16 == 0) s += "\n";
    s += digits[bytes[i] >> 4];
    s += digits[bytes[i] & 15];
    s += ' ';
  }
  return s;
}

#define EXPECT_BYTES(actual, expected) EXPECT_EQ(hex(actual), hex(expected))

char* text(const char* s) { return const_cast<char*>(s); }

TEST_F(DdsLayout, TypeNamesFollowTheRos2IdlMapping) {
  EXPECT_STREQ(builtin_interfaces_msg_dds__Time__desc.m_typename, "builtin_interfaces::msg::dds_::Time_");
  EXPECT_STREQ(std_msgs_msg_dds__Header__desc.m_typename, "std_msgs::msg::dds_::Header_");
  EXPECT_STREQ(lbr_fri_idl_msg_dds__LBRState__desc.m_typename, "lbr_fri_idl::msg::dds_::LBRState_");
  EXPECT_STREQ(lbr_fri_idl_msg_dds__LBRJointPositionCommand__desc.m_typename,
               "lbr_fri_idl::msg::dds_::LBRJointPositionCommand_");
  EXPECT_STREQ(sensor_msgs_msg_dds__JointState__desc.m_typename, "sensor_msgs::msg::dds_::JointState_");
  EXPECT_STREQ(sensor_msgs_msg_dds__Image__desc.m_typename, "sensor_msgs::msg::dds_::Image_");
  EXPECT_STREQ(sensor_msgs_msg_dds__CameraInfo__desc.m_typename, "sensor_msgs::msg::dds_::CameraInfo_");
  EXPECT_STREQ(std_msgs_msg_dds__Float64MultiArray__desc.m_typename, "std_msgs::msg::dds_::Float64MultiArray_");
  EXPECT_STREQ(pivot_msgs_msg_dds__ServoStatus__desc.m_typename, "pivot_msgs::msg::dds_::ServoStatus_");
  EXPECT_EQ(detail::rosTopic("/lbr/state"), "rt/lbr/state");
  EXPECT_EQ(detail::rosTopic("endoscope/image_raw"), "rt/endoscope/image_raw");
}

TEST_F(DdsLayout, Time) {
  detail::TimeMsg msg{-3, 123456789u};
  Cdr cdr;
  cdr.time(-3, 123456789u);
  EXPECT_BYTES(wire(&builtin_interfaces_msg_dds__Time__desc, &msg), cdr.bytes());
}

TEST_F(DdsLayout, HeaderStringIsPadded) {
  detail::HeaderMsg msg{};
  msg.stamp = {17, 5};
  msg.frame_id = text("cam");  // 4 bytes with the NUL
  Cdr cdr;
  cdr.time(17, 5);
  cdr.str("cam");
  EXPECT_BYTES(wire(&std_msgs_msg_dds__Header__desc, &msg), cdr.bytes());
  msg.frame_id = text("world");  // 6 bytes: the body ends unaligned, padded to 4
  Cdr cdr2;
  cdr2.time(17, 5);
  cdr2.str("world");
  EXPECT_BYTES(wire(&std_msgs_msg_dds__Header__desc, &msg), cdr2.bytes());
}

TEST_F(DdsLayout, LbrState) {
  detail::LbrStateMsg msg{};
  msg.sample_time = 0.005;
  const std::int8_t modes[8] = {4, 3, 0, 2, 1, 1, 0, 0};
  msg.session_state = modes[0];
  msg.connection_quality = modes[1];
  msg.safety_state = modes[2];
  msg.operation_mode = modes[3];
  msg.drive_state = modes[4];
  msg.client_command_mode = modes[5];
  msg.overlay_type = modes[6];
  msg.control_mode = modes[7];
  msg.time_stamp_sec = 1700000000u;
  msg.time_stamp_nano_sec = 250000000u;
  for (int j = 0; j < 7; ++j) {
    msg.measured_joint_position[j] = 0.1 * j;
    msg.commanded_joint_position[j] = 0.1 * j + 0.01;
    msg.measured_torque[j] = -1.0 * j;
    msg.commanded_torque[j] = 2.0 * j;
    msg.external_torque[j] = 0.5 * j;
    msg.ipo_joint_position[j] = 0.1 * j + 0.02;
  }
  msg.tracking_performance = 0.97;
  Cdr cdr;
  cdr.f64(0.005);
  for (std::int8_t m : modes) cdr.i8(m);
  cdr.u32(1700000000u);
  cdr.u32(250000000u);
  for (int j = 0; j < 7; ++j) cdr.f64(0.1 * j);
  for (int j = 0; j < 7; ++j) cdr.f64(0.1 * j + 0.01);
  for (int j = 0; j < 7; ++j) cdr.f64(-1.0 * j);
  for (int j = 0; j < 7; ++j) cdr.f64(2.0 * j);
  for (int j = 0; j < 7; ++j) cdr.f64(0.5 * j);
  for (int j = 0; j < 7; ++j) cdr.f64(0.1 * j + 0.02);
  cdr.f64(0.97);
  const std::vector<std::uint8_t> bytes = wire(&lbr_fri_idl_msg_dds__LBRState__desc, &msg);
  EXPECT_BYTES(bytes, cdr.bytes());
  EXPECT_EQ(bytes.size(), 4u + 8 + 8 + 8 + 6 * 7 * 8 + 8);
}

TEST_F(DdsLayout, LbrJointPositionCommand) {
  detail::LbrCommandMsg msg{};
  Cdr cdr;
  for (int j = 0; j < 7; ++j) {
    msg.joint_position[j] = -0.3 + 0.1 * j;
    cdr.f64(-0.3 + 0.1 * j);
  }
  EXPECT_BYTES(wire(&lbr_fri_idl_msg_dds__LBRJointPositionCommand__desc, &msg), cdr.bytes());
}

TEST_F(DdsLayout, JointState) {
  char* names[2] = {text("lbr_A1"), text("lbr_A2")};
  double position[2] = {0.25, -0.5};
  double velocity[2] = {1.0, 2.0};
  detail::JointStateMsg msg{};
  msg.header.stamp = {1, 2};
  msg.header.frame_id = text("");
  msg.name = {2, 2, names, false};
  msg.position = {2, 2, position, false};
  msg.velocity = {2, 2, velocity, false};
  msg.effort = {0, 0, nullptr, false};
  Cdr cdr;
  cdr.time(1, 2);
  cdr.str("");
  cdr.u32(2);
  cdr.str("lbr_A1");
  cdr.str("lbr_A2");
  cdr.u32(2);
  cdr.f64(0.25);  // aligned to 8 after the count
  cdr.f64(-0.5);
  cdr.u32(2);
  cdr.f64(1.0);
  cdr.f64(2.0);
  cdr.u32(0);
  EXPECT_BYTES(wire(&sensor_msgs_msg_dds__JointState__desc, &msg), cdr.bytes());
}

TEST_F(DdsLayout, Image) {
  std::uint8_t pixels[2 * 3 * 3];
  for (int i = 0; i < 18; ++i) pixels[i] = static_cast<std::uint8_t>(10 + i);
  detail::ImageMsg msg{};
  msg.header.stamp = {100, 999};
  msg.header.frame_id = text("endoscope");
  msg.height = 2;
  msg.width = 3;
  msg.encoding = text("rgb8");
  msg.is_bigendian = 0;
  msg.step = 9;
  msg.data = {18, 18, pixels, false};
  Cdr cdr;
  cdr.time(100, 999);
  cdr.str("endoscope");
  cdr.u32(2);
  cdr.u32(3);
  cdr.str("rgb8");
  cdr.u8(0);
  cdr.u32(9);
  cdr.u32(18);
  for (int i = 0; i < 18; ++i) cdr.u8(pixels[i]);
  EXPECT_BYTES(wire(&sensor_msgs_msg_dds__Image__desc, &msg), cdr.bytes());
}

TEST_F(DdsLayout, CameraInfo) {
  double d[5] = {-0.3, 0.1, 0.001, -0.002, 0.0};
  detail::CameraInfoMsg msg{};
  msg.header.stamp = {5, 6};
  msg.header.frame_id = text("cam");
  msg.height = 480;
  msg.width = 640;
  msg.distortion_model = text("plumb_bob");
  msg.d = {5, 5, d, false};
  for (int i = 0; i < 9; ++i) {
    msg.k[i] = 1.0 + i;
    msg.r[i] = i % 4 == 0 ? 1.0 : 0.0;
  }
  for (int i = 0; i < 12; ++i) msg.p[i] = 0.5 * i;
  msg.binning_x = 1;
  msg.binning_y = 2;
  msg.roi = {3, 4, 5, 6, true};
  Cdr cdr;
  cdr.time(5, 6);
  cdr.str("cam");
  cdr.u32(480);
  cdr.u32(640);
  cdr.str("plumb_bob");
  cdr.u32(5);
  for (double v : d) cdr.f64(v);
  for (int i = 0; i < 9; ++i) cdr.f64(1.0 + i);
  for (int i = 0; i < 9; ++i) cdr.f64(i % 4 == 0 ? 1.0 : 0.0);
  for (int i = 0; i < 12; ++i) cdr.f64(0.5 * i);
  cdr.u32(1);
  cdr.u32(2);
  cdr.u32(3);
  cdr.u32(4);
  cdr.u32(5);
  cdr.u32(6);
  cdr.u8(1);  // boolean
  EXPECT_BYTES(wire(&sensor_msgs_msg_dds__CameraInfo__desc, &msg), cdr.bytes());
}

TEST_F(DdsLayout, Float64MultiArrayWithLayout) {
  std_msgs_msg_dds__MultiArrayDimension_ dims[1] = {{text("joints"), 7, 7}};
  double data[3] = {1.5, -2.5, 3.25};
  detail::Float64MultiArrayMsg msg{};
  msg.layout.dim = {1, 1, dims, false};
  msg.layout.data_offset = 2;
  msg.data = {3, 3, data, false};
  Cdr cdr;
  cdr.u32(1);
  cdr.str("joints");
  cdr.u32(7);
  cdr.u32(7);
  cdr.u32(2);
  cdr.u32(3);
  for (double v : data) cdr.f64(v);
  EXPECT_BYTES(wire(&std_msgs_msg_dds__Float64MultiArray__desc, &msg), cdr.bytes());
}

TEST_F(DdsLayout, StringInt32Empty) {
  detail::StringMsg s{text("go")};
  Cdr a;
  a.str("go");
  EXPECT_BYTES(wire(&std_msgs_msg_dds__String__desc, &s), a.bytes());
  detail::Int32Msg i{-7};
  Cdr b;
  b.i32(-7);
  EXPECT_BYTES(wire(&std_msgs_msg_dds__Int32__desc, &i), b.bytes());
  detail::EmptyMsg e{0};
  Cdr c;
  c.u8(0);
  EXPECT_BYTES(wire(&std_msgs_msg_dds__Empty__desc, &e), c.bytes());
}

TEST_F(DdsLayout, ServoStatus) {
  detail::ServoStatusMsg msg{};
  msg.header.stamp = {9, 10};
  msg.header.frame_id = text("");
  msg.state = text("Servoing");
  msg.reason = text("");
  msg.current_vertex = 2;
  msg.target_vertex = 5;
  msg.mpd_px = 12.5;
  msg.rcm_deviation_m = 0.0015;
  msg.lambda = 0.8;
  for (int i = 0; i < 6; ++i) msg.task_error[i] = 0.01 * (i + 1);
  msg.time_s = 42.0;
  msg.refused_joint_states = 3;
  msg.refused_frames = 1;
  msg.last_refusal = text("nan");
  Cdr cdr;
  cdr.time(9, 10);
  cdr.str("");
  cdr.str("Servoing");
  cdr.str("");
  cdr.i32(2);
  cdr.i32(5);
  cdr.f64(12.5);
  cdr.f64(0.0015);
  cdr.f64(0.8);
  for (int i = 0; i < 6; ++i) cdr.f64(0.01 * (i + 1));
  cdr.f64(42.0);
  cdr.u32(3);
  cdr.u32(1);
  cdr.str("nan");
  EXPECT_BYTES(wire(&pivot_msgs_msg_dds__ServoStatus__desc, &msg), cdr.bytes());
}

TEST_F(DdsLayout, SimGroundTruth) {
  double q[2] = {0.1, 0.2};
  detail::GroundTruthMsg msg{};
  msg.header.stamp = {1, 0};
  msg.header.frame_id = text("world");
  msg.time_s = 3.5;
  msg.q = {2, 2, q, false};
  for (int i = 0; i < 3; ++i) {
    msg.camera_position[i] = i;
    msg.phantom_position[i] = 10 + i;
    msg.trocar_position[i] = 20 + i;
  }
  for (int i = 0; i < 4; ++i) {
    msg.camera_orientation[i] = 0.5;
    msg.phantom_orientation[i] = i == 3 ? 1.0 : 0.0;
  }
  msg.rcm_deviation_m = 0.002;
  msg.insertion_m = 0.05;
  msg.wall_force_n = 1.5;
  for (int i = 0; i < 3; ++i) msg.tissue_position[i] = 30 + i;
  for (int i = 0; i < 4; ++i) msg.tissue_orientation[i] = i == 3 ? 1.0 : 0.0;
  Cdr cdr;
  cdr.time(1, 0);
  cdr.str("world");
  cdr.f64(3.5);
  cdr.u32(2);
  cdr.f64(0.1);
  cdr.f64(0.2);
  for (int i = 0; i < 3; ++i) cdr.f64(i);
  for (int i = 0; i < 4; ++i) cdr.f64(0.5);
  for (int i = 0; i < 3; ++i) cdr.f64(10 + i);
  for (int i = 0; i < 4; ++i) cdr.f64(i == 3 ? 1.0 : 0.0);
  for (int i = 0; i < 3; ++i) cdr.f64(20 + i);
  cdr.f64(0.002);
  cdr.f64(0.05);
  cdr.f64(1.5);
  for (int i = 0; i < 3; ++i) cdr.f64(30 + i);
  for (int i = 0; i < 4; ++i) cdr.f64(i == 3 ? 1.0 : 0.0);
  EXPECT_BYTES(wire(&pivot_msgs_msg_dds__SimGroundTruth__desc, &msg), cdr.bytes());
}

TEST_F(DdsLayout, SimActAndResult) {
  pivot_msgs_msg_dds__SimAct_ act{7, text("phantom"), text("move_to 0.1 0 2")};
  Cdr a;
  a.u32(7);
  a.str("phantom");
  a.str("move_to 0.1 0 2");
  EXPECT_BYTES(wire(&pivot_msgs_msg_dds__SimAct__desc, &act), a.bytes());
  pivot_msgs_msg_dds__SimActResult_ result{7, text(""), 1, 2, 3};
  Cdr r;
  r.u32(7);
  r.str("");
  r.i32(1);
  r.i32(2);
  r.i32(3);
  EXPECT_BYTES(wire(&pivot_msgs_msg_dds__SimActResult__desc, &result), r.bytes());
}

// The ventilator's cycle: header, then the cycle number (the field cannot be called `sequence`, an IDL keyword),
// period and delay, each aligned as CDR requires.
TEST_F(DdsLayout, VentilatorCycle) {
  EXPECT_STREQ(pivot_msgs_msg_dds__VentilatorCycle__desc.m_typename, "pivot_msgs::msg::dds_::VentilatorCycle_");
  detail::VentilatorCycleMsg msg{};
  msg.header.stamp = {11, 12};
  msg.header.frame_id = text("ventilator");
  msg.cycle_number = 42;
  msg.period_s = 5.0;
  msg.delay_s = 0.004;
  Cdr cdr;
  cdr.time(11, 12);
  cdr.str("ventilator");
  cdr.u32(42);
  cdr.f64(5.0);
  cdr.f64(0.004);
  EXPECT_BYTES(wire(&pivot_msgs_msg_dds__VentilatorCycle__desc, &msg), cdr.bytes());
}

}  // namespace
}  // namespace pivot::dds
