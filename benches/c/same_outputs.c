// Two builds of the FMU's library, side by side on the same experiment, compared bit for bit:
// makes one Co-Simulation instance of each (the drivers' QCFG and QCLASS apply to both), runs
// N fmi2DoStep(H) calls on each and compares every Real output of the two every 997 steps and
// at the end (docs/performance.md, "seventh session": a speed change must not move a number).
// Prints "identical" or the first differences, and a_wb and DLC at the end; exits 1 if any
// output differs.
//
//   gcc -O2 -o same_outputs benches/c/same_outputs.c -ldl
//   [QCFG="roadSource airSpring evaluation"] [QCLASS=5] ./same_outputs A.so B.so N [H=0.001]
#include <string.h>

#include "fmu_driver.h"

int main(int argc, char **argv) {
  if (argc < 4) { fprintf(stderr, "usage: %s A.so B.so steps [h]\n", argv[0]); return 2; }
  void *sa = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL), *sb = dlopen(argv[2], RTLD_NOW | RTLD_LOCAL);
  if (!sa || !sb) { fprintf(stderr, "%s\n", dlerror()); return 2; }
  Step fa, fb;
  C a = make(sa, &fa), b = make(sb, &fb);
  GetReal ga = dlsym(sa, "fmi2GetReal"), gb = dlsym(sb, "fmi2GetReal");
  int n = atoi(argv[3]);
  double h = argc > 4 ? atof(argv[4]) : 1e-3;
  // The Real outputs: value references 35-61 but contact (47, Boolean) and comfortLevel (55,
  // Integer), and F_body (95). a_wb is 52 (index 16), DLC 53 (index 17).
  unsigned vrs[27];
  int k = 0;
  for (unsigned v = 35; v <= 61; v++)
    if (v != 47 && v != 55) vrs[k++] = v;
  vrs[k++] = 95;
  double va[27], vb[27];
  int differ = 0;
  for (int i = 0; i < n; i++) {
    if (fa(a, i * h, h, 1) || fb(b, i * h, h, 1)) { printf("step %d refused\n", i); return 2; }
    if (i % 997 == 0 || i == n - 1) {
      if (ga(a, vrs, k, va) || gb(b, vrs, k, vb)) { printf("fmi2GetReal failed\n"); return 2; }
      for (int j = 0; j < k; j++)
        if (memcmp(&va[j], &vb[j], sizeof(double))) {
          if (differ < 10) printf("step %d vr %u: %.17g vs %.17g\n", i, vrs[j], va[j], vb[j]);
          differ++;
        }
    }
  }
  printf("%s: %d differences; a_wb %.17g DLC %.17g\n", differ ? "DIFFER" : "identical", differ,
         va[16], va[17]);
  return differ != 0;
}
