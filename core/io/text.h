#pragma once
// Small helpers shared by the readers: whole-file reads with a size cap and
// strict number parsing (rejects NaN/Inf and trailing garbage).
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "common/result.h"

namespace cairn {

// Reads a whole file; refuses files over max_bytes so a wrong path to a huge
// file cannot exhaust memory.
Result<std::string> ReadFileBytes(const std::string& path, uint64_t max_bytes = 1ull << 31);
Status WriteFileBytes(const std::string& path, std::string_view bytes);

// Splits on spaces, tabs or commas (empty fields between commas are kept as
// errors by the caller's column check).
std::vector<std::string_view> SplitFields(std::string_view line, bool commas);

// Parses a finite double; false on NaN/Inf, empty or trailing characters.
bool ParseFiniteDouble(std::string_view s, double* out);
bool ParseUint64(std::string_view s, uint64_t* out);
// Decimal seconds ("1311878194.3333") to integer nanoseconds without the
// rounding a double would add at this magnitude.
bool ParseSecondsToNs(std::string_view s, int64_t* out);

// Iterates lines, tracking the 1-based line number for error messages.
class LineReader {
 public:
  explicit LineReader(std::string_view text) : text_(text) {}
  bool Next(std::string_view* line);
  size_t line_number() const { return line_; }
  size_t offset() const { return pos_; }

 private:
  std::string_view text_;
  size_t pos_ = 0;
  size_t line_ = 0;
};

// "path:line: message"
Error LineError(const std::string& path, size_t line, const std::string& message);

}  // namespace cairn
