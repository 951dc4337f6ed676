#include "camera/vocabulary.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>

#include "common/crc32.h"
#include "common/parallel.h"
#include "learned/safetensors.h"

namespace cairn {

namespace {

CAIRN_POPCNT_CLONES int Nearest(const std::vector<OrbDescriptor>& words, const OrbDescriptor& d, int* distance = nullptr) {
  int best = 0, best_d = 257;
  for (size_t w = 0; w < words.size(); ++w) {
    const int h = Hamming(words[w], d);
    if (h < best_d) {
      best_d = h;
      best = static_cast<int>(w);
    }
  }
  if (distance) *distance = best_d;
  return best;
}

uint32_t Fingerprint(const std::vector<OrbDescriptor>& words, const std::vector<float>& idf) {
  std::string bytes(words.size() * sizeof(OrbDescriptor) + idf.size() * sizeof(float), '\0');
  std::memcpy(bytes.data(), words.data(), words.size() * sizeof(OrbDescriptor));
  std::memcpy(bytes.data() + words.size() * sizeof(OrbDescriptor), idf.data(), idf.size() * sizeof(float));
  return Crc32(bytes);
}

}  // namespace

Result<Vocabulary> TrainVocabulary(const std::vector<std::vector<OrbDescriptor>>& images,
                                   const VocabularyTrainConfig& config, const TrainProgress& progress) {
  if (config.words < 2 || static_cast<size_t>(config.words) > kMaxSparseDim)
    return Error{"vocabulary: words must be 2 to " + std::to_string(kMaxSparseDim) + " (bags store 16-bit word ids)"};
  size_t total = 0;
  for (const auto& im : images) total += im.size();
  if (total < static_cast<size_t>(config.words) * 4)
    return Error{"vocabulary: " + std::to_string(total) + " descriptors are too few for " +
                 std::to_string(config.words) + " words (need 4 per word); give more training images"};
  // An even sample across images: no single image dominates the clusters.
  std::vector<OrbDescriptor> data;
  const double keep = std::min(1.0, static_cast<double>(config.max_descriptors) / total);
  double acc = 0;
  for (const auto& im : images)
    for (const auto& d : im)
      if ((acc += keep) >= 1.0) {
        acc -= 1.0;
        data.push_back(d);
      }

  // k-means++ seeding under Hamming distance.
  std::mt19937_64 rng(config.seed);
  std::vector<OrbDescriptor> words;
  words.push_back(data[std::uniform_int_distribution<size_t>(0, data.size() - 1)(rng)]);
  std::vector<int> dist(data.size(), 257);
  while (words.size() < static_cast<size_t>(config.words)) {
    const OrbDescriptor& last = words.back();
    double sum = 0;
    for (size_t i = 0; i < data.size(); ++i) {
      dist[i] = std::min(dist[i], Hamming(data[i], last));
      sum += static_cast<double>(dist[i]) * dist[i];
    }
    if (sum == 0) break;  // fewer distinct descriptors than words
    double r = std::uniform_real_distribution<double>(0, sum)(rng);
    size_t pick = 0;
    for (; pick + 1 < data.size(); ++pick)
      if ((r -= static_cast<double>(dist[pick]) * dist[pick]) <= 0) break;
    words.push_back(data[pick]);
  }

  // k-majority: each word becomes the bitwise majority of its members.
  std::vector<int> assign(data.size(), -1);
  for (int it = 0; it < config.iterations; ++it) {
    std::vector<int> next(data.size());
    ParallelFor(data.size(), config.threads, [&](size_t i) { next[i] = Nearest(words, data[i]); });
    size_t moved = 0;
    for (size_t i = 0; i < data.size(); ++i) moved += next[i] != assign[i];
    assign = std::move(next);
    std::vector<std::array<int, 256>> ones(words.size());
    std::vector<int> members(words.size(), 0);
    for (auto& o : ones) o.fill(0);
    for (size_t i = 0; i < data.size(); ++i) {
      auto& o = ones[assign[i]];
      ++members[assign[i]];
      for (int b = 0; b < 256; ++b) o[b] += (data[i][b >> 6] >> (b & 63)) & 1;
    }
    for (size_t w = 0; w < words.size(); ++w) {
      if (members[w] == 0) {  // an empty word restarts at a random descriptor
        words[w] = data[std::uniform_int_distribution<size_t>(0, data.size() - 1)(rng)];
        continue;
      }
      OrbDescriptor d{};
      for (int b = 0; b < 256; ++b)
        if (2 * ones[w][b] > members[w]) d[b >> 6] |= uint64_t{1} << (b & 63);
      words[w] = d;
    }
    const double frac = static_cast<double>(moved) / data.size();
    if (progress) progress(it + 1, config.iterations, frac);
    if (frac < 0.002) break;
  }

  // IDF over images: a word in every image tells nothing about the place.
  Vocabulary v;
  v.words = std::move(words);
  std::vector<int> df(v.words.size(), 0);
  std::vector<std::vector<int>> image_words(images.size());
  ParallelFor(images.size(), config.threads, [&](size_t i) {
    std::vector<int> w = AssignWords(v, images[i]);
    std::sort(w.begin(), w.end());
    w.erase(std::unique(w.begin(), w.end()), w.end());
    image_words[i] = std::move(w);
  });
  for (const auto& w : image_words)
    for (int x : w) ++df[x];
  v.idf.resize(v.words.size());
  const double n = static_cast<double>(images.size());
  for (size_t w = 0; w < v.words.size(); ++w) v.idf[w] = static_cast<float>(std::log((n + 1) / (df[w] + 1)));
  v.fingerprint = Fingerprint(v.words, v.idf);
  return v;
}

std::vector<int> AssignWords(const Vocabulary& v, const std::vector<OrbDescriptor>& descriptors) {
  std::vector<int> out(descriptors.size());
  for (size_t i = 0; i < descriptors.size(); ++i) out[i] = Nearest(v.words, descriptors[i]);
  return out;
}

SparseVector BagOfWords(const Vocabulary& v, const std::vector<OrbDescriptor>& descriptors) {
  std::vector<int> words = AssignWords(v, descriptors);
  std::sort(words.begin(), words.end());
  SparseVector bow;
  double norm2 = 0;
  for (size_t i = 0; i < words.size();) {
    size_t j = i;
    while (j < words.size() && words[j] == words[i]) ++j;
    const float w = static_cast<float>(j - i) * v.idf[static_cast<size_t>(words[i])];
    if (w > 0.f) {  // a word every training image has weighs nothing
      bow.index.push_back(static_cast<uint32_t>(words[i]));
      bow.value.push_back(w);
      norm2 += static_cast<double>(w) * w;
    }
    i = j;
  }
  if (norm2 > 0) {
    const float s = static_cast<float>(1.0 / std::sqrt(norm2));
    for (float& x : bow.value) x *= s;
  }
  return bow;
}

Status SaveVocabulary(const Vocabulary& v, const std::string& path) {
  const size_t wb = v.words.size() * sizeof(OrbDescriptor), ib = v.idf.size() * sizeof(float);
  std::string trained = v.trained_on;
  for (char& c : trained)
    if (c == '"' || c == '\\' || static_cast<unsigned char>(c) < 0x20) c = ' ';
  std::ostringstream h;
  h << "{\"words\":{\"dtype\":\"U8\",\"shape\":[" << v.words.size() << ",32],\"data_offsets\":[0," << wb << "]},"
    << "\"idf\":{\"dtype\":\"F32\",\"shape\":[" << v.idf.size() << "],\"data_offsets\":[" << wb << "," << wb + ib
    << "]},\"__metadata__\":{\"format\":\"cairn-vocab-1\",\"descriptor\":\"orb-256\",\"trained_on\":\"" << trained
    << "\"}}";
  std::string header = h.str();
  while (header.size() % 8) header += ' ';
  std::string out(8, '\0');
  const uint64_t len = header.size();
  std::memcpy(out.data(), &len, 8);
  out += header;
  out.append(reinterpret_cast<const char*>(v.words.data()), wb);
  out.append(reinterpret_cast<const char*>(v.idf.data()), ib);
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f.write(out.data(), static_cast<std::streamsize>(out.size())) || !f.flush())
    return Error{"vocabulary: cannot write " + path};
  return Status::Ok();
}

Result<Vocabulary> LoadVocabulary(const std::string& path) {
  auto st = ReadSafeTensors(path);
  if (!st.ok()) return Error{"vocabulary " + path + ": " + st.error()};
  auto fmt = st->metadata.find("format");
  if (fmt == st->metadata.end() || fmt->second != "cairn-vocab-1")
    return Error{"vocabulary " + path + ": not a cairn-vocab-1 file (train one with cairn-vocab)"};
  auto words = st->Bytes("words");
  auto idf = st->Floats("idf");
  if (!words.ok()) return Error{"vocabulary " + path + ": " + words.error()};
  if (!idf.ok()) return Error{"vocabulary " + path + ": " + idf.error()};
  if (words->size() != idf->size() * sizeof(OrbDescriptor) || idf->empty())
    return Error{"vocabulary " + path + ": words and idf disagree in count"};
  if (idf->size() > kMaxSparseDim)
    return Error{"vocabulary " + path + ": " + std::to_string(idf->size()) + " words, over the " +
                 std::to_string(kMaxSparseDim) + " bags can name"};
  Vocabulary v;
  v.words.resize(idf->size());
  std::memcpy(v.words.data(), words->data(), words->size());
  v.idf = std::move(*idf);
  for (float x : v.idf)
    if (!std::isfinite(x) || x < 0) return Error{"vocabulary " + path + ": idf must be finite and >= 0"};
  if (auto t = st->metadata.find("trained_on"); t != st->metadata.end()) v.trained_on = t->second;
  v.fingerprint = Fingerprint(v.words, v.idf);
  return v;
}

}  // namespace cairn
