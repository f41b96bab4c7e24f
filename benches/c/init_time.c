// Cost of an instance from fmi2Instantiate to fmi2FreeInstance, initialization included
// (docs/performance.md, "Issue 15, sixth session"): the road's generation, the solver's
// propagators and the bouncing-wheel check of the default experiment with stop time STOP
// (default 100 s); prints the minimum over the rounds in ms (CPU time of the thread).
//
//   gcc -O2 -o init_time benches/c/init_time.c -ldl
//   [QCFG=...] ./init_time A.so [STOP] [rounds]
#include "fmu_driver.h"

int main(int argc, char **argv) {
  if (argc < 2) { fprintf(stderr, "usage: %s A.so [STOP] [rounds]\n", argv[0]); return 1; }
  void *so = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
  if (!so) { fprintf(stderr, "%s\n", dlerror()); return 1; }
  double stop = argc > 2 ? atof(argv[2]) : 100.0;
  int rounds = argc > 3 ? atoi(argv[3]) : 7;
  void (*free_instance)(C) = dlsym(so, "fmi2FreeInstance");
  double best = 1e30;
  for (int r = 0; r < rounds; r++) {
    double t0 = now();
    C c = make_until(so, stop);
    free_instance(c);
    double t1 = now();
    if (t1 - t0 < best) best = t1 - t0;
  }
  printf("instantiate + initialize (stop time %g s) + free: %.3f ms (minimum of %d)\n", stop,
         best / 1e6, rounds);
  return 0;
}
