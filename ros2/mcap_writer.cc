#include "ros2/mcap_writer.h"

#include <fcntl.h>
#include <unistd.h>
#include <zlib.h>

#include <cerrno>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <system_error>

#include <fmt/format.h>

#include "core/atomic_file.h"
#include "ros2/mcap_format.h"
#include "rt/recorder.h"

namespace cubreach::ros2 {

namespace fs = std::filesystem;

namespace {

[[noreturn]] void ThrowErrno(const std::string& what, const fs::path& path) {
  throw std::system_error(errno, std::generic_category(), what + " '" + path.string() + "'");
}

std::uint32_t Crc32(std::uint32_t crc, std::span<const std::uint8_t> bytes) {
  return static_cast<std::uint32_t>(::crc32_z(crc, bytes.data(), bytes.size()));
}

/// Little-endian appends to a buffer, and records whose length is patched when they end.
class Bytes {
 public:
  explicit Bytes(std::vector<std::uint8_t>* out) : out_(out) {}

  template <class V>
  void Put(V value) {
    const std::size_t at = out_->size();
    out_->resize(at + sizeof(V));
    std::memcpy(out_->data() + at, &value, sizeof(V));
  }
  void U8(std::uint8_t v) { out_->push_back(v); }
  void U16(std::uint16_t v) { Put(v); }
  void U32(std::uint32_t v) { Put(v); }
  void U64(std::uint64_t v) { Put(v); }
  void Raw(std::span<const std::uint8_t> b) { out_->insert(out_->end(), b.begin(), b.end()); }
  void Str(std::string_view s) {
    U32(Length32(s.size()));
    out_->insert(out_->end(), s.begin(), s.end());
  }
  void Data32(std::span<const std::uint8_t> b) {
    U32(Length32(b.size()));
    Raw(b);
  }
  /// Starts a record; returns where its length goes (for EndRecord).
  std::size_t BeginRecord(std::uint8_t opcode) {
    U8(opcode);
    const std::size_t at = out_->size();
    U64(0);
    return at;
  }
  void EndRecord(std::size_t length_at) {
    const std::uint64_t length = out_->size() - length_at - 8;
    std::memcpy(out_->data() + length_at, &length, 8);
  }
  /// A map's or an array's uint32 byte length, patched by EndLength32.
  std::size_t BeginLength32() {
    const std::size_t at = out_->size();
    U32(0);
    return at;
  }
  void EndLength32(std::size_t at) {
    const std::uint32_t length = Length32(out_->size() - at - 4);
    std::memcpy(out_->data() + at, &length, 4);
  }

 private:
  static std::uint32_t Length32(std::size_t n) {
    if (n > std::numeric_limits<std::uint32_t>::max()) {
      throw std::length_error(fmt::format("MCAP: a field of {} bytes exceeds uint32", n));
    }
    return static_cast<std::uint32_t>(n);
  }
  std::vector<std::uint8_t>* out_;
};

std::uint64_t Timestamp(std::int64_t ns, const char* what) {
  if (ns < 0) throw std::invalid_argument(fmt::format("MCAP: negative {} {} ns", what, ns));
  return static_cast<std::uint64_t>(ns);
}

}  // namespace

std::string OfferedQosYaml(bool reliable, int depth) {
  // RMW_DURATION_INFINITE as rosbag2 writes a duration.
  constexpr const char* kInfinite = "    sec: 9223372036\n    nsec: 854775807\n";
  return fmt::format(
      "- history: keep_last\n  depth: {}\n  reliability: {}\n  durability: volatile\n"
      "  deadline:\n{}  lifespan:\n{}  liveliness: automatic\n"
      "  liveliness_lease_duration:\n{}  avoid_ros_namespace_conventions: false\n",
      depth, reliable ? "reliable" : "best_effort", kInfinite, kInfinite, kInfinite);
}

McapWriter::McapWriter(fs::path path, McapWriterOptions options)
    : path_(std::move(path)), partial_(rt::PartialPath(path_)), options_(std::move(options)) {
  fd_ = ::open(partial_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd_ < 0) ThrowErrno("cannot create", partial_);
  scratch_.clear();
  Bytes b(&scratch_);
  b.Raw(mcap::kMagic);
  const std::size_t header = b.BeginRecord(mcap::kHeader);
  b.Str("ros2");
  b.Str(options_.library);
  b.EndRecord(header);
  try {
    data_crc_ = Crc32(0, scratch_);
    WriteOut(scratch_);
  } catch (...) {
    ::close(fd_);
    fd_ = -1;
    ::unlink(partial_.c_str());
    throw;
  }
}

McapWriter::~McapWriter() {
  if (fd_ >= 0) ::close(fd_);
}

void McapWriter::ThrowIfFinished() const {
  if (finished_) throw std::logic_error("McapWriter: '" + path_.string() + "' is finished");
}

void McapWriter::WriteOut(std::span<const std::uint8_t> bytes) {
  while (!bytes.empty()) {
    const ssize_t n = ::write(fd_, bytes.data(), bytes.size());
    if (n < 0) {
      if (errno == EINTR) continue;
      ThrowErrno("cannot write", partial_);
    }
    bytes = bytes.subspan(static_cast<std::size_t>(n));
    offset_ += static_cast<std::uint64_t>(n);
  }
}

std::uint16_t McapWriter::AddSchema(const MessageType& type) {
  ThrowIfFinished();
  for (std::size_t i = 0; i < schemas_.size(); ++i) {
    if (schemas_[i].ros_name == type.ros_name) return static_cast<std::uint16_t>(i + 1);
  }
  if (schemas_.size() >= std::numeric_limits<std::uint16_t>::max()) {
    throw std::length_error("McapWriter: too many schemas");
  }
  schemas_.push_back(type);
  const auto id = static_cast<std::uint16_t>(schemas_.size());
  // The record goes into the open chunk (a streaming reader meets it before any message of
  // its channels) and, at Finish, into the summary.
  const std::size_t from = schema_records_.size();
  Bytes b(&schema_records_);
  const std::size_t record = b.BeginRecord(mcap::kSchema);
  b.U16(id);
  b.Str(type.ros_name);
  b.Str("ros2msg");
  b.Data32({reinterpret_cast<const std::uint8_t*>(type.definition.data()), type.definition.size()});
  b.EndRecord(record);
  chunk_.insert(chunk_.end(), schema_records_.begin() + static_cast<std::ptrdiff_t>(from),
                schema_records_.end());
  return id;
}

std::uint16_t McapWriter::AddChannel(std::string topic, std::uint16_t schema_id,
                                     std::map<std::string, std::string> metadata) {
  ThrowIfFinished();
  if (schema_id == 0 || schema_id > schemas_.size()) {
    throw std::invalid_argument(
        fmt::format("McapWriter: no schema {} for channel '{}'", schema_id, topic));
  }
  if (channels_.size() >= std::numeric_limits<std::uint16_t>::max()) {
    throw std::length_error("McapWriter: too many channels");
  }
  const auto id = static_cast<std::uint16_t>(channels_.size() + 1);
  channels_.push_back(Channel{id, schema_id, std::move(topic), std::move(metadata)});
  const Channel& c = channels_.back();
  const std::size_t from = channel_records_.size();
  Bytes b(&channel_records_);
  const std::size_t record = b.BeginRecord(mcap::kChannel);
  b.U16(c.id);
  b.U16(c.schema_id);
  b.Str(c.topic);
  b.Str("cdr");
  const std::size_t map = b.BeginLength32();
  for (const auto& [key, value] : c.metadata) {
    b.Str(key);
    b.Str(value);
  }
  b.EndLength32(map);
  b.EndRecord(record);
  chunk_.insert(chunk_.end(), channel_records_.begin() + static_cast<std::ptrdiff_t>(from),
                channel_records_.end());
  return id;
}

void McapWriter::Write(std::uint16_t channel_id, std::uint32_t sequence, std::int64_t log_time_ns,
                       std::int64_t publish_time_ns, std::span<const std::uint8_t> data) {
  ThrowIfFinished();
  if (channel_id == 0 || channel_id > channels_.size()) {
    throw std::invalid_argument(fmt::format("McapWriter: no channel {}", channel_id));
  }
  const std::uint64_t log_time = Timestamp(log_time_ns, "log time");
  const std::uint64_t publish_time = Timestamp(publish_time_ns, "publish time");
  if (chunk_has_messages_ && log_time < chunk_end_time_) CloseChunk();

  const std::uint64_t at = chunk_.size();
  Bytes b(&chunk_);
  const std::size_t record = b.BeginRecord(mcap::kMessage);
  b.U16(channel_id);
  b.U32(sequence);
  b.U64(log_time);
  b.U64(publish_time);
  b.Raw(data);
  b.EndRecord(record);
  chunk_index_[channel_id].emplace_back(log_time, at);

  if (!chunk_has_messages_) chunk_start_time_ = log_time;
  chunk_end_time_ = log_time;
  chunk_has_messages_ = true;
  if (message_count_ == 0 || log_time < message_start_time_) message_start_time_ = log_time;
  if (message_count_ == 0 || log_time > message_end_time_) message_end_time_ = log_time;
  ++message_count_;
  ++channel_message_counts_[channel_id];

  if (chunk_.size() >= options_.chunk_size) CloseChunk();
}

void McapWriter::CloseChunk() {
  if (chunk_.empty()) return;
  ChunkIndex index;
  index.message_start_time = chunk_has_messages_ ? chunk_start_time_ : 0;
  index.message_end_time = chunk_has_messages_ ? chunk_end_time_ : 0;
  index.chunk_start_offset = offset_;
  index.uncompressed_size = chunk_.size();

  scratch_.clear();
  Bytes b(&scratch_);
  b.U8(mcap::kChunk);
  // The content: three uint64, the CRC, compression "" (its length) and the records' length.
  b.U64(8 + 8 + 8 + 4 + 4 + 8 + chunk_.size());
  b.U64(index.message_start_time);
  b.U64(index.message_end_time);
  b.U64(chunk_.size());
  b.U32(Crc32(0, chunk_));
  b.Str("");
  b.U64(chunk_.size());
  data_crc_ = Crc32(data_crc_, scratch_);
  WriteOut(scratch_);
  data_crc_ = Crc32(data_crc_, chunk_);
  WriteOut(chunk_);
  index.chunk_length = offset_ - index.chunk_start_offset;

  // One MessageIndex per channel of the chunk: its messages' log times and offsets in the
  // chunk's records.
  scratch_.clear();
  for (const auto& [channel, entries] : chunk_index_) {
    index.message_index_offsets[channel] = offset_ + scratch_.size();
    const std::size_t record = b.BeginRecord(mcap::kMessageIndex);
    b.U16(channel);
    const std::size_t array = b.BeginLength32();
    for (const auto& [time, offset] : entries) {
      b.U64(time);
      b.U64(offset);
    }
    b.EndLength32(array);
    b.EndRecord(record);
  }
  index.message_index_length = scratch_.size();
  data_crc_ = Crc32(data_crc_, scratch_);
  WriteOut(scratch_);

  chunk_indexes_.push_back(std::move(index));
  chunk_.clear();
  chunk_index_.clear();
  chunk_has_messages_ = false;
}

void McapWriter::Finish() {
  ThrowIfFinished();
  CloseChunk();
  finished_ = true;

  scratch_.clear();
  Bytes b(&scratch_);
  std::size_t record = b.BeginRecord(mcap::kDataEnd);
  b.U32(data_crc_);
  b.EndRecord(record);
  WriteOut(scratch_);

  // The summary, group by group, then where each group starts, then the Footer.
  const std::uint64_t summary_start = offset_;
  std::vector<std::uint8_t> summary;
  Bytes s(&summary);
  struct Group {
    std::uint8_t opcode;
    std::uint64_t start;
    std::uint64_t length;
  };
  std::vector<Group> groups;
  const auto group = [&](std::uint8_t opcode, std::size_t from) {
    if (summary.size() > from)
      groups.push_back({opcode, summary_start + from, summary.size() - from});
  };
  std::size_t from = summary.size();
  s.Raw(schema_records_);
  group(mcap::kSchema, from);
  from = summary.size();
  s.Raw(channel_records_);
  group(mcap::kChannel, from);
  from = summary.size();
  record = s.BeginRecord(mcap::kStatistics);
  s.U64(message_count_);
  s.U16(static_cast<std::uint16_t>(schemas_.size()));
  s.U32(static_cast<std::uint32_t>(channels_.size()));
  s.U32(0);  // attachments
  s.U32(0);  // metadata
  s.U32(static_cast<std::uint32_t>(chunk_indexes_.size()));
  s.U64(message_start_time_);
  s.U64(message_end_time_);
  std::size_t map = s.BeginLength32();
  for (const auto& [channel, count] : channel_message_counts_) {
    s.U16(channel);
    s.U64(count);
  }
  s.EndLength32(map);
  s.EndRecord(record);
  group(mcap::kStatistics, from);
  from = summary.size();
  for (const ChunkIndex& c : chunk_indexes_) {
    record = s.BeginRecord(mcap::kChunkIndex);
    s.U64(c.message_start_time);
    s.U64(c.message_end_time);
    s.U64(c.chunk_start_offset);
    s.U64(c.chunk_length);
    map = s.BeginLength32();
    for (const auto& [channel, offset] : c.message_index_offsets) {
      s.U16(channel);
      s.U64(offset);
    }
    s.EndLength32(map);
    s.U64(c.message_index_length);
    s.Str("");
    s.U64(c.uncompressed_size);  // compressed_size: stored as is
    s.U64(c.uncompressed_size);
    s.EndRecord(record);
  }
  group(mcap::kChunkIndex, from);

  const std::uint64_t summary_offset_start = summary_start + summary.size();
  for (const Group& g : groups) {
    record = s.BeginRecord(mcap::kSummaryOffset);
    s.U8(g.opcode);
    s.U64(g.start);
    s.U64(g.length);
    s.EndRecord(record);
  }
  s.U8(mcap::kFooter);
  s.U64(mcap::kFooterContentSize);
  s.U64(summary_start);
  s.U64(summary_offset_start);
  // The summary CRC covers everything from the summary's start to here.
  s.U32(Crc32(0, summary));
  s.Raw(mcap::kMagic);
  WriteOut(summary);

  if (::fsync(fd_) != 0) ThrowErrno("cannot flush", partial_);
  const int fd = fd_;
  fd_ = -1;
  if (::close(fd) != 0) ThrowErrno("cannot close", partial_);
  if (::rename(partial_.c_str(), path_.c_str()) != 0) ThrowErrno("cannot rename to", path_);
  files::SyncFolder(path_.parent_path());
}

}  // namespace cubreach::ros2
