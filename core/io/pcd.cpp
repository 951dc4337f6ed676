#include "io/pcd.h"

#include <cmath>
#include <cstring>
#include <map>

#include "io/field_layout.h"
#include "io/text.h"

namespace cairn {
namespace {

using detail::Field;
using detail::ScalarType;

// LZF (liblzf) decompression with bounds checks on every read and write.
bool LzfDecompress(const unsigned char* in, size_t in_len, unsigned char* out, size_t out_len) {
  size_t ip = 0, op = 0;
  while (ip < in_len) {
    const unsigned ctrl = in[ip++];
    if (ctrl < 32) {
      const size_t len = ctrl + 1;
      if (ip + len > in_len || op + len > out_len) return false;
      std::memcpy(out + op, in + ip, len);
      ip += len;
      op += len;
    } else {
      size_t len = ctrl >> 5;
      if (len == 7) {
        if (ip >= in_len) return false;
        len += in[ip++];
      }
      if (ip >= in_len) return false;
      const size_t back = ((ctrl & 0x1f) << 8) + in[ip++] + 1;
      len += 2;
      if (back > op || op + len > out_len) return false;
      for (size_t k = 0; k < len; ++k, ++op) out[op] = out[op - back];  // may overlap
    }
  }
  return op == out_len;
}

struct Header {
  std::vector<std::string> names;
  std::vector<Field> fields;  // one per name, COUNT folded into record size
  std::vector<int> counts;
  size_t record_bytes = 0;
  uint64_t width = 0, height = 1, points = 0;
  std::string data;
  size_t data_offset = 0;
};

Result<Header> ParseHeader(const std::string& path, const std::string& text, const CloudReadConfig& config) {
  Header h;
  LineReader lines(text);
  std::string_view line;
  std::vector<int> sizes;
  std::vector<char> types;
  bool have_points = false;
  while (lines.Next(&line)) {
    const auto f = SplitFields(line, false);
    if (f.empty() || f[0].front() == '#') continue;
    const std::string key(f[0]);
    auto bad = [&](const std::string& why) { return LineError(path, lines.line_number(), why); };
    if (key == "VERSION" || key == "VIEWPOINT") continue;
    if (key == "FIELDS") {
      for (size_t i = 1; i < f.size(); ++i) h.names.emplace_back(f[i]);
    } else if (key == "SIZE") {
      for (size_t i = 1; i < f.size(); ++i) {
        uint64_t v;
        if (!ParseUint64(f[i], &v) || v > 8) return bad("SIZE entries must be 1, 2, 4 or 8");
        sizes.push_back(static_cast<int>(v));
      }
    } else if (key == "TYPE") {
      for (size_t i = 1; i < f.size(); ++i) {
        if (f[i].size() != 1 || std::string_view("FIU").find(f[i][0]) == std::string_view::npos)
          return bad("TYPE entries must be F, I or U");
        types.push_back(f[i][0]);
      }
    } else if (key == "COUNT") {
      for (size_t i = 1; i < f.size(); ++i) {
        uint64_t v;
        if (!ParseUint64(f[i], &v) || v == 0 || v > 4096) return bad("COUNT entries must be 1..4096");
        h.counts.push_back(static_cast<int>(v));
      }
    } else if (key == "WIDTH" || key == "HEIGHT" || key == "POINTS") {
      uint64_t v;
      if (f.size() != 2 || !ParseUint64(f[1], &v)) return bad(key + " needs one non-negative integer");
      (key == "WIDTH" ? h.width : key == "HEIGHT" ? h.height : h.points) = v;
      if (key == "POINTS") have_points = true;
    } else if (key == "DATA") {
      if (f.size() != 2) return bad("DATA needs one of ascii, binary, binary_compressed");
      h.data = std::string(f[1]);
      h.data_offset = lines.offset();
      break;
    } else {
      return bad("unknown header key '" + key + "' (is this a PCD file?)");
    }
  }
  if (h.data.empty()) return MakeError(path + ": no DATA line found; not a PCD file or header truncated");
  if (h.names.empty()) return MakeError(path + ": header has no FIELDS");
  if (h.counts.empty()) h.counts.assign(h.names.size(), 1);
  if (sizes.size() != h.names.size() || types.size() != h.names.size() || h.counts.size() != h.names.size())
    return MakeError(path + ": FIELDS, SIZE, TYPE and COUNT have different lengths");
  if (!have_points) h.points = h.width * h.height;
  if (h.width * h.height != h.points)
    return MakeError(path + ": WIDTH x HEIGHT (" + std::to_string(h.width * h.height) + ") != POINTS (" +
                     std::to_string(h.points) + ")");
  if (h.points > config.max_points)
    return MakeError(path + ": header claims " + std::to_string(h.points) + " points, over the limit of " +
                     std::to_string(config.max_points));
  size_t offset = 0;
  for (size_t i = 0; i < h.names.size(); ++i) {
    Field fl;
    fl.type = types[i] == 'F' ? ScalarType::kFloat : types[i] == 'I' ? ScalarType::kInt : ScalarType::kUint;
    fl.size = sizes[i];
    fl.offset = static_cast<int>(offset);
    if (!detail::ValidScalar(fl.type, fl.size))
      return MakeError(path + ": field '" + h.names[i] + "' has an invalid TYPE/SIZE combination");
    h.fields.push_back(fl);
    offset += static_cast<size_t>(fl.size) * h.counts[i];
  }
  h.record_bytes = offset;
  return h;
}

int FindField(const Header& h, std::initializer_list<const char*> names) {
  for (const char* n : names)
    for (size_t i = 0; i < h.names.size(); ++i)
      if (h.names[i] == n) return static_cast<int>(i);
  return -1;
}

}  // namespace

Result<PointCloud> ReadPcd(const std::string& path, const CloudReadConfig& config) {
  auto bytes = ReadFileBytes(path, (1ull << 31) - 1);
  if (!bytes) return MakeError(bytes.error());
  const std::string& text = *bytes;
  auto header = ParseHeader(path, text, config);
  if (!header) return MakeError(header.error());
  const Header& h = *header;
  const int ix = FindField(h, {"x"}), iy = FindField(h, {"y"}), iz = FindField(h, {"z"});
  if (ix < 0 || iy < 0 || iz < 0) return MakeError(path + ": FIELDS lacks x, y or z");
  const int ii = FindField(h, {"intensity", "i", "reflectivity"});
  const int ir = FindField(h, {"ring"});
  const int it = FindField(h, {"t", "time", "timestamp"});
  const size_t n = h.points;

  // values(point, field) for each DATA kind.
  std::vector<double> cols;  // only for ascii: n x names
  std::string decompressed;
  const char* records = nullptr;  // binary: row-major records
  const char* columns = nullptr;  // binary_compressed: column-major blocks
  std::vector<size_t> column_offset(h.names.size());
  if (h.data == "binary") {
    const size_t need = n * h.record_bytes;
    if (text.size() - h.data_offset < need)
      return MakeError(path + ": binary data truncated: need " + std::to_string(need) + " bytes from offset " +
                       std::to_string(h.data_offset) + ", have " + std::to_string(text.size() - h.data_offset));
    records = text.data() + h.data_offset;
  } else if (h.data == "binary_compressed") {
    if (text.size() - h.data_offset < 8)
      return MakeError(path + ": binary_compressed size words truncated at byte " + std::to_string(h.data_offset));
    uint32_t csize, usize;
    std::memcpy(&csize, text.data() + h.data_offset, 4);
    std::memcpy(&usize, text.data() + h.data_offset + 4, 4);
    if (usize != n * h.record_bytes)
      return MakeError(path + ": binary_compressed uncompressed size " + std::to_string(usize) +
                       " does not match POINTS x record size " + std::to_string(n * h.record_bytes));
    if (text.size() - h.data_offset - 8 < csize)
      return MakeError(path + ": binary_compressed payload truncated: need " + std::to_string(csize) +
                       " bytes at offset " + std::to_string(h.data_offset + 8));
    decompressed.resize(usize);
    if (usize > 0 && !LzfDecompress(reinterpret_cast<const unsigned char*>(text.data() + h.data_offset + 8), csize,
                                    reinterpret_cast<unsigned char*>(decompressed.data()), usize))
      return MakeError(path + ": LZF payload at offset " + std::to_string(h.data_offset + 8) + " is corrupt");
    columns = decompressed.data();
    size_t off = 0;
    for (size_t i = 0; i < h.names.size(); ++i) {
      column_offset[i] = off;
      off += n * h.fields[i].size * h.counts[i];
    }
  } else if (h.data == "ascii") {
    size_t stride = 0;
    for (int c : h.counts) stride += c;
    cols.resize(n * stride);
    LineReader lines(std::string_view(text).substr(h.data_offset));
    std::string_view line;
    size_t row = 0;
    while (row < n && lines.Next(&line)) {
      const auto f = SplitFields(line, false);
      if (f.empty()) continue;
      if (f.size() != stride)
        return MakeError(path + ": data row " + std::to_string(row + 1) + " has " + std::to_string(f.size()) +
                         " values, expected " + std::to_string(stride));
      for (size_t k = 0; k < stride; ++k) {
        double v;
        const bool nan_ok = f[k] == "nan" || f[k] == "NaN";
        if (nan_ok) {
          v = std::nan("");
        } else if (!ParseFiniteDouble(f[k], &v)) {
          return MakeError(path + ": data row " + std::to_string(row + 1) + " value '" + std::string(f[k]) +
                           "' is not a number");
        }
        cols[row * stride + k] = v;
      }
      ++row;
    }
    if (row < n)
      return MakeError(path + ": ascii data truncated: " + std::to_string(row) + " of " + std::to_string(n) + " rows");
  } else {
    return MakeError(path + ": unsupported DATA '" + h.data + "' (expected ascii, binary or binary_compressed)");
  }

  std::vector<size_t> ascii_col(h.names.size());
  for (size_t i = 0, c = 0; i < h.names.size(); c += h.counts[i], ++i) ascii_col[i] = c;
  const size_t ascii_stride = ascii_col.empty() ? 0 : ascii_col.back() + h.counts.back();
  auto value = [&](size_t p, int field) -> double {
    if (records)
      return detail::LoadScalar(records + p * h.record_bytes + h.fields[field].offset, h.fields[field], false);
    if (columns)
      return detail::LoadScalar(columns + column_offset[field] + p * h.fields[field].size * h.counts[field],
                                h.fields[field], false);
    return cols[p * ascii_stride + ascii_col[field]];
  };

  PointCloud cloud;
  cloud.reserve(n);
  for (size_t p = 0; p < n; ++p) {
    const double x = value(p, ix), y = value(p, iy), z = value(p, iz);
    if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) {
      if (config.drop_nan_points && std::isnan(x) && std::isnan(y) && std::isnan(z)) continue;
      return MakeError(path + ": point " + std::to_string(p) + " has a non-finite coordinate");
    }
    const double i = ii >= 0 ? value(p, ii) : 0.0;
    if (!std::isfinite(i)) return MakeError(path + ": point " + std::to_string(p) + " has a non-finite intensity");
    cloud.push_back(Eigen::Vector3f(static_cast<float>(x), static_cast<float>(y), static_cast<float>(z)),
                    static_cast<float>(i));
    if (ir >= 0) cloud.ring.push_back(static_cast<uint16_t>(value(p, ir)));
    if (it >= 0) cloud.time_s.push_back(static_cast<float>(value(p, it)));
  }
  return cloud;
}

Status WritePcd(const std::string& path, const PointCloud& cloud) {
  if (!cloud.consistent()) return MakeError(path + ": cloud columns have different lengths");
  std::string fields = "x y z intensity", size = "4 4 4 4", type = "F F F F", count = "1 1 1 1";
  size_t rec = 16;
  if (cloud.has_ring()) fields += " ring", size += " 2", type += " U", count += " 1", rec += 2;
  if (cloud.has_time()) fields += " t", size += " 4", type += " F", count += " 1", rec += 4;
  const std::string n = std::to_string(cloud.size());
  std::string out = "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS " + fields + "\nSIZE " + size +
                    "\nTYPE " + type + "\nCOUNT " + count + "\nWIDTH " + n +
                    "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " + n + "\nDATA binary\n";
  const size_t start = out.size();
  out.resize(start + rec * cloud.size());
  char* p = out.data() + start;
  for (size_t i = 0; i < cloud.size(); ++i) {
    std::memcpy(p, cloud.xyz[i].data(), 12);
    std::memcpy(p + 12, &cloud.intensity[i], 4);
    p += 16;
    if (cloud.has_ring()) std::memcpy(p, &cloud.ring[i], 2), p += 2;
    if (cloud.has_time()) std::memcpy(p, &cloud.time_s[i], 4), p += 4;
  }
  return WriteFileBytes(path, out);
}

Status WritePcdInFrame(const std::string& path, const PointCloud& cloud, const Eigen::Isometry3d& to_map) {
  if (!cloud.consistent()) return MakeError(path + ": cloud columns have different lengths");
  const std::string n = std::to_string(cloud.size());
  std::string out =
      "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z intensity\nSIZE 8 8 8 4\n"
      "TYPE F F F F\nCOUNT 1 1 1 1\nWIDTH " +
      n + "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " + n + "\nDATA binary\n";
  const size_t start = out.size();
  constexpr size_t kRecord = 3 * 8 + 4;
  out.resize(start + kRecord * cloud.size());
  char* p = out.data() + start;
  for (size_t i = 0; i < cloud.size(); ++i, p += kRecord) {
    const Eigen::Vector3d m = to_map * cloud.xyz[i].cast<double>();
    std::memcpy(p, m.data(), 24);
    std::memcpy(p + 24, &cloud.intensity[i], 4);
  }
  return WriteFileBytes(path, out);
}

}  // namespace cairn
