#pragma once

/// @file
/// The messages of ros2/messages.h in the bytes ROS 2 puts on the wire and in rosbag2/MCAP
/// files: XCDR1, little-endian, after the 4-byte encapsulation header `00 01 00 0p` (CDR_LE;
/// p, the trailing padding's length, see Encode). Alignment counts from after that header; a
/// primitive is aligned to its size (so float64 to 8, XCDR1's rule); a string is a uint32
/// length counting its terminating NUL, its bytes and the NUL; a sequence is a uint32 count
/// and then its elements, each aligned as it would be alone (no padding when empty).

#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "ros2/messages.h"

namespace cubreach::ros2 {

/// A CDR payload that cannot be decoded: what was wrong and at which byte offset (counted from
/// the start of the payload, encapsulation header included).
class CdrError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Encodes `msg` into `out`, which is cleared first (its capacity is kept, so a caller
/// encoding many messages reuses one buffer). The payload ends padded to a multiple of 4
/// bytes with the padding's length in the encapsulation options, byte for byte what Cyclone
/// DDS sends (tests/dds/cdr_identity_test.cc).
void Encode(const Time& msg, std::vector<std::uint8_t>* out);
void Encode(const Duration& msg, std::vector<std::uint8_t>* out);
void Encode(const Header& msg, std::vector<std::uint8_t>* out);
void Encode(const JointState& msg, std::vector<std::uint8_t>* out);
void Encode(const Point& msg, std::vector<std::uint8_t>* out);
void Encode(const PointStamped& msg, std::vector<std::uint8_t>* out);
void Encode(const Image& msg, std::vector<std::uint8_t>* out);
void Encode(const String& msg, std::vector<std::uint8_t>* out);
void Encode(const JointTrajectoryPoint& msg, std::vector<std::uint8_t>* out);
void Encode(const JointTrajectory& msg, std::vector<std::uint8_t>* out);
void Encode(const MultiArrayDimension& msg, std::vector<std::uint8_t>* out);
void Encode(const MultiArrayLayout& msg, std::vector<std::uint8_t>* out);
void Encode(const Float64MultiArray& msg, std::vector<std::uint8_t>* out);

/// Encodes `msg` into a new buffer.
template <class T>
std::vector<std::uint8_t> Encode(const T& msg) {
  std::vector<std::uint8_t> out;
  Encode(msg, &out);
  return out;
}

/// Decodes a payload (encapsulation header included) as a T, one of the messages of
/// ros2/messages.h. Throws CdrError, naming the field's offset, on a header other than CDR_LE,
/// a payload shorter than its contents, a string without its NUL, or a count larger than the
/// bytes left could hold; it never reads outside `bytes`. Bytes after the message (a sender's
/// padding) are ignored.
template <class T>
T Decode(std::span<const std::uint8_t> bytes);

}  // namespace cubreach::ros2
