#include "mrf3d/garment/staged_weighted_distance.h"

#include <algorithm>
#include <bit>
#include <cstdlib>
#include <cstring>
#include <string>

#include "mrf3d/garment/hamming_distance.h"
#include "mrf3d/util/error.h"

#if defined(__x86_64__)
#include <immintrin.h>
#endif

namespace mrf3d {

namespace {

constexpr int kColumns = 256;  // cell columns of the 16 × 16 × 16 layout
constexpr int kPairs = kColumns / 2;
constexpr int kShifts = 16;
constexpr int kChunk = 16;  // active pairs between two bound tests

bool takes_layout(const GarmentCodeLayout& l) { return l.sectors == 16 && l.bits_per_sector() == kColumns; }

std::uint32_t rotr16(std::uint32_t x, int s) { return s == 0 ? x : ((x >> s) | (x << (16 - s))) & 0xffffu; }

std::uint32_t load_pair(const std::uint16_t* a_cm, int p) {
  std::uint32_t v;
  std::memcpy(&v, a_cm + 2 * p, sizeof v);
  return v;
}

// The end of both kernels once every chunk is counted: ŝ from the plain distances, Q(ŝ) = the active pairs' Q(ŝ)
// plus the other columns' exact share (total less the active pairs' bound).
int finish(const std::uint64_t* a, const std::uint64_t* b2, const int* q_active, int bound_active, int total, int lim,
           int* arg, int* q, int* d) {
  hamming_all_shifts(a, b2, GarmentCodeLayout{}, d);
  const int best = static_cast<int>(std::min_element(d, d + kShifts) - d);
  const int qbest = q_active[best] + total - bound_active;
  if (qbest > lim) {
    *arg = -1;
    return -1;
  }
  *arg = best;
  *q = qbest;
  return d[best];
}

// The reference: every active pair of every shift, then the decision (no early out: the result is the same).
int staged_weighted_portable(const std::uint16_t* a_cm, const std::uint64_t* a, const std::uint64_t* b2,
                             const std::uint8_t* pa, const StagedWeightedQuery* qf, int total, int lim, int* arg,
                             int* q, int* d) {
  int q_active[kShifts] = {}, bound_active = 0;
  for (int i = 0; i < qf->pairs; ++i) {
    const int p = qf->pair[i], k = i / kChunk, t = i % kChunk;
    const std::uint32_t av = load_pair(a_cm, p), w = qf->weights[i];
    for (int s = 0; s < kShifts; ++s) {
      const std::uint32_t x = av ^ qf->rotations[i * kShifts + s];
      q_active[s] += static_cast<int>(w & 0xffffu) * std::popcount(x & 0xffffu) +
                     static_cast<int>(w >> 16) * std::popcount(x >> 16);
    }
    for (int h = 0; h < 2; ++h)
      bound_active += qf->weight_bytes[k][2 * t + h] *
                      std::abs(static_cast<int>(pa[2 * p + h]) - static_cast<int>(qf->profile[k][2 * t + h]));
  }
  return finish(a, b2, q_active, bound_active, total, lim, arg, q, d);
}

#if defined(__x86_64__)
__attribute__((target("avx2"), always_inline)) inline int lane_sum256(__m256i v) {
  __m128i x = _mm_add_epi32(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
  x = _mm_add_epi32(x, _mm_shuffle_epi32(x, 0x4e));
  x = _mm_add_epi32(x, _mm_shuffle_epi32(x, 0xb1));
  return _mm_cvtsi128_si32(x);
}

// One pair of columns of a against its 16 turned copies in b: the two columns' mismatch counts of every shift in the
// 16-bit halves of lane s (VPOPCNTW), times the pair's weights and added to acc (VPDPWSSD).
__attribute__((target("avx512f,avx512bw,avx512bitalg,avx512vnni"), always_inline)) inline __m512i add_pair(
    __m512i acc, std::uint32_t av, const std::uint32_t* b, std::uint32_t w) {
  const __m512i c =
      _mm512_popcnt_epi16(_mm512_xor_si512(_mm512_set1_epi32(static_cast<int>(av)), _mm512_loadu_si512(b)));
  return _mm512_dpwssd_epi32(acc, c, _mm512_set1_epi32(static_cast<int>(w)));
}

// Lane s of every vector is shift s; four accumulators break the dependency chain. After each chunk its pairs'
// profile bound is added to `done` (a's profile pair-words gathered by two VPERMT2W and a blend, |Δ| bytes times the
// weights by VPDPBUSD) and reduced only at the test, so a code out after one chunk pays one small lane sum.
__attribute__((target("avx512f,avx512bw,avx512vl,avx512bitalg,avx512vnni,avx2"))) int staged_weighted_avx512(
    const std::uint16_t* a_cm, const std::uint64_t* a, const std::uint64_t* b2, const std::uint8_t* pa,
    const StagedWeightedQuery* qf, int total, int lim, int* arg, int* q, int* d) {
  const __m512i pw0 = _mm512_loadu_si512(pa), pw1 = _mm512_loadu_si512(pa + 64);
  const __m512i pw2 = _mm512_loadu_si512(pa + 128), pw3 = _mm512_loadu_si512(pa + 192);
  __m512i acc0 = _mm512_setzero_si512(), acc1 = acc0, acc2 = acc0, acc3 = acc0;
  __m256i done = _mm256_setzero_si256();
  const int open_base = lim - total, chunks = qf->pairs / kChunk;
  for (int k = 0; k < chunks; ++k) {
    const std::uint8_t* pi = qf->pair + kChunk * k;
    const std::uint32_t* rot = qf->rotations + kChunk * kShifts * k;
    const std::uint32_t* w = qf->weights + kChunk * k;
#pragma GCC unroll 4
    for (int t = 0; t < kChunk; t += 4) {
      acc0 = add_pair(acc0, load_pair(a_cm, pi[t]), rot + kShifts * t, w[t]);
      acc1 = add_pair(acc1, load_pair(a_cm, pi[t + 1]), rot + kShifts * (t + 1), w[t + 1]);
      acc2 = add_pair(acc2, load_pair(a_cm, pi[t + 2]), rot + kShifts * (t + 2), w[t + 2]);
      acc3 = add_pair(acc3, load_pair(a_cm, pi[t + 3]), rot + kShifts * (t + 3), w[t + 3]);
    }
    const __m512i idx = _mm512_load_si512(qf->gather[k]);
    const __m512i words = _mm512_mask_blend_epi16(qf->high[k], _mm512_permutex2var_epi16(pw0, idx, pw1),
                                                  _mm512_permutex2var_epi16(pw2, idx, pw3));
    const __m256i x = _mm512_maskz_extracti64x4_epi64(0xff, words, 0);
    const __m256i y = _mm256_load_si256(reinterpret_cast<const __m256i*>(qf->profile[k]));
    done = _mm256_dpbusd_epi32(done, _mm256_or_si256(_mm256_subs_epu8(x, y), _mm256_subs_epu8(y, x)),
                               _mm256_load_si256(reinterpret_cast<const __m256i*>(qf->weight_bytes[k])));
    if (k + 1 < chunks) {
      const __m512i sum = _mm512_add_epi32(_mm512_add_epi32(acc0, acc1), _mm512_add_epi32(acc2, acc3));
      if (_mm512_cmple_epi32_mask(sum, _mm512_set1_epi32(open_base + lane_sum256(done))) == 0) {
        *arg = -1;
        return -1;
      }
    }
  }
  alignas(64) int q_active[kShifts];
  _mm512_store_si512(q_active, _mm512_add_epi32(_mm512_add_epi32(acc0, acc1), _mm512_add_epi32(acc2, acc3)));
  return finish(a, b2, q_active, lane_sum256(done), total, lim, arg, q, d);
}
#endif

// out[i·16 + s] = rotr16 of columns 2p and 2p + 1 by s (low, high 16 bits), p = list[i], for i < n.
void rotate_pairs_portable(const std::uint16_t* columns, const std::uint8_t* list, int n, std::uint32_t* out) {
  for (int i = 0; i < n; ++i)
    for (int s = 0; s < kShifts; ++s)
      out[i * kShifts + s] = rotr16(columns[2 * list[i]], s) | (rotr16(columns[2 * list[i] + 1], s) << 16);
}

#if defined(__x86_64__)
// The 16 rotations of a pair in one vector: 16-bit variable shifts right by s and left by 16 − s (VPSRLVW, VPSLLVW;
// a count of 16 gives 0).
__attribute__((target("avx512f,avx512bw"))) void rotate_pairs_avx512(const std::uint16_t* columns,
                                                                     const std::uint8_t* list, int n,
                                                                     std::uint32_t* out) {
  const __m512i right = _mm512_set_epi16(15, 15, 14, 14, 13, 13, 12, 12, 11, 11, 10, 10, 9, 9, 8, 8, 7, 7, 6, 6, 5, 5,
                                         4, 4, 3, 3, 2, 2, 1, 1, 0, 0);
  const __m512i left = _mm512_sub_epi16(_mm512_set1_epi16(16), right);
  for (int i = 0; i < n; ++i) {
    std::uint32_t pair;
    std::memcpy(&pair, columns + 2 * list[i], sizeof pair);
    const __m512i v = _mm512_set1_epi32(static_cast<int>(pair));
    _mm512_storeu_si512(out + kShifts * i, _mm512_or_si512(_mm512_srlv_epi16(v, right), _mm512_sllv_epi16(v, left)));
  }
}
#endif

// What the CPU offers this file's kernels, read once; MRF3D_HAMMING_ISA caps it as it caps hamming_distance's.
struct Features {
  bool forms = false;      // AVX-512 F + BW: the query forms (rotations, buckets, chunk tables)
  bool vbmi2 = false;      // and VBMI2: the pair order by VPCOMPRESSB
  bool transpose = false;  // and VBMI + GFNI: to_column_major
  bool kernel = false;     // and VL + BITALG + VNNI: the staged weighted kernel
  Features() {
#if defined(__x86_64__)
    __builtin_cpu_init();
    if (hamming_isa_cap() < 3) return;
    forms = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw");
    vbmi2 = forms && __builtin_cpu_supports("avx512vbmi2");
    transpose = forms && __builtin_cpu_supports("avx512vbmi") && __builtin_cpu_supports("gfni");
    kernel = forms && __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512bitalg") &&
             __builtin_cpu_supports("avx512vnni");
#endif
  }
};

const Features& features() {
  static const Features f;
  return f;
}

void rotate_pairs(const std::uint16_t* columns, const std::uint8_t* list, int n, std::uint32_t* out) {
#if defined(__x86_64__)
  if (features().forms) return rotate_pairs_avx512(columns, list, n, out);
#endif
  rotate_pairs_portable(columns, list, n, out);
}

// 0, 1, …, 127: every pair.
struct AllPairs {
  std::uint8_t p[kPairs];
  constexpr AllPairs() : p() {
    for (int i = 0; i < kPairs; ++i) p[i] = static_cast<std::uint8_t>(i);
  }
};
constexpr AllPairs kAllPairs;

constexpr int kBuckets = 16;  // potential levels of the active pairs' order (64 measured no better)

// bucket[p] = kBuckets − 1 − min(kBuckets − 1, potential / 128) with potential = Σ_{j = 2p, 2p + 1} wq[j]·min(pb[j],
// 16 − pb[j]) (≤ 2·127·8), or kBuckets when it is 0: then neither column can exceed its bound (b's column empty or
// full) or has weight.
void pair_buckets_portable(const std::uint8_t* pb, const std::uint8_t* wq, std::uint8_t* bucket) {
  for (int p = 0; p < kPairs; ++p) {
    const int j = 2 * p;
    const int potential =
        wq[j] * std::min<int>(pb[j], 16 - pb[j]) + wq[j + 1] * std::min<int>(pb[j + 1], 16 - pb[j + 1]);
    bucket[p] =
        static_cast<std::uint8_t>(potential == 0 ? kBuckets : kBuckets - 1 - std::min(kBuckets - 1, potential / 128));
  }
}

// The per-chunk tables of a StagedWeightedQuery whose pair list is set (active real pairs, then padding).
void chunk_tables_portable(const std::uint8_t* pb, const std::uint8_t* wq, int active, StagedWeightedQuery* out) {
  std::memset(out->high, 0, sizeof out->high);
  std::memset(out->gather, 0, sizeof out->gather);  // (lanes 16 … 31 are read by the permute, then dropped)
  for (int i = 0; i < out->pairs; ++i) {
    const int p = out->pair[i], k = i / kChunk, t = i % kChunk;
    const bool real = i < active;
    const std::uint8_t w0 = real ? wq[2 * p] : 0, w1 = real ? wq[2 * p + 1] : 0;
    out->weights[i] = w0 | (static_cast<std::uint32_t>(w1) << 16);
    out->gather[k][t] = static_cast<std::uint16_t>(p & 63);
    out->high[k] |= static_cast<std::uint32_t>(p >= 64) << t;
    out->profile[k][2 * t] = pb[2 * p];
    out->profile[k][2 * t + 1] = pb[2 * p + 1];
    out->weight_bytes[k][2 * t] = w0;
    out->weight_bytes[k][2 * t + 1] = w1;
  }
}

#if defined(__x86_64__)
// The same with AVX-512 BW: the potentials by VPMADDUBSW (adjacent byte pairs), the tables by gathering pair-words
// with two VPERMT2W and a blend per chunk (the scalar loops took 15 % of a small database's weighted search).
__attribute__((target("avx512f,avx512bw"))) void pair_buckets_avx512(const std::uint8_t* pb, const std::uint8_t* wq,
                                                                     std::uint8_t* bucket) {
  for (int g = 0; g < 4; ++g) {
    const __m512i x = _mm512_loadu_si512(pb + 64 * g);
    const __m512i m = _mm512_min_epu8(x, _mm512_sub_epi8(_mm512_set1_epi8(16), x));
    const __m512i potential = _mm512_maddubs_epi16(m, _mm512_loadu_si512(wq + 64 * g));  // ≤ 2032: no saturation
    const __m512i level =
        _mm512_sub_epi16(_mm512_set1_epi16(kBuckets - 1),
                         _mm512_min_epu16(_mm512_srli_epi16(potential, 7), _mm512_set1_epi16(kBuckets - 1)));
    const __m512i b = _mm512_mask_blend_epi16(_mm512_cmpeq_epi16_mask(potential, _mm512_setzero_si512()), level,
                                              _mm512_set1_epi16(kBuckets));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(bucket + 32 * g), _mm512_maskz_cvtepi16_epi8(0xffffffffu, b));
  }
}

__attribute__((target("avx512f,avx512bw,avx2"))) void chunk_tables_avx512(const std::uint8_t* pb,
                                                                          const std::uint8_t* wq, int active,
                                                                          StagedWeightedQuery* out) {
  const __m512i b0 = _mm512_loadu_si512(pb), b1 = _mm512_loadu_si512(pb + 64), b2 = _mm512_loadu_si512(pb + 128),
                b3 = _mm512_loadu_si512(pb + 192);
  const __m512i w0 = _mm512_loadu_si512(wq), w1 = _mm512_loadu_si512(wq + 64), w2 = _mm512_loadu_si512(wq + 128),
                w3 = _mm512_loadu_si512(wq + 192);
  for (int k = 0; k < out->pairs / kChunk; ++k) {
    const __m512i idx = _mm512_cvtepu8_epi16(
        _mm256_zextsi128_si256(_mm_loadu_si128(reinterpret_cast<const __m128i*>(out->pair + kChunk * k))));
    const __mmask32 high = _mm512_cmpge_epu16_mask(idx, _mm512_set1_epi16(64));
    const __m512i low6 = _mm512_and_si512(idx, _mm512_set1_epi16(63));
    const int real = std::clamp(active - kChunk * k, 0, kChunk);  // pairs of this chunk that are not padding
    const __mmask32 keep = static_cast<__mmask32>((std::uint64_t{1} << (2 * real)) - 1);  // their two bytes each
    const __m512i pw =
        _mm512_mask_blend_epi16(high, _mm512_permutex2var_epi16(b0, low6, b1), _mm512_permutex2var_epi16(b2, low6, b3));
    const __m512i ww = _mm512_maskz_mov_epi8(static_cast<__mmask64>(keep),
                                             _mm512_mask_blend_epi16(high, _mm512_permutex2var_epi16(w0, low6, w1),
                                                                     _mm512_permutex2var_epi16(w2, low6, w3)));
    const __m256i pw256 = _mm512_maskz_extracti64x4_epi64(0xff, pw, 0),
                  ww256 = _mm512_maskz_extracti64x4_epi64(0xff, ww, 0);
    _mm256_store_si256(reinterpret_cast<__m256i*>(out->profile[k]), pw256);
    _mm256_store_si256(reinterpret_cast<__m256i*>(out->weight_bytes[k]), ww256);
    _mm512_store_si512(out->gather[k], _mm512_maskz_mov_epi16(0xffff, low6));
    out->high[k] = high & 0xffffu;
    _mm512_storeu_si512(out->weights + kChunk * k, _mm512_cvtepu8_epi16(ww256));
  }
}
#endif

void pair_buckets(const std::uint8_t* pb, const std::uint8_t* wq, std::uint8_t* bucket) {
#if defined(__x86_64__)
  if (features().forms) return pair_buckets_avx512(pb, wq, bucket);
#endif
  pair_buckets_portable(pb, wq, bucket);
}

void chunk_tables(const std::uint8_t* pb, const std::uint8_t* wq, int active, StagedWeightedQuery* out) {
#if defined(__x86_64__)
  if (features().forms) return chunk_tables_avx512(pb, wq, active, out);
#endif
  chunk_tables_portable(pb, wq, active, out);
}

// The active pairs by bucket (stable: ties in pair order) into pair[]; returns how many. Portable: a counting sort
// without branches (the inactive pairs, bucket kBuckets, land after the active ones).
int sort_pairs_portable(const std::uint8_t* bucket, std::uint8_t* pair) {
  int count[kBuckets + 2] = {};
  for (int p = 0; p < kPairs; ++p) ++count[bucket[p] + 1];
  for (int b = 0; b <= kBuckets; ++b) count[b + 1] += count[b];
  const int active = count[kBuckets];
  for (int p = 0; p < kPairs; ++p) pair[count[bucket[p]]++] = static_cast<std::uint8_t>(p);
  return active;
}

#if defined(__x86_64__)
// AVX-512 VBMI2: per bucket, the pairs in it compressed out of 0 … 127 (VPCOMPRESSB); the scalar sort took ~10 % of
// a small database's weighted search.
__attribute__((target("avx512f,avx512bw,avx512vbmi2,popcnt"))) int sort_pairs_avx512(const std::uint8_t* bucket,
                                                                                     std::uint8_t* pair) {
  alignas(64) std::uint8_t iota[kPairs];
  for (int p = 0; p < kPairs; ++p) iota[p] = static_cast<std::uint8_t>(p);
  const __m512i b0 = _mm512_loadu_si512(bucket), b1 = _mm512_loadu_si512(bucket + 64);
  const __m512i i0 = _mm512_load_si512(iota), i1 = _mm512_load_si512(iota + 64);
  int n = 0;
  for (int level = 0; level < kBuckets; ++level) {
    const __m512i l = _mm512_set1_epi8(static_cast<char>(level));
    const __mmask64 m0 = _mm512_cmpeq_epi8_mask(b0, l), m1 = _mm512_cmpeq_epi8_mask(b1, l);
    _mm512_mask_compressstoreu_epi8(pair + n, m0, i0);
    n += std::popcount(m0);
    _mm512_mask_compressstoreu_epi8(pair + n, m1, i1);
    n += std::popcount(m1);
  }
  return n;
}
#endif

int sort_pairs(const std::uint8_t* bucket, std::uint8_t* pair) {
#if defined(__x86_64__)
  if (features().vbmi2) return sort_pairs_avx512(bucket, pair);
#endif
  return sort_pairs_portable(bucket, pair);
}

StagedWeightedKernel vector_kernel() {
#if defined(__x86_64__)
  if (features().kernel) return staged_weighted_avx512;
#endif
  return nullptr;
}

#if defined(__x86_64__)
// to_column_major with AVX-512 VBMI + GFNI, 32 columns (bytes 4m … 4m + 3 of every sector) per output vector m:
// four VPERMT2B gather those 64 bytes, grouped as qwords of 8 sectors' byte k (sectors in reverse, for the next
// step); GF2P8AFFINEQB against the bytes 1 << i turns each qword's 8 × 8 bit matrix (its byte i: bit i of the 8
// sectors' byte, that is column 8k + i); a VPSHUFB interleaves the two 8-sector halves into 16-bit columns. (The
// scalar byte transpose and PMOVMSKB took 0.15–0.4 µs a query, up to 16 % of a small database's weighted search.)
struct TransposeTables {
  alignas(64) std::uint8_t gather[8][4][64];  // per output m and code quarter u (sectors 4u … 4u + 3): byte indices
  std::uint64_t lanes[4];                     // per quarter: the output bytes it fills
  alignas(64) std::uint8_t interleave[64];    // output byte 16r + 2i + h ← 16r + 8h + i
  TransposeTables() : gather(), lanes(), interleave() {
    for (int m = 0; m < 8; ++m)
      for (int o = 0; o < 64; ++o) {
        const int r = o / 16, h = (o / 8) % 2, mm = o % 8, f = 8 * h + 7 - mm, k = 4 * m + r, u = f / 4;
        gather[m][u][o] = static_cast<std::uint8_t>(32 * f + k - 128 * u);
        if (m == 0) lanes[u] |= std::uint64_t{1} << o;
      }
    for (int o = 0; o < 64; ++o) {
      const int i = (o % 16) / 2, h = o % 2;
      interleave[o] = static_cast<std::uint8_t>(8 * h + i);  // (VPSHUFB indexes within the 16-byte lane)
    }
  }
};

__attribute__((target("avx512f,avx512bw,avx512vbmi,gfni"))) void transpose_gfni(const std::uint64_t* code,
                                                                                std::uint16_t* out) {
  static const TransposeTables t;
  const auto* bytes = reinterpret_cast<const std::uint8_t*>(code);
  __m512i z[8];
  for (int i = 0; i < 8; ++i) z[i] = _mm512_loadu_si512(bytes + 64 * i);
  const __m512i select = _mm512_set1_epi64(0x8040201008040201ll);  // byte i = 1 << i
  const __m512i interleave = _mm512_load_si512(t.interleave);
  for (int m = 0; m < 8; ++m) {
    __m512i x = _mm512_setzero_si512();
    for (int u = 0; u < 4; ++u)
      x = _mm512_or_si512(x, _mm512_maskz_permutex2var_epi8(static_cast<__mmask64>(t.lanes[u]), z[2 * u],
                                                            _mm512_load_si512(t.gather[m][u]), z[2 * u + 1]));
    const __m512i bits = _mm512_gf2p8affine_epi64_epi8(select, x, 0);
    _mm512_storeu_si512(out + 32 * m, _mm512_shuffle_epi8(bits, interleave));
  }
}
#endif

}  // namespace

void to_column_major(const std::uint64_t* code, const GarmentCodeLayout& layout, std::uint16_t* out) {
#if defined(__x86_64__)
  if (takes_layout(layout) && features().transpose) return transpose_gfni(code, out);
  if (takes_layout(layout)) {
    // Byte k of every sector side by side (a 32 × 16 byte transpose), then bit t of those 16 bytes is column
    // 8k + t: one shift and one PMOVMSKB (SSE2) per column. (The bit loop below took ~4 µs a query.)
    const auto* bytes = reinterpret_cast<const std::uint8_t*>(code);  // bit j of sector φ: byte 32φ + j/8
    alignas(16) std::uint8_t across[32][16];
    for (int f = 0; f < 16; ++f)
      for (int k = 0; k < 32; ++k) across[k][f] = bytes[32 * f + k];
    for (int k = 0; k < 32; ++k) {
      const __m128i x = _mm_load_si128(reinterpret_cast<const __m128i*>(across[k]));
#pragma GCC unroll 8
      for (int t = 0; t < 8; ++t)
        out[8 * k + t] = static_cast<std::uint16_t>(_mm_movemask_epi8(_mm_slli_epi64(x, 7 - t)));
    }
    return;
  }
#endif
  const int wps = layout.words_per_sector(), n = layout.bits_per_sector();
  for (int j = 0; j < n; ++j) {
    std::uint32_t column = 0;
    for (int f = 0; f < std::min(layout.sectors, 16); ++f)
      column |= static_cast<std::uint32_t>((code[f * wps + j / 64] >> (j % 64)) & 1u) << f;
    out[j] = static_cast<std::uint16_t>(column);
  }
}

void to_column_major_rotations(const std::uint64_t* code, const GarmentCodeLayout& layout, std::uint32_t* out) {
  std::uint16_t columns[kColumns];
  if (!takes_layout(layout))
    throw Error("to_column_major_rotations: needs 16 sectors of 256 cells, the layout has " +
                std::to_string(layout.sectors) + " of " + std::to_string(layout.bits_per_sector()));
  to_column_major(code, layout, columns);
  rotate_pairs(columns, kAllPairs.p, kPairs, out);
}

void prepare_staged_weighted_query(const std::uint64_t* code, const GarmentCodeLayout& layout, const std::uint8_t* pb,
                                   const std::uint8_t* wq, StagedWeightedQuery* out) {
  if (!takes_layout(layout))
    throw Error("prepare_staged_weighted_query: needs 16 sectors of 256 cells, the layout has " +
                std::to_string(layout.sectors) + " of " + std::to_string(layout.bits_per_sector()));
  std::uint8_t bucket[kPairs];
  pair_buckets(pb, wq, bucket);
  const int active = sort_pairs(bucket, out->pair);
  out->pairs = (active + kChunk - 1) / kChunk * kChunk;
  for (int i = active; i < out->pairs; ++i) out->pair[i] = 0;  // padding: weight 0
  std::uint16_t columns[kColumns];
  to_column_major(code, layout, columns);
  rotate_pairs(columns, out->pair, out->pairs, out->rotations);
  chunk_tables(pb, wq, active, out);
}

StagedWeightedKernel staged_weighted_kernel(const GarmentCodeLayout& layout) {
  return takes_layout(layout) ? vector_kernel() : nullptr;
}

int staged_weighted_min_shift(const std::uint16_t* a_cm, const std::uint64_t* a, const std::uint64_t* b2,
                              const GarmentCodeLayout& layout, const std::uint8_t* pa, const StagedWeightedQuery& query,
                              int total, int lim, int* shift, int* q, int* d) {
  if (!takes_layout(layout))
    throw Error("staged_weighted_min_shift: needs 16 sectors of 256 cells, the layout has " +
                std::to_string(layout.sectors) + " of " + std::to_string(layout.bits_per_sector()));
  const StagedWeightedKernel k = vector_kernel();
  return (k ? k : staged_weighted_portable)(a_cm, a, b2, pa, &query, total, lim, shift, q, d);
}

}  // namespace mrf3d
