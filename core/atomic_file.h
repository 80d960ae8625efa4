#pragma once

/// @file
/// Writing files so that a reader (or a crash) never sees half of one.

#include <filesystem>
#include <functional>
#include <ostream>
#include <string_view>

namespace cubreach::files {

/// Replaces `path` with `contents` atomically: the data go to a temporary file in the same
/// folder, are flushed to disk, and the temporary is renamed over `path` (then the folder is
/// synced). Either the old or the new file exists afterwards, never a mixture.
/// Throws std::system_error naming the path on any failure; the old file is then untouched.
void WriteFileAtomically(const std::filesystem::path& path, std::string_view contents);

/// As above, with the contents produced by a writer callback.
void WriteFileAtomically(const std::filesystem::path& path,
                         const std::function<void(std::ostream&)>& write);

/// Appends whole records to `path` (created if missing) and flushes them to disk before
/// returning, so that an interrupted writer leaves every earlier record intact.
void AppendDurably(const std::filesystem::path& path, std::string_view records);

/// Flushes `folder`'s entries to disk (after a rename into it, so the new name survives a
/// crash); best effort: some file systems cannot open folders. An empty path is ".".
void SyncFolder(const std::filesystem::path& folder);

}  // namespace cubreach::files
