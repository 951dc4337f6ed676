#include "learned/safetensors.h"

#include <cstring>
#include <fstream>
#include <limits>
#include <utility>

namespace cairn {
namespace {

// The header is a flat JSON object; this parser knows just the JSON it
// needs (objects, arrays, strings, integers) and rejects everything else.
struct JsonField;
struct Json {
  enum Kind { kObject, kArray, kString, kInt } kind = kInt;
  std::string str;
  int64_t num = 0;
  std::vector<Json> items;        // kArray
  std::vector<JsonField> fields;  // kObject, in file order
};
// A named struct, not std::pair: a vector of an incomplete pair does not
// compile with clang on libstdc++.
struct JsonField {
  std::string first;
  Json second;
};

class JsonParser {
 public:
  explicit JsonParser(const std::string& text) : s_(text) {}

  Result<Json> ParseDocument() {
    Json v;
    if (!Value(&v, 0)) return MakeError(error_);
    SkipSpace();
    if (pos_ != s_.size()) return MakeError(Where("trailing characters after the JSON object"));
    return v;
  }

 private:
  static constexpr int kMaxDepth = 8;

  std::string Where(const std::string& what) const {
    return "safetensors header: " + what + " at byte " + std::to_string(pos_);
  }
  bool Fail(const std::string& what) {
    if (error_.empty()) error_ = Where(what);
    return false;
  }
  void SkipSpace() {
    while (pos_ < s_.size() && (s_[pos_] == ' ' || s_[pos_] == '\n' || s_[pos_] == '\r' || s_[pos_] == '\t')) ++pos_;
  }
  bool Eat(char c) {
    SkipSpace();
    if (pos_ < s_.size() && s_[pos_] == c) return ++pos_, true;
    return false;
  }

  bool Value(Json* out, int depth) {
    if (depth > kMaxDepth) return Fail("nesting too deep");
    SkipSpace();
    if (pos_ >= s_.size()) return Fail("unexpected end");
    const char c = s_[pos_];
    if (c == '{') return Object(out, depth);
    if (c == '[') return Array(out, depth);
    if (c == '"') return out->kind = Json::kString, String(&out->str);
    if (c == '-' || (c >= '0' && c <= '9')) return Int(out);
    return Fail(std::string("unexpected character '") + c + "'");
  }

  bool Object(Json* out, int depth) {
    out->kind = Json::kObject;
    ++pos_;  // '{'
    if (Eat('}')) return true;
    do {
      SkipSpace();
      std::string key;
      if (pos_ >= s_.size() || s_[pos_] != '"') return Fail("expected a string key");
      if (!String(&key)) return false;
      if (!Eat(':')) return Fail("expected ':'");
      Json v;
      if (!Value(&v, depth + 1)) return false;
      for (const auto& f : out->fields)
        if (f.first == key) return Fail("duplicate key \"" + key + "\"");
      out->fields.push_back({std::move(key), std::move(v)});
    } while (Eat(','));
    return Eat('}') || Fail("expected ',' or '}'");
  }

  bool Array(Json* out, int depth) {
    out->kind = Json::kArray;
    ++pos_;  // '['
    if (Eat(']')) return true;
    do {
      Json v;
      if (!Value(&v, depth + 1)) return false;
      out->items.push_back(std::move(v));
    } while (Eat(','));
    return Eat(']') || Fail("expected ',' or ']'");
  }

  bool Int(Json* out) {
    out->kind = Json::kInt;
    const bool neg = s_[pos_] == '-';
    if (neg) ++pos_;
    if (pos_ >= s_.size() || s_[pos_] < '0' || s_[pos_] > '9') return Fail("bad number");
    uint64_t v = 0;
    while (pos_ < s_.size() && s_[pos_] >= '0' && s_[pos_] <= '9') {
      const uint64_t d = static_cast<uint64_t>(s_[pos_++] - '0');
      if (v > (static_cast<uint64_t>(std::numeric_limits<int64_t>::max()) - d) / 10) return Fail("integer too large");
      v = v * 10 + d;
    }
    if (pos_ < s_.size() && (s_[pos_] == '.' || s_[pos_] == 'e' || s_[pos_] == 'E'))
      return Fail("only integers are expected in a safetensors header");
    out->num = neg ? -static_cast<int64_t>(v) : static_cast<int64_t>(v);
    return true;
  }

  static void AppendUtf8(uint32_t cp, std::string* out) {
    if (cp < 0x80) {
      out->push_back(static_cast<char>(cp));
    } else if (cp < 0x800) {
      out->push_back(static_cast<char>(0xC0 | (cp >> 6)));
      out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
    } else if (cp < 0x10000) {
      out->push_back(static_cast<char>(0xE0 | (cp >> 12)));
      out->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3F)));
      out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
    } else {
      out->push_back(static_cast<char>(0xF0 | (cp >> 18)));
      out->push_back(static_cast<char>(0x80 | ((cp >> 12) & 0x3F)));
      out->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3F)));
      out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
    }
  }

  bool Hex4(uint32_t* cp) {
    if (pos_ + 4 > s_.size()) return Fail("truncated \\u escape");
    uint32_t v = 0;
    for (int i = 0; i < 4; ++i) {
      const char h = s_[pos_++];
      v <<= 4;
      if (h >= '0' && h <= '9')
        v |= static_cast<uint32_t>(h - '0');
      else if (h >= 'a' && h <= 'f')
        v |= static_cast<uint32_t>(h - 'a' + 10);
      else if (h >= 'A' && h <= 'F')
        v |= static_cast<uint32_t>(h - 'A' + 10);
      else
        return Fail("bad \\u escape");
    }
    *cp = v;
    return true;
  }

  bool String(std::string* out) {
    ++pos_;  // opening quote
    while (pos_ < s_.size()) {
      const char c = s_[pos_++];
      if (c == '"') return true;
      if (static_cast<unsigned char>(c) < 0x20) return Fail("control character in string");
      if (c != '\\') {
        out->push_back(c);
        continue;
      }
      if (pos_ >= s_.size()) break;
      const char e = s_[pos_++];
      switch (e) {
        case '"': out->push_back('"'); break;
        case '\\': out->push_back('\\'); break;
        case '/': out->push_back('/'); break;
        case 'b': out->push_back('\b'); break;
        case 'f': out->push_back('\f'); break;
        case 'n': out->push_back('\n'); break;
        case 'r': out->push_back('\r'); break;
        case 't': out->push_back('\t'); break;
        case 'u': {
          uint32_t cp = 0;
          if (!Hex4(&cp)) return false;
          if (cp >= 0xD800 && cp < 0xDC00) {  // surrogate pair (json.dumps escapes non-ASCII)
            uint32_t lo = 0;
            if (pos_ + 2 > s_.size() || s_[pos_] != '\\' || s_[pos_ + 1] != 'u') return Fail("lone surrogate");
            pos_ += 2;
            if (!Hex4(&lo)) return false;
            if (lo < 0xDC00 || lo >= 0xE000) return Fail("bad surrogate pair");
            cp = 0x10000 + ((cp - 0xD800) << 10) + (lo - 0xDC00);
          }
          AppendUtf8(cp, out);
          break;
        }
        default: return Fail(std::string("bad escape '\\") + e + "'");
      }
    }
    return Fail("unterminated string");
  }

  const std::string& s_;
  size_t pos_ = 0;
  std::string error_;
};

const Json* Field(const Json& obj, const char* key) {
  for (const auto& f : obj.fields)
    if (f.first == key) return &f.second;
  return nullptr;
}

size_t DTypeSize(TensorDType d) { return d == TensorDType::kU8 ? 1 : 4; }

Result<TensorInfo> ParseEntry(const std::string& name, const Json& v, size_t payload_size) {
  const std::string where = "safetensors tensor \"" + name + "\": ";
  if (v.kind != Json::kObject) return MakeError(where + "entry is not an object");
  const Json* dtype = Field(v, "dtype");
  const Json* shape = Field(v, "shape");
  const Json* offsets = Field(v, "data_offsets");
  if (!dtype || dtype->kind != Json::kString) return MakeError(where + "missing string \"dtype\"");
  if (!shape || shape->kind != Json::kArray) return MakeError(where + "missing array \"shape\"");
  if (!offsets || offsets->kind != Json::kArray || offsets->items.size() != 2)
    return MakeError(where + "\"data_offsets\" must be [begin, end]");
  TensorInfo t;
  if (dtype->str == "F32")
    t.dtype = TensorDType::kF32;
  else if (dtype->str == "I32")
    t.dtype = TensorDType::kI32;
  else if (dtype->str == "U8")
    t.dtype = TensorDType::kU8;
  else
    return MakeError(where + "unsupported dtype \"" + dtype->str + "\" (expected F32, I32 or U8)");
  // Element count with overflow checks: a hostile shape must not wrap.
  uint64_t numel = 1;
  for (const Json& d : shape->items) {
    if (d.kind != Json::kInt || d.num < 0) return MakeError(where + "shape entries must be non-negative integers");
    if (d.num != 0 && numel > (uint64_t{1} << 40) / static_cast<uint64_t>(d.num))
      return MakeError(where + "shape " + "is implausibly large");
    numel *= static_cast<uint64_t>(d.num);
    t.shape.push_back(d.num);
  }
  for (const Json& o : offsets->items)
    if (o.kind != Json::kInt || o.num < 0) return MakeError(where + "data_offsets must be non-negative integers");
  const uint64_t b = static_cast<uint64_t>(offsets->items[0].num), e = static_cast<uint64_t>(offsets->items[1].num);
  if (b > e || e > payload_size)
    return MakeError(where + "data_offsets [" + std::to_string(b) + ", " + std::to_string(e) + "] outside the " +
                     std::to_string(payload_size) + "-byte payload (truncated file?)");
  if (e - b != numel * DTypeSize(t.dtype))
    return MakeError(where + "holds " + std::to_string(e - b) + " bytes but shape " + ShapeString(t.shape) + " of " +
                     DTypeName(t.dtype) + " needs " + std::to_string(numel * DTypeSize(t.dtype)));
  t.begin = static_cast<size_t>(b);
  t.end = static_cast<size_t>(e);
  return t;
}

uint32_t LoadLe32(const char* p) {
  const auto* u = reinterpret_cast<const unsigned char*>(p);
  return uint32_t{u[0]} | (uint32_t{u[1]} << 8) | (uint32_t{u[2]} << 16) | (uint32_t{u[3]} << 24);
}

template <class T>
Result<std::vector<T>> Copy(const SafeTensors& st, const std::string& name, TensorDType want) {
  const TensorInfo* t = st.Find(name);
  if (!t) return MakeError("tensor \"" + name + "\" is missing");
  if (t->dtype != want)
    return MakeError("tensor \"" + name + "\" is " + DTypeName(t->dtype) + ", expected " + DTypeName(want));
  const char* p = st.payload.data() + t->begin;
  std::vector<T> out(static_cast<size_t>(t->numel()));
  if constexpr (sizeof(T) == 1) {
    std::memcpy(out.data(), p, out.size());
  } else {
    for (size_t i = 0; i < out.size(); ++i) {
      const uint32_t u = LoadLe32(p + 4 * i);  // byte-order independent
      std::memcpy(&out[i], &u, 4);
    }
  }
  return out;
}

}  // namespace

int64_t TensorInfo::numel() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

const char* DTypeName(TensorDType dtype) {
  switch (dtype) {
    case TensorDType::kF32: return "F32";
    case TensorDType::kI32: return "I32";
    case TensorDType::kU8: return "U8";
  }
  return "?";
}

std::string ShapeString(const std::vector<int64_t>& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + "]";
}

const TensorInfo* SafeTensors::Find(const std::string& name) const {
  const auto it = tensors.find(name);
  return it == tensors.end() ? nullptr : &it->second;
}

Result<std::vector<float>> SafeTensors::Floats(const std::string& name) const {
  return Copy<float>(*this, name, TensorDType::kF32);
}
Result<std::vector<int32_t>> SafeTensors::Ints(const std::string& name) const {
  return Copy<int32_t>(*this, name, TensorDType::kI32);
}
Result<std::vector<uint8_t>> SafeTensors::Bytes(const std::string& name) const {
  return Copy<uint8_t>(*this, name, TensorDType::kU8);
}

Result<SafeTensors> ParseSafeTensors(std::string bytes) {
  if (bytes.size() < 8)
    return MakeError("safetensors: file is " + std::to_string(bytes.size()) +
                     " bytes, shorter than the 8-byte header length");
  uint64_t n = 0;
  for (int i = 7; i >= 0; --i) n = (n << 8) | static_cast<unsigned char>(bytes[i]);
  if (n > bytes.size() - 8)
    return MakeError("safetensors: header length " + std::to_string(n) + " exceeds the " +
                     std::to_string(bytes.size() - 8) + " bytes after it (truncated or not a safetensors file)");
  auto json = JsonParser(bytes.substr(8, static_cast<size_t>(n))).ParseDocument();
  if (!json.ok()) return MakeError(json.error());
  if (json->kind != Json::kObject) return MakeError("safetensors header: top level is not an object");
  SafeTensors st;
  const size_t payload_size = bytes.size() - 8 - static_cast<size_t>(n);
  for (const auto& [name, v] : json->fields) {
    if (name == "__metadata__") {
      if (v.kind != Json::kObject) return MakeError("safetensors header: __metadata__ is not an object");
      for (const auto& [k, s] : v.fields) {
        if (s.kind != Json::kString)
          return MakeError("safetensors header: __metadata__ value \"" + k + "\" is not a string");
        st.metadata[k] = s.str;
      }
      continue;
    }
    auto t = ParseEntry(name, v, payload_size);
    if (!t.ok()) return MakeError(t.error());
    st.tensors.emplace(name, std::move(*t));
  }
  bytes.erase(0, 8 + static_cast<size_t>(n));
  st.payload = std::move(bytes);
  return st;
}

Result<SafeTensors> ReadSafeTensors(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return MakeError("cannot open " + path);
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  if (size < 0) return MakeError("cannot size " + path);
  in.seekg(0, std::ios::beg);
  std::string bytes(static_cast<size_t>(size), '\0');
  if (!in.read(bytes.data(), size)) return MakeError("error reading " + path);
  auto st = ParseSafeTensors(std::move(bytes));
  if (!st.ok()) return MakeError(path + ": " + st.error());
  return st;
}

}  // namespace cairn
