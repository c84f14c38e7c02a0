// The POSIX clocks the benchmarks read besides wall time: a thread's own CPU seconds do not count
// time that other processes take from its core, which is what makes A/B runs readable on a shared,
// loaded machine.
#pragma once

#include <time.h>

namespace ivm::bench {

inline double clockSeconds(clockid_t id) {
    timespec t{};
    clock_gettime(id, &t);
    return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

inline double threadCpuSeconds() { return clockSeconds(CLOCK_THREAD_CPUTIME_ID); }

}  // namespace ivm::bench
