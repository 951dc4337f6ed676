#pragma once
// A visual vocabulary for image retrieval: ORB descriptors clustered by
// k-majority (k-means under Hamming distance), with IDF weights from the
// training images. An image is described by its TF-IDF bag of words, L2
// normalised and sparse (an image has ~1,000 of the vocabulary's words), so
// that the squared L2 distance of two images is 2 - 2 cos.
#include <Eigen/Core>
#include <functional>
#include <string>
#include <vector>

#include "camera/camera.h"
#include "common/result.h"
#include "index/sparse_vector.h"

namespace cairn {

struct Vocabulary {
  std::vector<OrbDescriptor> words;
  std::vector<float> idf;  // one per word
  std::string trained_on;  // provenance, saved in the file's metadata
  uint32_t fingerprint = 0;  // CRC of words and weights: descriptors made with other words are stale
  size_t size() const { return words.size(); }
};

struct VocabularyTrainConfig {
  int words = 1024;
  int iterations = 12;
  size_t max_descriptors = 300000;  // sampled evenly from the images
  uint64_t seed = 1;
  int threads = 2;
};

using TrainProgress = std::function<void(int iteration, int total, double moved_fraction)>;

// images: the descriptors of each training image (IDF counts images).
Result<Vocabulary> TrainVocabulary(const std::vector<std::vector<OrbDescriptor>>& images,
                                   const VocabularyTrainConfig& config = {}, const TrainProgress& progress = {});

// Nearest word of each descriptor (brute force on POPCNT: 1,500 x 4,096
// Hamming distances take a few milliseconds).
std::vector<int> AssignWords(const Vocabulary& vocabulary, const std::vector<OrbDescriptor>& descriptors);
// TF-IDF bag of words, unit length (empty when there are no descriptors).
SparseVector BagOfWords(const Vocabulary& vocabulary, const std::vector<OrbDescriptor>& descriptors);

// safetensors: "words" U8 [K, 32], "idf" F32 [K], metadata format
// "cairn-vocab-1" and trained_on.
Status SaveVocabulary(const Vocabulary& vocabulary, const std::string& path);
Result<Vocabulary> LoadVocabulary(const std::string& path);

}  // namespace cairn
