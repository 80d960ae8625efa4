// Fuzzes the MCAP reader (ros2/mcap_reader.h) with any file: opening it and reading every
// message must succeed or throw McapError, never crash, hang or trip a sanitizer. The input is
// handed over as a memfd (the reader opens a path: /proc/self/fd/N).

#include <sys/mman.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "ros2/mcap_reader.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const int fd = ::memfd_create("ros2_mcap_fuzz", MFD_CLOEXEC);
  if (fd < 0) std::abort();
  if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, data, size, 0) != static_cast<ssize_t>(size)) {
    std::abort();
  }
  static const std::string path = "/proc/self/fd/" + std::to_string(fd);
  try {
    const cubreach::ros2::McapReader reader(path);
    std::size_t bytes = 0;
    reader.ReadMessages([&](const cubreach::ros2::McapMessage& m) { bytes += m.data.size(); });
    if (bytes > size) std::abort();
  } catch (const cubreach::ros2::McapError&) {
  }
  return 0;
}
