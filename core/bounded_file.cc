#include "core/bounded_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include <fmt/format.h>

namespace cubreach::files {

namespace {

struct Fd {
  int fd{-1};
  explicit Fd(int f) : fd(f) {}
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

[[noreturn]] void Refuse(const std::filesystem::path& file, std::string why) {
  throw FileError(file, std::move(why));
}

const char* KindOf(mode_t mode) {
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISSOCK(mode)) return "a socket";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISLNK(mode)) return "a symbolic link";
  return "not a regular file";
}

std::string OpenError(int error) {
  if (error == ELOOP) return "is a symbolic link, which is not followed here";
  if (error == ENOTDIR) return "a component of the path is not a directory";
  return fmt::format("cannot open the file for reading: {}", std::strerror(error));
}

/// Reads the opened `fd` (which must be a regular file of at most max_bytes).
std::string ReadOpened(int fd, const std::filesystem::path& file, std::size_t max_bytes) {
  struct stat st {};
  if (::fstat(fd, &st) != 0) Refuse(file, fmt::format("cannot stat: {}", std::strerror(errno)));
  if (!S_ISREG(st.st_mode)) Refuse(file, fmt::format("is {}, not a file", KindOf(st.st_mode)));
  if (static_cast<std::size_t>(st.st_size) > max_bytes) {
    Refuse(file, fmt::format("is {} bytes, more than the {} bytes this file may have", st.st_size,
                             max_bytes));
  }
  std::string text;
  text.resize(static_cast<std::size_t>(st.st_size));
  std::size_t done = 0;
  // Read one byte beyond the size seen, so that a file that grew meanwhile is still bounded.
  char extra = 0;
  while (true) {
    char* into = done < text.size() ? text.data() + done : &extra;
    const std::size_t want = done < text.size() ? text.size() - done : 1;
    const ssize_t n = ::read(fd, into, want);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) Refuse(file, fmt::format("error while reading the file: {}", std::strerror(errno)));
    if (n == 0) break;
    if (done >= text.size()) {
      Refuse(file, fmt::format("grew beyond the {} bytes it had while being read", text.size()));
    }
    done += static_cast<std::size_t>(n);
  }
  text.resize(done);
  return text;
}

}  // namespace

FileError::FileError(const std::filesystem::path& file, std::string reason)
    : std::runtime_error(fmt::format("{}: {}", file.string(), reason)),
      file_(file),
      reason_(std::move(reason)) {}

std::string ReadRegularFile(const std::filesystem::path& file, std::size_t max_bytes) {
  // O_NONBLOCK: opening a FIFO without a writer, or a device, does not wait; fstat then
  // refuses what is not a regular file before any read.
  Fd fd(::open(file.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY));
  if (fd.fd < 0) {
    Refuse(file, OpenError(errno));
  }
  return ReadOpened(fd.fd, file, max_bytes);
}

std::string ReadRegularFileBeneath(const std::filesystem::path& base,
                                   const std::filesystem::path& name, std::size_t max_bytes,
                                   std::filesystem::path* resolved) {
  const std::filesystem::path root = std::filesystem::absolute(base).lexically_normal();
  std::filesystem::path relative = name;
  if (name.is_absolute()) {
    relative = name.lexically_normal().lexically_relative(root);
    if (relative.empty() || *relative.begin() == "..") {
      Refuse(name,
             fmt::format("is not under {}, the only folder this may be read from", root.string()));
    }
  }
  std::vector<std::string> parts;
  for (const auto& part : relative) {
    const std::string p = part.string();
    if (p.empty() || p == ".") continue;
    if (p == "..") Refuse(name, "'..' is not allowed in this name");
    parts.push_back(p);
  }
  const std::filesystem::path shown = root / relative;
  if (resolved != nullptr) *resolved = shown;
  if (parts.empty()) Refuse(shown, "names a folder, not a file");

  Fd dir(::open(root.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (dir.fd < 0) {
    Refuse(root, fmt::format("cannot open the folder: {}", std::strerror(errno)));
  }
  for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
    Fd next(::openat(dir.fd, parts[i].c_str(), O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC));
    if (next.fd < 0) {
      const int error = errno;
      // A link opened with O_DIRECTORY | O_NOFOLLOW fails as "not a directory": say which.
      struct stat st {};
      if (::fstatat(dir.fd, parts[i].c_str(), &st, AT_SYMLINK_NOFOLLOW) == 0 &&
          S_ISLNK(st.st_mode)) {
        Refuse(shown, fmt::format("'{}' on its way is a symbolic link, which is not followed here",
                                  parts[i]));
      }
      Refuse(shown, OpenError(error));
    }
    std::swap(dir.fd, next.fd);
  }
  Fd fd(::openat(dir.fd, parts.back().c_str(),
                 O_RDONLY | O_NONBLOCK | O_NOFOLLOW | O_CLOEXEC | O_NOCTTY));
  if (fd.fd < 0) {
    Refuse(shown, OpenError(errno));
  }
  return ReadOpened(fd.fd, shown, max_bytes);
}

}  // namespace cubreach::files
