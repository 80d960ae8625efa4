#pragma once

/// @file
/// Reading a file that someone else named (a config, a file a control request points at)
/// without letting the name make the reader block, read without end or leave its folder.

#include <cstddef>
#include <filesystem>
#include <stdexcept>
#include <string>

namespace cubreach::files {

/// A file that was refused or could not be read: what() is "FILE: REASON".
class FileError : public std::runtime_error {
 public:
  FileError(const std::filesystem::path& file, std::string reason);
  const std::filesystem::path& file() const { return file_; }
  const std::string& reason() const { return reason_; }

 private:
  std::filesystem::path file_;
  std::string reason_;
};

/// Reads the whole of `file` if it is a regular file of at most `max_bytes`. The file is
/// opened without blocking (a FIFO or a device gives no wait) and checked before anything is
/// read: a directory, FIFO, socket or device is refused by what it is, a larger file by its
/// size. Throws FileError naming the file and the reason, never its contents.
std::string ReadRegularFile(const std::filesystem::path& file, std::size_t max_bytes);

/// As ReadRegularFile, for a `name` that must lie beneath the folder `base`: relative to it,
/// or absolute and under it. Every component below `base` is opened without following
/// symbolic links (a link anywhere on the way is refused), `..` is refused, so that nothing
/// outside `base` can be read through the name. Returns the contents; `resolved` (if given)
/// receives `base / relative name` for messages.
std::string ReadRegularFileBeneath(const std::filesystem::path& base,
                                   const std::filesystem::path& name, std::size_t max_bytes,
                                   std::filesystem::path* resolved = nullptr);

}  // namespace cubreach::files
