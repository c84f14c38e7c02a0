// Timing kernels: the same tests as variants.h, over a batch of (ray, triangle) pairs laid out as
// structure-of-arrays, scalar and AVX2 (8 pairs per instruction). Used only by the speed part of
// `ivm bench accuracy`; the tests check that every kernel gives the scalar variants' answers.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "triangle_set.h"
#include "variants.h"
#include "watertight_ivm.h"

namespace ivm::accuracy {

struct PairBatch {
    size_t n = 0;  // a multiple of 8
    // Per pair, the triangle's stored data (one array per float) ...
    std::vector<float> ivm12[12], ivm9[9], corners[9], bw[12];
    std::vector<double> ivm64[12];
    // ... and the ray, as each variant receives it: cluster-local and world, float32; local float64.
    std::vector<float> lo[3], ld[3], wo[3], wd[3];
    std::vector<double> lo64[3], ld64[3];
    // watertight: the closest-approach local ray (ro, ld, t0 below) with its error bounds, and the
    // local interval's lower end float32(-t0) rounded down, as the tracer's watertight leaf test has them
    std::vector<WatertightRay> wray;
    std::vector<float> wtnear;
    std::vector<float> ivm12_aos;        // watertight: records, 12 floats per pair
    // The closest-approach move (ivm12_ray_reorigin), done once per cluster visit in a tracer: the
    // moved local origin and the ray parameter t0 of the closest approach.
    std::vector<float> ro[3];
    std::vector<double> t0;
    // Woop-Benthin-Wald's per-ray set-up (once per ray in a tracer): the axes (kx, ky, kz), the shear
    // (Sx, Sy, Sz), and whether the direction is usable (d[kz] != 0).
    std::vector<int32_t> wbw_k[3];
    std::vector<float> wbw_s[3];
    std::vector<int32_t> wbw_ok;
};

// Pairs (rays[i], tris[targets[i]]).
PairBatch makePairBatch(const TriangleSet& set, const std::vector<StudyRay>& rays, const std::vector<uint32_t>& targets);

// What a kernel returns: hits and a checksum of their t, so that nothing is optimised away and the
// kernels can be compared with each other.
struct KernelResult {
    uint64_t hits = 0;
    double t_sum = 0;
};

struct Kernel {
    std::string variant;  // the variants.h name it implements
    std::string width;    // "scalar" or "avx2x8"
    KernelResult (*run)(const PairBatch&);
};
// Every kernel; AVX2 ones only when the CPU has AVX2.
std::vector<Kernel> allKernels();
bool cpuHasAvx2();

}  // namespace ivm::accuracy
