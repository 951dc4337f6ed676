#pragma once
// The server's log lines: text (spdlog's default) or JSON, one object per
// line: {"time", "level", "msg"} for events and, for a finished call,
// {"time", "level", "call", "peer", "status", "ms", ...sizes, "error"}.
#include <string>

namespace cairn::server {

// Installs the line format on the default logger ("text" or "json"); the
// call log (MapServiceImpl::LogCall) writes its fields to match.
void SetLogFormat(const std::string& format);

// `"..."` with JSON escapes.
std::string JsonString(const std::string& s);
// "results=40 stored=8" -> ,"results":40,"stored":8 (numbers stay numbers).
std::string JsonFields(const std::string& detail);

}  // namespace cairn::server
