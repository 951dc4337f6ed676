#include "io/text.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <system_error>

namespace cairn {

Result<std::string> ReadFileBytes(const std::string& path, uint64_t max_bytes) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) return MakeError(path + ": cannot open file (check the path and permissions)");
  const std::streamoff size = in.tellg();
  if (size < 0) return MakeError(path + ": cannot determine file size");
  if (static_cast<uint64_t>(size) > max_bytes)
    return MakeError(path + ": file is " + std::to_string(size) + " bytes, over the limit of " +
                     std::to_string(max_bytes));
  std::string bytes(static_cast<size_t>(size), '\0');
  in.seekg(0);
  if (size > 0 && !in.read(bytes.data(), size)) return MakeError(path + ": read failed");
  return bytes;
}

Status WriteFileBytes(const std::string& path, std::string_view bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) return MakeError(path + ": cannot create file (does the folder exist?)");
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (!out) return MakeError(path + ": write failed (disk full?)");
  return Status::Ok();
}

std::vector<std::string_view> SplitFields(std::string_view line, bool commas) {
  std::vector<std::string_view> fields;
  if (commas) {
    size_t start = 0;
    while (true) {
      const size_t end = line.find(',', start);
      std::string_view f = line.substr(start, end == std::string_view::npos ? end : end - start);
      while (!f.empty() && (f.front() == ' ' || f.front() == '\t')) f.remove_prefix(1);
      while (!f.empty() && (f.back() == ' ' || f.back() == '\t' || f.back() == '\r')) f.remove_suffix(1);
      fields.push_back(f);
      if (end == std::string_view::npos) break;
      start = end + 1;
    }
    return fields;
  }
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
    size_t j = i;
    while (j < line.size() && line[j] != ' ' && line[j] != '\t' && line[j] != '\r') ++j;
    if (j > i) fields.push_back(line.substr(i, j - i));
    i = j;
  }
  return fields;
}

bool ParseFiniteDouble(std::string_view s, double* out) {
  if (s.empty()) return false;
  if (s.front() == '+') s.remove_prefix(1);
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), *out);
  return ec == std::errc() && ptr == s.data() + s.size() && std::isfinite(*out);
}

bool ParseUint64(std::string_view s, uint64_t* out) {
  if (s.empty()) return false;
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), *out);
  return ec == std::errc() && ptr == s.data() + s.size();
}

bool ParseSecondsToNs(std::string_view s, int64_t* out) {
  const size_t dot = s.find('.');
  uint64_t whole = 0;
  if (!ParseUint64(s.substr(0, dot), &whole) || whole > 9'000'000'000ull) return false;
  int64_t frac = 0;
  if (dot != std::string_view::npos) {
    const std::string_view f = s.substr(dot + 1);
    if (f.empty() || f.size() > 9) return false;
    uint64_t digits = 0;
    if (!ParseUint64(f, &digits)) return false;
    frac = static_cast<int64_t>(digits);
    for (size_t i = f.size(); i < 9; ++i) frac *= 10;
  }
  *out = static_cast<int64_t>(whole) * 1'000'000'000LL + frac;
  return true;
}

bool LineReader::Next(std::string_view* line) {
  if (pos_ >= text_.size()) return false;
  size_t end = text_.find('\n', pos_);
  if (end == std::string_view::npos) end = text_.size();
  *line = text_.substr(pos_, end - pos_);
  if (!line->empty() && line->back() == '\r') line->remove_suffix(1);
  pos_ = end < text_.size() ? end + 1 : end;  // a last line without '\n' ends at the end, never past it
  ++line_;
  return true;
}

Error LineError(const std::string& path, size_t line, const std::string& message) {
  return MakeError(path + ":" + std::to_string(line) + ": " + message);
}

}  // namespace cairn
