#pragma once
// Squared L2 distance of two float vectors on AVX2 + FMA, for the HNSW
// index's distance (hnswlib picks its SIMD at compile time, and the build
// targets plain x86-64, where that is SSE). Call only when
// nn::GemmAvx2Available(); l2_avx2.cpp is the one file of the index built
// for AVX2.
#include <cstddef>

namespace cairn {

// hnswlib's DISTFUNC signature: a and b point at `*dim` floats, dim a
// multiple of 8.
float L2SqrAvx2(const void* a, const void* b, const void* dim);

}  // namespace cairn
