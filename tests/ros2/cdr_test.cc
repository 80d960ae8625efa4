#include "ros2/cdr.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <limits>
#include <vector>

#include "tests/support/error_of.h"

namespace cubreach::ros2 {
namespace {

using test_support::ErrorOf;
using Bytes = std::vector<std::uint8_t>;

JointState SampleJointState() {
  JointState m;
  m.header.stamp = {1'700'000'000, 123'456'789};
  m.header.frame_id = "root_link";
  m.name = {"r_shoulder_pitch", "r_shoulder_roll", "r_elbow"};
  m.position = {0.1, -0.25, 1.5};
  m.velocity = {};
  m.effort = {1e-9, std::numeric_limits<double>::infinity(), -0.0};
  return m;
}

JointTrajectory SampleTrajectory() {
  JointTrajectory m;
  m.header.stamp = {5, 6};
  m.header.frame_id = "";
  m.joint_names = {"a", "bb"};
  JointTrajectoryPoint p;
  p.positions = {1.0, 2.0};
  p.velocities = {0.5};
  p.time_from_start = {1, 500'000'000};
  m.points = {p, JointTrajectoryPoint{}, p};
  return m;
}

Float64MultiArray SampleMultiArray() {
  Float64MultiArray m;
  m.layout.dim = {{"rows", 2, 6}, {"cols", 3, 3}};
  m.layout.data_offset = 1;
  m.data = {0, 1, 2, 3, 4, 5, 6};
  return m;
}

Image SampleImage() {
  Image m;
  m.header.stamp = {7, 8};
  m.header.frame_id = "left_eye";
  m.height = 2;
  m.width = 3;
  m.encoding = "rgb8";
  m.is_bigendian = 0;
  m.step = 9;
  for (int i = 0; i < 18; ++i) m.data.push_back(static_cast<std::uint8_t>(i * 13));
  return m;
}

PointStamped SamplePointStamped() {
  PointStamped m;
  m.header.stamp = {-1, 5};
  m.header.frame_id = "w";
  m.point = {1.0, 2.0, -0.5};
  return m;
}

GTEST_TEST(Cdr, RoundTripsEveryMessage) {
  EXPECT_EQ(Decode<JointState>(Encode(SampleJointState())), SampleJointState());
  EXPECT_EQ(Decode<JointTrajectory>(Encode(SampleTrajectory())), SampleTrajectory());
  EXPECT_EQ(Decode<Float64MultiArray>(Encode(SampleMultiArray())), SampleMultiArray());
  EXPECT_EQ(Decode<Image>(Encode(SampleImage())), SampleImage());
  EXPECT_EQ(Decode<PointStamped>(Encode(SamplePointStamped())), SamplePointStamped());
  EXPECT_EQ(Decode<String>(Encode(String{"héllo"})), String{"héllo"});
  EXPECT_EQ(Decode<String>(Encode(String{""})), String{""});
  EXPECT_EQ(Decode<JointState>(Encode(JointState{})), JointState{});
  EXPECT_EQ(Decode<Time>(Encode(Time{-3, 4})), (Time{-3, 4}));
  EXPECT_EQ(Decode<Header>(Encode(Header{{1, 2}, "x"})), (Header{{1, 2}, "x"}));
}

GTEST_TEST(Cdr, EncodeClearsTheBufferAndKeepsItsCapacity) {
  Bytes out;
  Encode(SampleImage(), &out);
  const std::size_t capacity = out.capacity();
  const std::uint8_t* data = out.data();
  Encode(String{"a"}, &out);
  // Padded to a multiple of 4 after the header, as Cyclone DDS sends it: 2 bytes, counted in
  // the encapsulation options' low bits.
  EXPECT_EQ(out, (Bytes{0, 1, 0, 2, 2, 0, 0, 0, 'a', 0, 0, 0}));
  EXPECT_EQ(out.capacity(), capacity);
  EXPECT_EQ(out.data(), data);
}

// A JointState worked by hand. Offsets count from after the 4-byte encapsulation header.
GTEST_TEST(Cdr, JointStateBytesWorkedByHand) {
  JointState m;
  m.header.stamp = {1, 2};
  m.header.frame_id = "ab";
  m.name = {"elbow"};
  m.position = {0.5};
  m.velocity = {};
  m.effort = {-2.0};
  const Bytes expected = {
      0x00, 0x01, 0x00, 0x00,                          // encapsulation: CDR_LE, options 0
      0x01, 0x00, 0x00, 0x00,                          //  0: stamp.sec = 1
      0x02, 0x00, 0x00, 0x00,                          //  4: stamp.nanosec = 2
      0x03, 0x00, 0x00, 0x00,                          //  8: frame_id length 3 (with the NUL)
      'a',  'b',  0x00,                                // 12: "ab" NUL
      0x00,                                            // 15: pad to 16 (the count is a uint32)
      0x01, 0x00, 0x00, 0x00,                          // 16: name count 1
      0x06, 0x00, 0x00, 0x00,                          // 20: name[0] length 6
      'e',  'l',  'b',  'o',  'w',  0x00,              // 24: "elbow" NUL
      0x00, 0x00,                                      // 30: pad to 32
      0x01, 0x00, 0x00, 0x00,                          // 32: position count 1
      0x00, 0x00, 0x00, 0x00,                          // 36: pad to 40: a float64 is aligned to 8
      0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xe0, 0x3f,  // 40: 0.5 = 0x3fe0000000000000
      0x00, 0x00, 0x00, 0x00,                          // 48: velocity count 0, no padding
      0x01, 0x00, 0x00, 0x00,                          // 52: effort count 1 (56 is aligned)
      0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xc0,  // 56: -2.0 = 0xc000000000000000
  };
  EXPECT_EQ(Encode(m), expected);
  EXPECT_EQ(Decode<JointState>(expected), m);
}

GTEST_TEST(Cdr, PointStampedBytesWorkedByHand) {
  const Bytes expected = {
      0x00, 0x01, 0x00, 0x00,                          // encapsulation
      0xff, 0xff, 0xff, 0xff,                          //  0: stamp.sec = -1
      0x05, 0x00, 0x00, 0x00,                          //  4: stamp.nanosec = 5
      0x02, 0x00, 0x00, 0x00,                          //  8: frame_id length 2
      'w',  0x00,                                      // 12: "w" NUL
      0x00, 0x00,                                      // 14: pad to 16 for point.x
      0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xf0, 0x3f,  // 16: x = 1.0
      0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x40,  // 24: y = 2.0
      0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xe0, 0xbf,  // 32: z = -0.5
  };
  EXPECT_EQ(Encode(SamplePointStamped()), expected);
  EXPECT_EQ(Decode<PointStamped>(expected), SamplePointStamped());
}

template <class T>
void ExpectEveryTruncationRejected(const T& msg) {
  const Bytes full = Encode(msg);
  // The trailing padding (its length in the options' low two bits) is no content.
  const std::size_t content = full.size() - (full[3] & 0x03u);
  for (std::size_t n = 0; n < content; ++n) {
    const std::span<const std::uint8_t> prefix(full.data(), n);
    EXPECT_THROW(Decode<T>(prefix), CdrError) << "prefix of " << n << " of " << full.size();
  }
  EXPECT_EQ(Decode<T>(full), msg);
}

GTEST_TEST(Cdr, DecodersRejectEveryTruncation) {
  ExpectEveryTruncationRejected(SampleJointState());
  ExpectEveryTruncationRejected(SamplePointStamped());
  ExpectEveryTruncationRejected(SampleTrajectory());
  ExpectEveryTruncationRejected(String{"hello"});
  ExpectEveryTruncationRejected(SampleMultiArray());
  ExpectEveryTruncationRejected(SampleImage());
}

GTEST_TEST(Cdr, TrailingPaddingIsIgnored) {
  Bytes bytes = Encode(String{"abc"});
  bytes.resize(bytes.size() + 3, 0);
  EXPECT_EQ(Decode<String>(bytes).data, "abc");
}

GTEST_TEST(Cdr, MalformedPayloadsAreRefusedWithTheirOffset) {
  EXPECT_EQ(ErrorOf([] {
              Decode<String>(Bytes{0, 1});
            }),
            "CDR payload of 2 bytes, offset 0: 2 bytes, shorter than the 4-byte encapsulation "
            "header");
  EXPECT_EQ(ErrorOf([] {
              Decode<String>(Bytes{0, 0, 0, 0, 1, 0, 0, 0, 0});
            }),
            "CDR payload of 9 bytes, offset 0: encapsulation 00 00 is not CDR_LE (00 01)");
  EXPECT_EQ(ErrorOf([] {
              Decode<String>(Bytes{0, 1, 0, 0, 2, 0, 0, 0, 'a', 'b'});
            }),
            "CDR payload of 10 bytes, offset 4: data: string without its NUL");
  EXPECT_EQ(ErrorOf([] {
              Decode<String>(Bytes{0, 1, 0, 0, 0, 0, 0, 0});
            }),
            "CDR payload of 8 bytes, offset 4: data: string length 0 (a string has at least its "
            "NUL)");
  EXPECT_EQ(ErrorOf([] {
              Decode<String>(Bytes{0, 1, 0, 0, 9, 0, 0, 0, 'a', 0});
            }),
            "CDR payload of 10 bytes, offset 4: data: string of 9 bytes, 2 left");
  // A header, then a count of 2^32 - 1 names: refused before anything is allocated.
  const Bytes absurd = {0,    1,    0,    0,                 // encapsulation
                        0,    0,    0,    0,    0, 0, 0, 0,  // stamp
                        1,    0,    0,    0,    0, 0, 0, 0,  // frame_id "" and its padding
                        0xff, 0xff, 0xff, 0xff,              // name count (absolute offset 20)
                        0,    0,    0,    0};
  EXPECT_EQ(ErrorOf([&] { Decode<JointState>(absurd); }),
            "CDR payload of 28 bytes, offset 20: name has 4294967295 elements, more than the 4 "
            "bytes left can hold");
  Bytes doubles = Encode(JointState{});
  doubles[16] = 2;  // position: 2 doubles, none there
  EXPECT_THROW(Decode<JointState>(doubles), CdrError);
}

GTEST_TEST(Time, NanosConvertBothWays) {
  EXPECT_EQ(TimeFromNanos(1'500'000'001), (Time{1, 500'000'001}));
  EXPECT_EQ(TimeFromNanos(-1), (Time{-1, 999'999'999}));
  EXPECT_EQ(TimeFromNanos(0), (Time{0, 0}));
  for (const std::int64_t ns :
       {std::int64_t{0}, std::int64_t{-1}, std::int64_t{1'700'000'000'123'456'789},
        std::int64_t{-2'000'000'000'5}}) {
    EXPECT_EQ(NanosOf(TimeFromNanos(ns)), ns);
  }
  EXPECT_EQ(TimeFromNanos(std::numeric_limits<std::int64_t>::max()).sec,
            std::numeric_limits<std::int32_t>::max());
}

}  // namespace
}  // namespace cubreach::ros2
