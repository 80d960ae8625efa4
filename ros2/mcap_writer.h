#pragma once

/// @file
/// Writes MCAP files (https://mcap.dev/spec) with the "ros2" profile: ros2msg schemas, CDR
/// messages. Our own writer (Debian has no MCAP library and the project vendors none); @mcap/core's
/// indexed and streaming readers read its files (ros2.mcap_node_check, tests/ros2/node).
///
/// Layout: magic, Header; chunks (uncompressed), each holding the Schema and Channel records
/// added since the previous chunk and the messages, and followed by one MessageIndex per channel
/// in it; DataEnd with the data section's CRC; the summary (every Schema, every Channel,
/// Statistics, a ChunkIndex per chunk), one SummaryOffset per group, Footer (with the summary's
/// CRC), magic.
///
/// Not real-time: it formats, allocates and writes; feed it from a thread of its own.

#include <cstdint>
#include <filesystem>
#include <map>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "ros2/message_types.h"

namespace cubreach::ros2 {

struct McapWriterOptions {
  /// A chunk is closed once its records reach this many bytes (and at Finish): larger chunks
  /// mean fewer index records, smaller ones less held in memory and less lost by a writer that
  /// never finishes.
  std::size_t chunk_size{1 << 20};
  /// The Header's library field.
  std::string library{"cubreach"};
};

/// The `offered_qos_profiles` metadata MCAP's ros2 profile requires on a channel: a YAML list
/// with one profile in the form rosbag2 writes (rosbag2_storage's qos.cpp, format version 9:
/// policies as words, durations as sec/nsec). KEEP_LAST `depth`, RELIABLE or BEST_EFFORT,
/// VOLATILE, automatic liveliness, deadline, lifespan and lease infinite (rmw's
/// RMW_DURATION_INFINITE, what an rmw_cyclonedds endpoint reports when they are unset).
std::string OfferedQosYaml(bool reliable, int depth);

class McapWriter {
 public:
  /// Creates `rt::PartialPath(path)` ("PATH.partial", which must not exist) and writes the
  /// magic and the Header (profile "ros2"). The file appears under `path` only at Finish.
  /// Throws std::system_error naming the file.
  explicit McapWriter(std::filesystem::path path, McapWriterOptions options = {});
  McapWriter(const McapWriter&) = delete;
  McapWriter& operator=(const McapWriter&) = delete;
  /// Without Finish, closes the file and leaves it under its .partial name (incomplete: no
  /// summary, perhaps a chunk short).
  ~McapWriter();

  /// Registers a message type's schema (encoding "ros2msg", name `type.ros_name`, data
  /// `type.definition`) and returns its id (1, 2, ...); the same type again returns the same id.
  std::uint16_t AddSchema(const MessageType& type);

  /// Registers a channel (message_encoding "cdr") on `topic` ("/joint_states", the ROS name)
  /// for the messages of `schema_id`, with `metadata` (the ros2 profile requires
  /// `offered_qos_profiles`: OfferedQosYaml). Returns its id (1, 2, ...). Throws
  /// std::invalid_argument for an unknown schema id.
  std::uint16_t AddChannel(std::string topic, std::uint16_t schema_id,
                           std::map<std::string, std::string> metadata);

  /// Appends one message: `data` is its CDR payload (encapsulation header included, as
  /// ros2/cdr.h encodes it), `log_time_ns` when it was recorded, `publish_time_ns` when it was
  /// sent (nanoseconds since the epoch, as MCAP's uint64 timestamps; negative is refused with
  /// std::invalid_argument). A log time earlier than the chunk's last starts a new chunk, so that
  /// log times never decrease inside a chunk. Throws std::invalid_argument for an unknown channel,
  /// std::system_error when writing fails.
  void Write(std::uint16_t channel_id, std::uint32_t sequence, std::int64_t log_time_ns,
             std::int64_t publish_time_ns, std::span<const std::uint8_t> data);

  /// Closes the last chunk, writes DataEnd, the summary and the Footer, flushes the file to disk
  /// and renames it to its final name (then syncs the folder). Nothing may be written after.
  void Finish();

  const std::filesystem::path& path() const { return path_; }
  std::uint64_t message_count() const { return message_count_; }
  std::uint32_t chunk_count() const { return static_cast<std::uint32_t>(chunk_indexes_.size()); }

 private:
  struct Channel {
    std::uint16_t id{};
    std::uint16_t schema_id{};
    std::string topic;
    std::map<std::string, std::string> metadata;
  };
  struct ChunkIndex {
    std::uint64_t message_start_time{};
    std::uint64_t message_end_time{};
    std::uint64_t chunk_start_offset{};
    std::uint64_t chunk_length{};
    std::map<std::uint16_t, std::uint64_t> message_index_offsets;
    std::uint64_t message_index_length{};
    std::uint64_t uncompressed_size{};
  };

  void CloseChunk();
  void WriteOut(std::span<const std::uint8_t> bytes);
  void ThrowIfFinished() const;

  std::filesystem::path path_;
  std::filesystem::path partial_;
  McapWriterOptions options_;
  int fd_{-1};
  bool finished_{false};
  std::uint64_t offset_{0};
  std::uint32_t data_crc_{0};

  std::vector<MessageType> schemas_;           // id = index + 1
  std::vector<Channel> channels_;              // id = index + 1
  std::vector<std::uint8_t> schema_records_;   // every Schema record, for the summary
  std::vector<std::uint8_t> channel_records_;  // every Channel record, for the summary

  // The open chunk: its records, and per channel the (log time, offset in the records) of
  // each of its messages.
  std::vector<std::uint8_t> chunk_;
  std::map<std::uint16_t, std::vector<std::pair<std::uint64_t, std::uint64_t>>> chunk_index_;
  std::uint64_t chunk_start_time_{0};
  std::uint64_t chunk_end_time_{0};
  bool chunk_has_messages_{false};

  std::vector<ChunkIndex> chunk_indexes_;
  std::map<std::uint16_t, std::uint64_t> channel_message_counts_;
  std::uint64_t message_count_{0};
  std::uint64_t message_start_time_{0};
  std::uint64_t message_end_time_{0};
  std::vector<std::uint8_t> scratch_;
};

}  // namespace cubreach::ros2
