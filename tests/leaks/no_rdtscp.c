/* no_rdtscp.c — preloaded into the processes that tests/leaks runs under valgrind, only
 * on a CPU whose CPUID does not report RDTSCP (some virtual machines: the instruction
 * runs, the flag is masked).
 *
 * libhwy (Highway, loaded through OpenImageIO -> libjxl) measures its timer's
 * resolution in a constructor at load time with RDTSCP, and valgrind 3.19 decodes
 * RDTSCP only where CPUID reports it: every process then dies of SIGILL before main().
 * This definition interposes on that one call (the constructor calls it through the
 * PLT) and returns a resolution of 1 tick. primshade never uses Highway's timers; the
 * value only feeds libhwy's own benchmarking helpers. Nothing else is changed. */
#include <stdint.h>

uint64_t _ZN3hwy8platform15TimerResolutionEv(void); /* hwy::platform::TimerResolution() */

uint64_t _ZN3hwy8platform15TimerResolutionEv(void)
{
    return 1;
}
