// Fuzzes the file a `reach pose FILE` request names, against a real file tree: a targets
// folder with a pose file, a FIFO, a link out, a large file and a folder, beside a secret file
// outside it, and /dev, /etc and /proc beyond. Whatever the name, the load must return at once
// (a FIFO or a device would block it: libFuzzer's -timeout catches that), read nothing outside
// the folder, and never put the secret's text in an error (unless the name itself holds it).

#include <sys/stat.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

#include "apps/cubreachd/reach_target.h"

namespace {

namespace fs = std::filesystem;

constexpr std::string_view kSecret = "SECRET-7f3a91";

const fs::path& TargetsDir() {
  static const fs::path dir = [] {
    const fs::path root =
        fs::temp_directory_path() / ("cubreach-fuzz-tree-" + std::to_string(::getpid()));
    const fs::path targets = root / "targets";
    fs::create_directories(targets / "sub");
    std::ofstream(root / "secret.yaml") << "joints_deg: [" << kSecret << "]\n"
                                        << kSecret << ": 1\n";
    std::ofstream(targets / "pose.yaml") << "joints_deg: [-20, 45, 40, 80, 30, -20]\n";
    std::ofstream(targets / "sub" / "points.yaml") << "left: [[1, 2]]\n";
    std::ofstream(targets / "big.yaml") << std::string(200'000, '#');
    ::mkfifo((targets / "fifo.yaml").c_str(), 0600);
    std::error_code ignored;
    fs::create_symlink(root / "secret.yaml", targets / "link.yaml", ignored);
    fs::create_directory_symlink(root, targets / "up", ignored);
    return targets;
  }();
  return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace cubreach::daemon;
  const fs::path& targets = TargetsDir();
  const std::string name(reinterpret_cast<const char*>(data), size);
  if (name.find('\0') != std::string::npos) return 0;  // the protocol's JSON string has none
  fs::path resolved;
  try {
    const PoseTargetFile pose = LoadRequestedPoseFile(targets, name, &resolved);
    // Loaded: it must be one of the folder's own files.
    const fs::path relative = resolved.lexically_normal().lexically_relative(targets);
    if (relative.empty() || *relative.begin() == ".." || *relative.begin() == "up" ||
        relative == "link.yaml") {
      __builtin_trap();
    }
    (void)pose;
  } catch (const std::exception& e) {
    // The error may repeat the name it was given; anything more of the secret came from the
    // file.
    if (name.find(kSecret) == std::string::npos &&
        std::string_view(e.what()).find(kSecret) != std::string_view::npos) {
      __builtin_trap();
    }
  }
  return 0;
}
