// fmi2GetReal in a loop (docs/performance.md, "Issue 15, sixth session"): one Co-Simulation
// instance of the build A.so, one fmi2DoStep(1 ms), then rounds of 100,000 fmi2GetReal calls of
// QNV values (default 1) of the variable with value reference QGET (default 39, a_s); prints the
// minimum over the rounds in ns per call (CPU time of the thread). With up to 4 values a call
// the reads after the first are answered from the values the instance published, without the
// busy bit; more take the guarded call.
//
//   gcc -O2 -o get_real_loop benches/c/get_real_loop.c -ldl
//   [QCFG=...] [QGET=39] [QNV=1] ./get_real_loop A.so [rounds]
#include "fmu_driver.h"

int main(int argc, char **argv) {
  if (argc < 2) { fprintf(stderr, "usage: %s A.so [rounds]\n", argv[0]); return 1; }
  void *so = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
  if (!so) { fprintf(stderr, "%s\n", dlerror()); return 1; }
  Step step;
  C c = make(so, &step);
  GetReal get = dlsym(so, "fmi2GetReal");
  unsigned vr = getenv("QGET") ? (unsigned)atoi(getenv("QGET")) : 39;
  int nv = getenv("QNV") ? atoi(getenv("QNV")) : 1;
  if (nv < 1 || nv > 16) { fprintf(stderr, "QNV must be 1 to 16\n"); return 1; }
  unsigned vrs[16];
  for (int i = 0; i < 16; i++) vrs[i] = vr;
  double values[16], sum = 0, best = 1e30;
  if (step(c, 0.0, 1e-3, 1)) { fprintf(stderr, "step refused\n"); return 4; }
  int rounds = argc > 2 ? atoi(argv[2]) : 300, n = 100000;
  for (int r = 0; r < rounds; r++) {
    double t0 = now();
    for (int i = 0; i < n; i++) {
      if (get(c, vrs, (size_t)nv, values)) { fprintf(stderr, "read refused\n"); return 4; }
      sum += values[0];
    }
    double t1 = now();
    if (t1 - t0 < best) best = t1 - t0;
  }
  printf("fmi2GetReal of %d value(s): %.2f ns per call (minimum of %d rounds of %d)\n", nv, best / n,
         rounds, n);
  return sum != sum;
}
