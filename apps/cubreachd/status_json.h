#pragma once

/// @file
/// The JSON cubreachd's control socket writes for the loop's answers (docs/daemon.md): the
/// `status` result and the replies to `status`, `hold`, `idle`, the activities' requests and
/// `shutdown`. Off the loop (it allocates); DaemonCycle itself answers with plain values.

#include <nlohmann/json.hpp>

#include "apps/cubreachd/daemon_cycle.h"

namespace cubreach::daemon {

/// The status as the JSON `result` of a `status` reply.
nlohmann::json StatusToJson(const DaemonStatus& status);

/// DaemonCycle::Handle's answer as its reply: {"id", "ok": true, "result"} or
/// {"id", "ok": false, "error"}.
nlohmann::json ReplyToJson(const HandleResult& reply);

}  // namespace cubreach::daemon
