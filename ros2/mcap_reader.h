#pragma once

/// @file
/// Reads the MCAP files ros2/mcap_writer.h writes (uncompressed chunks, a summary): the summary
/// through the Footer, then the messages in file order, with every CRC checked. Enough for our
/// own tools (`cubreach report`); not a general MCAP reader (compressed chunks are refused).

#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace cubreach::ros2 {

/// A file that is not a well-formed MCAP file: "FILE: offset N: what".
class McapError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct McapSchema {
  std::uint16_t id{};
  std::string name;
  std::string encoding;
  std::string data;
};

struct McapChannel {
  std::uint16_t id{};
  std::uint16_t schema_id{};
  std::string topic;
  std::string message_encoding;
  std::map<std::string, std::string> metadata;
};

struct McapStatistics {
  std::uint64_t message_count{};
  std::uint16_t schema_count{};
  std::uint32_t channel_count{};
  std::uint32_t attachment_count{};
  std::uint32_t metadata_count{};
  std::uint32_t chunk_count{};
  std::uint64_t message_start_time{};
  std::uint64_t message_end_time{};
  std::map<std::uint16_t, std::uint64_t> channel_message_counts;
};

/// One message as ReadMessages hands it over; `data` is valid during the call only.
struct McapMessage {
  const McapChannel* channel{};
  /// Null for a channel without schema (id 0).
  const McapSchema* schema{};
  std::uint32_t sequence{};
  std::uint64_t log_time_ns{};
  std::uint64_t publish_time_ns{};
  std::span<const std::uint8_t> data;
};

class McapReader {
 public:
  /// Opens `path`, checks the magic at both ends, reads the Header, the Footer and the summary
  /// (Schemas, Channels, Statistics, ChunkIndexes) and checks the summary's CRC. Throws
  /// McapError naming the file and the offset of what is wrong, std::system_error when the file
  /// cannot be read.
  explicit McapReader(std::filesystem::path path);
  McapReader(const McapReader&) = delete;
  McapReader& operator=(const McapReader&) = delete;
  ~McapReader();

  /// Reads the data section from its start to DataEnd and calls `visit` for every message in
  /// file order (inside chunks and out), checking each chunk's CRC and, at DataEnd, the data
  /// section's. Throws McapError at the first fault (messages before it have been visited).
  void ReadMessages(const std::function<void(const McapMessage&)>& visit) const;

  const std::filesystem::path& path() const { return path_; }
  const std::string& profile() const { return profile_; }
  const std::string& library() const { return library_; }
  const std::map<std::uint16_t, McapSchema>& schemas() const { return schemas_; }
  const std::map<std::uint16_t, McapChannel>& channels() const { return channels_; }
  /// The summary's Statistics (all zero when it has none).
  const McapStatistics& statistics() const { return statistics_; }
  /// Number of ChunkIndex records in the summary.
  std::size_t chunk_index_count() const { return chunk_index_count_; }

 private:
  void ReadAt(std::uint64_t offset, std::size_t size, std::vector<std::uint8_t>* out) const;
  [[noreturn]] void Fail(std::uint64_t offset, const std::string& what) const;

  std::filesystem::path path_;
  int fd_{-1};
  std::uint64_t size_{0};
  std::uint64_t summary_start_{0};
  std::string profile_;
  std::string library_;
  std::map<std::uint16_t, McapSchema> schemas_;
  std::map<std::uint16_t, McapChannel> channels_;
  McapStatistics statistics_;
  std::size_t chunk_index_count_{0};
};

}  // namespace cubreach::ros2
