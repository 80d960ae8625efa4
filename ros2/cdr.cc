#include "ros2/cdr.h"

#include <bit>
#include <cstring>
#include <limits>
#include <string_view>

#include <fmt/format.h>

namespace cubreach::ros2 {

static_assert(std::endian::native == std::endian::little,
              "CDR_LE is written by copying values; a big-endian host would need swaps");

namespace {

constexpr std::size_t kHeaderSize = 4;

/// Appends to a buffer that starts with the encapsulation header; offsets for alignment
/// count from after it.
class CdrWriter {
 public:
  explicit CdrWriter(std::vector<std::uint8_t>* out) : out_(out) {
    out_->clear();
    out_->insert(out_->end(), {0x00, 0x01, 0x00, 0x00});
  }

  void Align(std::size_t size) {
    const std::size_t misalignment = (out_->size() - kHeaderSize) % size;
    if (misalignment != 0) out_->resize(out_->size() + size - misalignment, 0);
  }
  template <class V>
  void Primitive(V value) {
    Align(sizeof(V));
    const std::size_t at = out_->size();
    out_->resize(at + sizeof(V));
    std::memcpy(out_->data() + at, &value, sizeof(V));
  }
  void Count(std::size_t n) {
    if (n > std::numeric_limits<std::uint32_t>::max()) {
      throw std::length_error(fmt::format("CDR: a sequence of {} elements exceeds uint32", n));
    }
    Primitive(static_cast<std::uint32_t>(n));
  }
  void String(std::string_view s) {
    Count(s.size() + 1);
    out_->insert(out_->end(), s.begin(), s.end());
    out_->push_back(0);
  }
  /// Ends the payload as Cyclone DDS does on the wire: zeros up to a multiple of 4 bytes,
  /// their count in the low two bits of the encapsulation options (XTypes 1.3, 7.4.3.5), so
  /// that a recording holds exactly the bytes a DDS reader receives.
  void PadToFour() {
    const std::size_t padding = (4 - (out_->size() - kHeaderSize) % 4) % 4;
    out_->resize(out_->size() + padding, 0);
    (*out_)[3] = static_cast<std::uint8_t>(padding);
  }
  template <class V>
  void PrimitiveSequence(const std::vector<V>& values) {
    Count(values.size());
    if (values.empty()) return;
    Align(sizeof(V));
    const std::size_t at = out_->size();
    out_->resize(at + values.size() * sizeof(V));
    std::memcpy(out_->data() + at, values.data(), values.size() * sizeof(V));
  }

 private:
  std::vector<std::uint8_t>* out_;
};

/// Reads a payload, checking every length against the bytes left before it reads.
class CdrReader {
 public:
  explicit CdrReader(std::span<const std::uint8_t> bytes) : bytes_(bytes) {
    if (bytes_.size() < kHeaderSize) {
      Fail(0, fmt::format("{} bytes, shorter than the 4-byte encapsulation header", bytes_.size()));
    }
    if (bytes_[0] != 0x00 || bytes_[1] != 0x01) {
      Fail(0,
           fmt::format("encapsulation {:02x} {:02x} is not CDR_LE (00 01)", bytes_[0], bytes_[1]));
    }
    pos_ = kHeaderSize;
  }

  [[noreturn]] void Fail(std::size_t offset, const std::string& what) const {
    throw CdrError(
        fmt::format("CDR payload of {} bytes, offset {}: {}", bytes_.size(), offset, what));
  }
  std::size_t left() const { return bytes_.size() - pos_; }

  void Align(std::size_t size) {
    const std::size_t misalignment = (pos_ - kHeaderSize) % size;
    if (misalignment == 0) return;
    const std::size_t padding = size - misalignment;
    if (padding > left()) Fail(pos_, "truncated inside alignment padding");
    pos_ += padding;
  }
  template <class V>
  V Primitive(const char* field) {
    Align(sizeof(V));
    if (sizeof(V) > left()) {
      Fail(pos_, fmt::format("truncated: {} needs {} bytes, {} left", field, sizeof(V), left()));
    }
    V value;
    std::memcpy(&value, bytes_.data() + pos_, sizeof(V));
    pos_ += sizeof(V);
    return value;
  }
  /// A sequence's count; each element takes at least `min_element_size` bytes, so a count the
  /// bytes left cannot hold is refused before anything is allocated for it.
  std::size_t Count(const char* field, std::size_t min_element_size) {
    Align(4);
    const std::size_t at = pos_;
    const std::uint32_t n = Primitive<std::uint32_t>(field);
    if (n > left() / min_element_size) {
      Fail(at, fmt::format("{} has {} elements, more than the {} bytes left can hold", field, n,
                           left()));
    }
    return n;
  }
  std::string String(const char* field) {
    Align(4);
    const std::size_t at = pos_;
    const std::uint32_t length = Primitive<std::uint32_t>(field);
    if (length == 0)
      Fail(at, fmt::format("{}: string length 0 (a string has at least its NUL)", field));
    if (length > left()) {
      Fail(at, fmt::format("{}: string of {} bytes, {} left", field, length, left()));
    }
    const char* begin = reinterpret_cast<const char*>(bytes_.data() + pos_);
    if (begin[length - 1] != '\0') Fail(at, fmt::format("{}: string without its NUL", field));
    pos_ += length;
    return std::string(begin, length - 1);
  }
  template <class V>
  void PrimitiveSequence(const char* field, std::vector<V>* values) {
    const std::size_t n = Count(field, sizeof(V));
    values->clear();
    if (n == 0) return;
    Align(sizeof(V));
    if (n > left() / sizeof(V)) {
      Fail(pos_, fmt::format("{}: {} elements of {} bytes, {} left", field, n, sizeof(V), left()));
    }
    values->resize(n);
    std::memcpy(values->data(), bytes_.data() + pos_, n * sizeof(V));
    pos_ += n * sizeof(V);
  }

 private:
  std::span<const std::uint8_t> bytes_;
  std::size_t pos_{0};
};

// The fewest bytes an element of a sequence of structs takes (for Count's check).
constexpr std::size_t kMinStringSize = 5;                   // length and NUL
constexpr std::size_t kMinTrajectoryPointSize = 4 * 4 + 8;  // four counts and a Duration
constexpr std::size_t kMinDimensionSize = kMinStringSize + 8;

// One Write and one Read per message, fields in the order of the .msg file.

void Write(CdrWriter& w, const Time& m) {
  w.Primitive(m.sec);
  w.Primitive(m.nanosec);
}
void Read(CdrReader& r, Time* m) {
  m->sec = r.Primitive<std::int32_t>("stamp.sec");
  m->nanosec = r.Primitive<std::uint32_t>("stamp.nanosec");
}

void Write(CdrWriter& w, const Duration& m) {
  w.Primitive(m.sec);
  w.Primitive(m.nanosec);
}
void Read(CdrReader& r, Duration* m) {
  m->sec = r.Primitive<std::int32_t>("duration.sec");
  m->nanosec = r.Primitive<std::uint32_t>("duration.nanosec");
}

void Write(CdrWriter& w, const Header& m) {
  Write(w, m.stamp);
  w.String(m.frame_id);
}
void Read(CdrReader& r, Header* m) {
  Read(r, &m->stamp);
  m->frame_id = r.String("header.frame_id");
}

void WriteStrings(CdrWriter& w, const std::vector<std::string>& v) {
  w.Count(v.size());
  for (const std::string& s : v) w.String(s);
}
void ReadStrings(CdrReader& r, const char* field, std::vector<std::string>* v) {
  const std::size_t n = r.Count(field, kMinStringSize);
  v->clear();
  v->reserve(n);
  for (std::size_t i = 0; i < n; ++i) v->push_back(r.String(field));
}

void Write(CdrWriter& w, const JointState& m) {
  Write(w, m.header);
  WriteStrings(w, m.name);
  w.PrimitiveSequence(m.position);
  w.PrimitiveSequence(m.velocity);
  w.PrimitiveSequence(m.effort);
}
void Read(CdrReader& r, JointState* m) {
  Read(r, &m->header);
  ReadStrings(r, "name", &m->name);
  r.PrimitiveSequence("position", &m->position);
  r.PrimitiveSequence("velocity", &m->velocity);
  r.PrimitiveSequence("effort", &m->effort);
}

void Write(CdrWriter& w, const Point& m) {
  w.Primitive(m.x);
  w.Primitive(m.y);
  w.Primitive(m.z);
}
void Read(CdrReader& r, Point* m) {
  m->x = r.Primitive<double>("point.x");
  m->y = r.Primitive<double>("point.y");
  m->z = r.Primitive<double>("point.z");
}

void Write(CdrWriter& w, const PointStamped& m) {
  Write(w, m.header);
  Write(w, m.point);
}
void Read(CdrReader& r, PointStamped* m) {
  Read(r, &m->header);
  Read(r, &m->point);
}

void Write(CdrWriter& w, const Image& m) {
  Write(w, m.header);
  w.Primitive(m.height);
  w.Primitive(m.width);
  w.String(m.encoding);
  w.Primitive(m.is_bigendian);
  w.Primitive(m.step);
  w.PrimitiveSequence(m.data);
}
void Read(CdrReader& r, Image* m) {
  Read(r, &m->header);
  m->height = r.Primitive<std::uint32_t>("height");
  m->width = r.Primitive<std::uint32_t>("width");
  m->encoding = r.String("encoding");
  m->is_bigendian = r.Primitive<std::uint8_t>("is_bigendian");
  m->step = r.Primitive<std::uint32_t>("step");
  r.PrimitiveSequence("data", &m->data);
}

void Write(CdrWriter& w, const String& m) {
  w.String(m.data);
}
void Read(CdrReader& r, String* m) {
  m->data = r.String("data");
}

void Write(CdrWriter& w, const JointTrajectoryPoint& m) {
  w.PrimitiveSequence(m.positions);
  w.PrimitiveSequence(m.velocities);
  w.PrimitiveSequence(m.accelerations);
  w.PrimitiveSequence(m.effort);
  Write(w, m.time_from_start);
}
void Read(CdrReader& r, JointTrajectoryPoint* m) {
  r.PrimitiveSequence("positions", &m->positions);
  r.PrimitiveSequence("velocities", &m->velocities);
  r.PrimitiveSequence("accelerations", &m->accelerations);
  r.PrimitiveSequence("effort", &m->effort);
  Read(r, &m->time_from_start);
}

void Write(CdrWriter& w, const JointTrajectory& m) {
  Write(w, m.header);
  WriteStrings(w, m.joint_names);
  w.Count(m.points.size());
  for (const JointTrajectoryPoint& p : m.points) Write(w, p);
}
void Read(CdrReader& r, JointTrajectory* m) {
  Read(r, &m->header);
  ReadStrings(r, "joint_names", &m->joint_names);
  const std::size_t n = r.Count("points", kMinTrajectoryPointSize);
  m->points.resize(n);
  for (JointTrajectoryPoint& p : m->points) Read(r, &p);
}

void Write(CdrWriter& w, const MultiArrayDimension& m) {
  w.String(m.label);
  w.Primitive(m.size);
  w.Primitive(m.stride);
}
void Read(CdrReader& r, MultiArrayDimension* m) {
  m->label = r.String("dim.label");
  m->size = r.Primitive<std::uint32_t>("dim.size");
  m->stride = r.Primitive<std::uint32_t>("dim.stride");
}

void Write(CdrWriter& w, const MultiArrayLayout& m) {
  w.Count(m.dim.size());
  for (const MultiArrayDimension& d : m.dim) Write(w, d);
  w.Primitive(m.data_offset);
}
void Read(CdrReader& r, MultiArrayLayout* m) {
  const std::size_t n = r.Count("layout.dim", kMinDimensionSize);
  m->dim.resize(n);
  for (MultiArrayDimension& d : m->dim) Read(r, &d);
  m->data_offset = r.Primitive<std::uint32_t>("layout.data_offset");
}

void Write(CdrWriter& w, const Float64MultiArray& m) {
  Write(w, m.layout);
  w.PrimitiveSequence(m.data);
}
void Read(CdrReader& r, Float64MultiArray* m) {
  Read(r, &m->layout);
  r.PrimitiveSequence("data", &m->data);
}

template <class T>
void EncodeInto(const T& msg, std::vector<std::uint8_t>* out) {
  CdrWriter w(out);
  Write(w, msg);
  w.PadToFour();
}

}  // namespace

void Encode(const Time& msg, std::vector<std::uint8_t>* out) {
  EncodeInto(msg, out);
}
void Encode(const Duration& msg, std::vector<std::uint8_t>* out) {
  EncodeInto(msg, out);
}
void Encode(const Header& msg, std::vector<std::uint8_t>* out) {
  EncodeInto(msg, out);
}
void Encode(const JointState& msg, std::vector<std::uint8_t>* out) {
  EncodeInto(msg, out);
}
void Encode(const Point& msg, std::vector<std::uint8_t>* out) {
  EncodeInto(msg, out);
}
void Encode(const PointStamped& msg, std::vector<std::uint8_t>* out) {
  EncodeInto(msg, out);
}
void Encode(const Image& msg, std::vector<std::uint8_t>* out) {
  EncodeInto(msg, out);
}
void Encode(const String& msg, std::vector<std::uint8_t>* out) {
  EncodeInto(msg, out);
}
void Encode(const JointTrajectoryPoint& msg, std::vector<std::uint8_t>* out) {
  EncodeInto(msg, out);
}
void Encode(const JointTrajectory& msg, std::vector<std::uint8_t>* out) {
  EncodeInto(msg, out);
}
void Encode(const MultiArrayDimension& msg, std::vector<std::uint8_t>* out) {
  EncodeInto(msg, out);
}
void Encode(const MultiArrayLayout& msg, std::vector<std::uint8_t>* out) {
  EncodeInto(msg, out);
}
void Encode(const Float64MultiArray& msg, std::vector<std::uint8_t>* out) {
  EncodeInto(msg, out);
}

template <class T>
T Decode(std::span<const std::uint8_t> bytes) {
  CdrReader r(bytes);
  T msg;
  Read(r, &msg);
  return msg;
}

template Time Decode<Time>(std::span<const std::uint8_t>);
template Duration Decode<Duration>(std::span<const std::uint8_t>);
template Header Decode<Header>(std::span<const std::uint8_t>);
template JointState Decode<JointState>(std::span<const std::uint8_t>);
template Point Decode<Point>(std::span<const std::uint8_t>);
template PointStamped Decode<PointStamped>(std::span<const std::uint8_t>);
template Image Decode<Image>(std::span<const std::uint8_t>);
template String Decode<String>(std::span<const std::uint8_t>);
template JointTrajectoryPoint Decode<JointTrajectoryPoint>(std::span<const std::uint8_t>);
template JointTrajectory Decode<JointTrajectory>(std::span<const std::uint8_t>);
template MultiArrayDimension Decode<MultiArrayDimension>(std::span<const std::uint8_t>);
template MultiArrayLayout Decode<MultiArrayLayout>(std::span<const std::uint8_t>);
template Float64MultiArray Decode<Float64MultiArray>(std::span<const std::uint8_t>);

}  // namespace cubreach::ros2
