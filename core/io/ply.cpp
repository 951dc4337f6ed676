#include "io/ply.h"

#include <cmath>
#include <cstring>

#include "io/field_layout.h"
#include "io/kitti.h"
#include "io/text.h"

namespace cairn {
namespace {

using detail::Field;
using detail::ScalarType;

bool ParsePlyType(std::string_view t, Field* f) {
  struct Entry {
    const char* a;
    const char* b;
    ScalarType type;
    int size;
  };
  static constexpr Entry kTypes[] = {
      {"char", "int8", ScalarType::kInt, 1},       {"uchar", "uint8", ScalarType::kUint, 1},
      {"short", "int16", ScalarType::kInt, 2},     {"ushort", "uint16", ScalarType::kUint, 2},
      {"int", "int32", ScalarType::kInt, 4},       {"uint", "uint32", ScalarType::kUint, 4},
      {"float", "float32", ScalarType::kFloat, 4}, {"double", "float64", ScalarType::kFloat, 8}};
  for (const auto& e : kTypes)
    if (t == e.a || t == e.b) {
      f->type = e.type;
      f->size = e.size;
      return true;
    }
  return false;
}

bool EndsWith(const std::string& s, const char* suffix) {
  const size_t n = std::strlen(suffix);
  if (s.size() < n) return false;
  for (size_t i = 0; i < n; ++i)
    if (std::tolower(static_cast<unsigned char>(s[s.size() - n + i])) != suffix[i]) return false;
  return true;
}

}  // namespace

Result<PointCloud> ReadPly(const std::string& path, const CloudReadConfig& config) {
  auto bytes = ReadFileBytes(path, (1ull << 31) - 1);
  if (!bytes) return MakeError(bytes.error());
  const std::string& text = *bytes;
  LineReader lines(text);
  std::string_view line;
  if (!lines.Next(&line) || line != "ply") return MakeError(path + ": does not start with 'ply'");
  std::string format;
  uint64_t vertex_count = 0;
  bool in_vertex = false, seen_vertex = false;
  std::vector<std::string> names;
  std::vector<Field> fields;
  size_t record = 0;
  bool ended = false;
  while (lines.Next(&line)) {
    const auto f = SplitFields(line, false);
    auto bad = [&](const std::string& why) { return LineError(path, lines.line_number(), why); };
    if (f.empty() || f[0] == "comment" || f[0] == "obj_info") continue;
    if (f[0] == "format") {
      if (f.size() != 3) return bad("format line needs a kind and a version");
      format = std::string(f[1]);
      if (format != "ascii" && format != "binary_little_endian" && format != "binary_big_endian")
        return bad("unknown format '" + format + "'");
    } else if (f[0] == "element") {
      if (f.size() != 3) return bad("element line needs a name and a count");
      uint64_t count;
      if (!ParseUint64(f[2], &count)) return bad("element count is not a non-negative integer");
      in_vertex = f[1] == "vertex";
      if (in_vertex) {
        vertex_count = count;
        seen_vertex = true;
      } else if (!seen_vertex && count > 0) {
        return bad("element '" + std::string(f[1]) + "' before vertex is not supported");
      }
    } else if (f[0] == "property") {
      if (!in_vertex) continue;  // properties of later elements (faces) are ignored
      if (f.size() != 3) return bad("vertex properties must be scalar ('property TYPE NAME')");
      Field fl;
      if (!ParsePlyType(f[1], &fl)) return bad("unknown property type '" + std::string(f[1]) + "'");
      fl.offset = static_cast<int>(record);
      record += fl.size;
      fields.push_back(fl);
      names.emplace_back(f[2]);
    } else if (f[0] == "end_header") {
      ended = true;
      break;
    } else {
      return bad("unknown header line '" + std::string(f[0]) + "'");
    }
  }
  if (!ended) return MakeError(path + ": header has no end_header; truncated?");
  if (format.empty()) return MakeError(path + ": header has no format line");
  if (vertex_count > config.max_points)
    return MakeError(path + ": header claims " + std::to_string(vertex_count) + " vertices, over the limit of " +
                     std::to_string(config.max_points));
  auto find = [&](std::initializer_list<const char*> ns) {
    for (const char* n : ns)
      for (size_t i = 0; i < names.size(); ++i)
        if (names[i] == n) return static_cast<int>(i);
    return -1;
  };
  const int ix = find({"x"}), iy = find({"y"}), iz = find({"z"});
  const int ii = find({"intensity", "scalar_intensity", "reflectance", "scalar_Intensity"});
  if (ix < 0 || iy < 0 || iz < 0) return MakeError(path + ": vertex element lacks x, y or z");

  PointCloud cloud;
  cloud.reserve(vertex_count);
  const size_t start = lines.offset();
  if (format == "ascii") {
    size_t row = 0;
    while (row < vertex_count && lines.Next(&line)) {
      const auto f = SplitFields(line, false);
      if (f.empty()) continue;
      if (f.size() != names.size())
        return LineError(
            path, lines.line_number(),
            "vertex has " + std::to_string(f.size()) + " values, expected " + std::to_string(names.size()));
      double v[4] = {0, 0, 0, 0};
      const int idx[4] = {ix, iy, iz, ii};
      for (int k = 0; k < 4; ++k) {
        if (idx[k] < 0) continue;
        if (!ParseFiniteDouble(f[idx[k]], &v[k]))
          return LineError(path, lines.line_number(), "value '" + std::string(f[idx[k]]) + "' is not a finite number");
      }
      cloud.push_back(Eigen::Vector3d(v[0], v[1], v[2]).cast<float>(), static_cast<float>(v[3]));
      ++row;
    }
    if (row < vertex_count)
      return MakeError(path + ": ascii data truncated: " + std::to_string(row) + " of " + std::to_string(vertex_count) +
                       " vertices");
    return cloud;
  }
  const bool swap = (format == "binary_big_endian") != (std::endian::native == std::endian::big);
  const size_t need = vertex_count * record;
  if (text.size() < start || text.size() - start < need)
    return MakeError(path + ": binary vertex data truncated: need " + std::to_string(need) + " bytes from offset " +
                     std::to_string(start) + ", have " + std::to_string(text.size() - std::min(start, text.size())));
  const char* base = text.data() + start;
  for (size_t p = 0; p < vertex_count; ++p) {
    const char* r = base + p * record;
    const double x = detail::LoadScalar(r + fields[ix].offset, fields[ix], swap);
    const double y = detail::LoadScalar(r + fields[iy].offset, fields[iy], swap);
    const double z = detail::LoadScalar(r + fields[iz].offset, fields[iz], swap);
    const double i = ii >= 0 ? detail::LoadScalar(r + fields[ii].offset, fields[ii], swap) : 0.0;
    if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z) || !std::isfinite(i))
      return MakeError(path + ": vertex " + std::to_string(p) + " at byte offset " +
                       std::to_string(start + p * record) + " has a NaN or Inf value");
    cloud.push_back(Eigen::Vector3d(x, y, z).cast<float>(), static_cast<float>(i));
  }
  return cloud;
}

Status WritePly(const std::string& path, const PointCloud& cloud) {
  if (!cloud.consistent()) return MakeError(path + ": cloud columns have different lengths");
  std::string out = "ply\nformat binary_little_endian 1.0\ncomment written by cairn\nelement vertex " +
                    std::to_string(cloud.size()) +
                    "\nproperty float x\nproperty float y\nproperty float z\nproperty float intensity\nend_header\n";
  const size_t start = out.size();
  out.resize(start + cloud.size() * 16);
  for (size_t i = 0; i < cloud.size(); ++i) {
    std::memcpy(out.data() + start + i * 16, cloud.xyz[i].data(), 12);
    std::memcpy(out.data() + start + i * 16 + 12, &cloud.intensity[i], 4);
  }
  return WriteFileBytes(path, out);
}

Status WritePlyInFrame(const std::string& path, const PointCloud& cloud, const Eigen::Isometry3d& to_map) {
  if (!cloud.consistent()) return MakeError(path + ": cloud columns have different lengths");
  std::string out = "ply\nformat binary_little_endian 1.0\ncomment written by cairn (map frame)\nelement vertex " +
                    std::to_string(cloud.size()) +
                    "\nproperty double x\nproperty double y\nproperty double z\nproperty float intensity\nend_header\n";
  const size_t start = out.size();
  constexpr size_t kRecord = 3 * 8 + 4;
  out.resize(start + cloud.size() * kRecord);
  for (size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3d p = to_map * cloud.xyz[i].cast<double>();
    std::memcpy(out.data() + start + i * kRecord, p.data(), 24);
    std::memcpy(out.data() + start + i * kRecord + 24, &cloud.intensity[i], 4);
  }
  return WriteFileBytes(path, out);
}

Result<PointCloud> ReadPointCloud(const std::string& path, const CloudReadConfig& config) {
  if (EndsWith(path, ".bin")) return ReadKittiBin(path, KittiReadConfig{config.max_points});
  if (EndsWith(path, ".pcd")) return ReadPcd(path, config);
  if (EndsWith(path, ".ply")) return ReadPly(path, config);
  return MakeError(path + ": unknown point cloud extension (expected .bin, .pcd or .ply)");
}

}  // namespace cairn
