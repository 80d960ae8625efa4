#include "ros2/mcap_reader.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <string_view>
#include <system_error>

#include <fmt/format.h>

#include "ros2/mcap_format.h"

namespace cubreach::ros2 {

namespace fs = std::filesystem;

namespace {

std::uint32_t Crc32(std::uint32_t crc, std::span<const std::uint8_t> bytes) {
  return static_cast<std::uint32_t>(::crc32_z(crc, bytes.data(), bytes.size()));
}

/// Bounds-checked little-endian reads of a record's content; `base` is the content's offset in
/// the file, for the errors.
class Cursor {
 public:
  using FailFn = std::function<void(std::uint64_t, const std::string&)>;
  Cursor(std::span<const std::uint8_t> bytes, std::uint64_t base, const FailFn& fail)
      : bytes_(bytes), base_(base), fail_(fail) {}

  std::uint64_t offset() const { return base_ + pos_; }
  std::size_t left() const { return bytes_.size() - pos_; }
  bool done() const { return pos_ == bytes_.size(); }

  std::span<const std::uint8_t> Take(std::uint64_t n, const char* what) {
    if (n > left()) {
      Fail(fmt::format("{}: {} bytes, {} left in the record", what, n, left()));
    }
    const auto s = bytes_.subspan(pos_, static_cast<std::size_t>(n));
    pos_ += static_cast<std::size_t>(n);
    return s;
  }
  template <class V>
  V Get(const char* what) {
    V v;
    std::memcpy(&v, Take(sizeof(V), what).data(), sizeof(V));
    return v;
  }
  std::uint8_t U8(const char* what) { return Get<std::uint8_t>(what); }
  std::uint16_t U16(const char* what) { return Get<std::uint16_t>(what); }
  std::uint32_t U32(const char* what) { return Get<std::uint32_t>(what); }
  std::uint64_t U64(const char* what) { return Get<std::uint64_t>(what); }
  std::string Str(const char* what) {
    const auto s = Take(U32(what), what);
    return std::string(reinterpret_cast<const char*>(s.data()), s.size());
  }
  /// A uint32-length-prefixed map or array, as a cursor of its own.
  Cursor Sub32(const char* what) {
    const std::uint64_t at = offset() + 4;
    return Cursor(Take(U32(what), what), at, fail_);
  }
  [[noreturn]] void Fail(const std::string& what) const {
    fail_(offset(), what);
    throw std::logic_error("unreachable");
  }

 private:
  std::span<const std::uint8_t> bytes_;
  std::uint64_t base_;
  std::size_t pos_{0};
  const FailFn& fail_;
};

}  // namespace

McapReader::McapReader(fs::path path) : path_(std::move(path)) {
  fd_ = ::open(path_.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd_ < 0) {
    throw std::system_error(errno, std::generic_category(), "cannot open '" + path_.string() + "'");
  }
  struct stat st {};
  if (::fstat(fd_, &st) != 0) {
    const int saved = errno;
    ::close(fd_);
    throw std::system_error(saved, std::generic_category(), "cannot stat '" + path_.string() + "'");
  }
  size_ = static_cast<std::uint64_t>(st.st_size);
  try {
    const Cursor::FailFn fail = [this](std::uint64_t at, const std::string& what) {
      Fail(at, what);
    };
    const std::uint64_t footer_size = mcap::kRecordPrefixSize + mcap::kFooterContentSize;
    const std::uint64_t minimum = 2 * mcap::kMagic.size() + mcap::kRecordPrefixSize + footer_size;
    if (size_ < minimum) Fail(0, fmt::format("{} bytes, too short for an MCAP file", size_));
    std::vector<std::uint8_t> bytes;
    ReadAt(0, mcap::kMagic.size(), &bytes);
    if (!std::equal(bytes.begin(), bytes.end(), mcap::kMagic.begin())) {
      Fail(0, "no MCAP magic at the start");
    }
    ReadAt(size_ - mcap::kMagic.size(), mcap::kMagic.size(), &bytes);
    if (!std::equal(bytes.begin(), bytes.end(), mcap::kMagic.begin())) {
      Fail(size_ - mcap::kMagic.size(), "no MCAP magic at the end (an unfinished file?)");
    }

    // The Header, first record of the file.
    ReadAt(mcap::kMagic.size(), mcap::kRecordPrefixSize, &bytes);
    {
      Cursor prefix(bytes, mcap::kMagic.size(), fail);
      if (prefix.U8("opcode") != mcap::kHeader) Fail(mcap::kMagic.size(), "no Header record first");
      const std::uint64_t length = prefix.U64("Header length");
      if (length > size_ - minimum) Fail(mcap::kMagic.size() + 1, "Header longer than the file");
      const std::uint64_t content = mcap::kMagic.size() + mcap::kRecordPrefixSize;
      ReadAt(content, static_cast<std::size_t>(length), &bytes);
      Cursor header(bytes, content, fail);
      profile_ = header.Str("profile");
      library_ = header.Str("library");
    }

    // The Footer, then the summary it points to.
    const std::uint64_t footer = size_ - mcap::kMagic.size() - footer_size;
    std::vector<std::uint8_t> footer_bytes;
    ReadAt(footer, static_cast<std::size_t>(footer_size), &footer_bytes);
    Cursor f(footer_bytes, footer, fail);
    if (f.U8("opcode") != mcap::kFooter) Fail(footer, "no Footer record before the end magic");
    if (f.U64("Footer length") != mcap::kFooterContentSize) Fail(footer + 1, "bad Footer length");
    summary_start_ = f.U64("summary_start");
    const std::uint64_t summary_offset_start = f.U64("summary_offset_start");
    const std::uint32_t summary_crc = f.U32("summary_crc");
    if (summary_start_ == 0) Fail(footer, "no summary (summary_start 0)");
    if (summary_start_ < mcap::kMagic.size() || summary_start_ > footer ||
        (summary_offset_start != 0 &&
         (summary_offset_start < summary_start_ || summary_offset_start > footer))) {
      Fail(footer + 1 + 8,
           fmt::format("summary_start {} / summary_offset_start {} outside the file",
                       summary_start_, summary_offset_start));
    }
    ReadAt(summary_start_, static_cast<std::size_t>(footer - summary_start_), &bytes);
    if (summary_crc != 0) {
      std::uint32_t crc = Crc32(0, bytes);
      crc = Crc32(crc, std::span(footer_bytes).first(footer_size - 4));
      if (crc != summary_crc) {
        Fail(footer + footer_size - 4,
             fmt::format("summary CRC {:08x}, the Footer says {:08x}", crc, summary_crc));
      }
    }
    const std::uint64_t summary_end =
        (summary_offset_start != 0 ? summary_offset_start : footer) - summary_start_;
    const std::span<const std::uint8_t> summary =
        std::span<const std::uint8_t>(bytes).first(static_cast<std::size_t>(summary_end));
    Cursor s(summary, summary_start_, fail);
    while (!s.done()) {
      const std::uint64_t at = s.offset();
      const std::uint8_t opcode = s.U8("opcode");
      Cursor r(s.Take(s.U64("record length"), "record"), at + mcap::kRecordPrefixSize, fail);
      if (opcode == mcap::kSchema) {
        McapSchema schema;
        schema.id = r.U16("schema id");
        schema.name = r.Str("schema name");
        schema.encoding = r.Str("schema encoding");
        schema.data = r.Str("schema data");
        if (schema.id == 0) Fail(at, "Schema with id 0");
        schemas_[schema.id] = std::move(schema);
      } else if (opcode == mcap::kChannel) {
        McapChannel channel;
        channel.id = r.U16("channel id");
        channel.schema_id = r.U16("channel schema id");
        channel.topic = r.Str("channel topic");
        channel.message_encoding = r.Str("channel message encoding");
        Cursor map = r.Sub32("channel metadata");
        while (!map.done()) {
          std::string key = map.Str("metadata key");
          channel.metadata[std::move(key)] = map.Str("metadata value");
        }
        channels_[channel.id] = std::move(channel);
      } else if (opcode == mcap::kStatistics) {
        statistics_.message_count = r.U64("message_count");
        statistics_.schema_count = r.U16("schema_count");
        statistics_.channel_count = r.U32("channel_count");
        statistics_.attachment_count = r.U32("attachment_count");
        statistics_.metadata_count = r.U32("metadata_count");
        statistics_.chunk_count = r.U32("chunk_count");
        statistics_.message_start_time = r.U64("message_start_time");
        statistics_.message_end_time = r.U64("message_end_time");
        Cursor map = r.Sub32("channel_message_counts");
        while (!map.done()) {
          const std::uint16_t channel = map.U16("channel id");
          statistics_.channel_message_counts[channel] = map.U64("message count");
        }
      } else if (opcode == mcap::kChunkIndex) {
        ++chunk_index_count_;
      }
    }
    for (const auto& [id, channel] : channels_) {
      if (channel.schema_id != 0 && !schemas_.contains(channel.schema_id)) {
        Fail(summary_start_, fmt::format("channel {} ('{}') has schema {}, which the file lacks",
                                         id, channel.topic, channel.schema_id));
      }
    }
  } catch (...) {
    ::close(fd_);
    throw;
  }
}

McapReader::~McapReader() {
  ::close(fd_);
}

void McapReader::Fail(std::uint64_t offset, const std::string& what) const {
  throw McapError(fmt::format("{}: offset {}: {}", path_.string(), offset, what));
}

void McapReader::ReadAt(std::uint64_t offset, std::size_t size,
                        std::vector<std::uint8_t>* out) const {
  if (offset > size_ || size > size_ - offset) {
    Fail(offset, fmt::format("{} bytes needed, the file has {}", size, size_));
  }
  out->resize(size);
  std::size_t done = 0;
  while (done < size) {
    const ssize_t n =
        ::pread(fd_, out->data() + done, size - done, static_cast<off_t>(offset + done));
    if (n < 0) {
      if (errno == EINTR) continue;
      throw std::system_error(errno, std::generic_category(),
                              "cannot read '" + path_.string() + "'");
    }
    if (n == 0) Fail(offset + done, "the file ended early");
    done += static_cast<std::size_t>(n);
  }
}

void McapReader::ReadMessages(const std::function<void(const McapMessage&)>& visit) const {
  const Cursor::FailFn fail = [this](std::uint64_t at, const std::string& what) { Fail(at, what); };
  const auto deliver = [&](Cursor& r, std::uint64_t at) {
    McapMessage m;
    const std::uint16_t channel = r.U16("message channel id");
    const auto c = channels_.find(channel);
    if (c == channels_.end())
      Fail(at, fmt::format("message on channel {}, not in the summary", channel));
    m.channel = &c->second;
    if (c->second.schema_id != 0) m.schema = &schemas_.at(c->second.schema_id);
    m.sequence = r.U32("message sequence");
    m.log_time_ns = r.U64("message log_time");
    m.publish_time_ns = r.U64("message publish_time");
    m.data = r.Take(r.left(), "message data");
    visit(m);
  };

  std::uint32_t data_crc = 0;
  std::vector<std::uint8_t> bytes;
  ReadAt(0, mcap::kMagic.size(), &bytes);
  data_crc = Crc32(data_crc, bytes);
  std::uint64_t at = mcap::kMagic.size();
  while (true) {
    if (at + mcap::kRecordPrefixSize > summary_start_) Fail(at, "no DataEnd before the summary");
    ReadAt(at, mcap::kRecordPrefixSize, &bytes);
    Cursor prefix(bytes, at, fail);
    const std::uint8_t opcode = prefix.U8("opcode");
    const std::uint64_t length = prefix.U64("record length");
    if (length > summary_start_ - at - mcap::kRecordPrefixSize) {
      Fail(at + 1, fmt::format("record of {} bytes runs past the data section", length));
    }
    if (opcode == mcap::kDataEnd) {
      ReadAt(at + mcap::kRecordPrefixSize, static_cast<std::size_t>(length), &bytes);
      Cursor r(bytes, at + mcap::kRecordPrefixSize, fail);
      const std::uint32_t expected = r.U32("data_section_crc");
      if (expected != 0 && expected != data_crc) {
        Fail(at, fmt::format("data section CRC {:08x}, DataEnd says {:08x}", data_crc, expected));
      }
      return;
    }
    data_crc = Crc32(data_crc, bytes);
    const std::uint64_t content_at = at + mcap::kRecordPrefixSize;
    ReadAt(content_at, static_cast<std::size_t>(length), &bytes);
    data_crc = Crc32(data_crc, bytes);
    Cursor r(bytes, content_at, fail);
    if (opcode == mcap::kMessage) {
      deliver(r, at);
    } else if (opcode == mcap::kChunk) {
      r.U64("chunk message_start_time");
      r.U64("chunk message_end_time");
      const std::uint64_t uncompressed_size = r.U64("chunk uncompressed_size");
      const std::uint32_t crc = r.U32("chunk uncompressed_crc");
      const std::string compression = r.Str("chunk compression");
      if (!compression.empty()) Fail(at, "compressed chunk ('" + compression + "'): not supported");
      const std::uint64_t records_at = r.offset() + 8;
      const auto records = r.Take(r.U64("chunk records length"), "chunk records");
      if (records.size() != uncompressed_size) {
        Fail(at, fmt::format("chunk of {} bytes says uncompressed_size {}", records.size(),
                             uncompressed_size));
      }
      if (crc != 0 && Crc32(0, records) != crc) {
        Fail(at, fmt::format("chunk CRC {:08x}, the chunk says {:08x}", Crc32(0, records), crc));
      }
      Cursor c(records, records_at, fail);
      while (!c.done()) {
        const std::uint64_t record_at = c.offset();
        const std::uint8_t inner = c.U8("opcode");
        Cursor ir(c.Take(c.U64("record length"), "record"), record_at + mcap::kRecordPrefixSize,
                  fail);
        if (inner == mcap::kMessage) deliver(ir, record_at);
      }
    }
    at = content_at + length;
  }
}

}  // namespace cubreach::ros2
