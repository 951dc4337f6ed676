#include "server/log_format.h"

#include "server/status.h"

#include <spdlog/pattern_formatter.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <cstdio>
#include <sstream>

namespace cairn::server {
namespace {

// The whole JSON line. A message that is itself a JSON object (LogCall's)
// is merged into the line; any other becomes "msg".
class JsonLine final : public spdlog::custom_flag_formatter {
 public:
  void format(const spdlog::details::log_msg& msg, const std::tm& tm, spdlog::memory_buf_t& dest) override {
    const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(msg.time.time_since_epoch()).count() % 1000;
    char head[96];
    std::snprintf(head, sizeof head, "{\"time\":\"%04d-%02d-%02dT%02d:%02d:%02d.%03lldZ\",\"level\":\"",
                  tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec,
                  static_cast<long long>(ms));
    std::string line = head;
    line += spdlog::level::to_string_view(msg.level).data();
    line += "\"";
    const std::string payload(msg.payload.data(), msg.payload.size());
    if (payload.size() >= 2 && payload.front() == '{' && payload.back() == '}')
      line += "," + payload.substr(1);
    else
      line += ",\"msg\":" + JsonString(payload) + "}";
    dest.append(line.data(), line.data() + line.size());
  }
  std::unique_ptr<custom_flag_formatter> clone() const override { return std::make_unique<JsonLine>(); }
};

}  // namespace

void SetLogFormat(const std::string& format) {
  if (format != "json") return;
  auto formatter = std::make_unique<spdlog::pattern_formatter>(spdlog::pattern_time_type::utc);
  formatter->add_flag<JsonLine>('*').set_pattern("%*");
  spdlog::set_formatter(std::move(formatter));
}

// EscapeLogField's escapes are JSON's.
std::string JsonString(const std::string& s) { return "\"" + EscapeLogField(s) + "\""; }

std::string JsonFields(const std::string& detail) {
  std::string out;
  std::istringstream in(detail);
  std::string kv;
  while (in >> kv) {
    const size_t eq = kv.find('=');
    if (eq == std::string::npos || eq == 0) continue;
    const std::string key = kv.substr(0, eq), value = kv.substr(eq + 1);
    char* end = nullptr;
    std::strtod(value.c_str(), &end);
    const bool number = !value.empty() && end && *end == '\0';
    out += "," + JsonString(key) + ":" + (number ? value : JsonString(value));
  }
  return out;
}

}  // namespace cairn::server
