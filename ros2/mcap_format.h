#pragma once

/// @file
/// MCAP's framing constants (https://mcap.dev/spec), shared by ros2/mcap_writer.cc and
/// ros2/mcap_reader.cc; not part of the library's interface.

#include <array>
#include <cstdint>

namespace cubreach::ros2::mcap {

/// At both ends of a file: 0x89 "MCAP" '0' "\r\n" (the '0' is the major version).
inline constexpr std::array<std::uint8_t, 8> kMagic = {0x89, 'M', 'C', 'A', 'P', 0x30, '\r', '\n'};

/// A record is its opcode (1 byte), its content's length (uint64 LE) and the content.
inline constexpr std::size_t kRecordPrefixSize = 1 + 8;

enum Opcode : std::uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kAttachment = 0x09,
  kAttachmentIndex = 0x0a,
  kStatistics = 0x0b,
  kMetadata = 0x0c,
  kMetadataIndex = 0x0d,
  kSummaryOffset = 0x0e,
  kDataEnd = 0x0f,
};

/// The Footer's content: summary_start, summary_offset_start (uint64 each), summary_crc.
inline constexpr std::size_t kFooterContentSize = 8 + 8 + 4;

}  // namespace cubreach::ros2::mcap
