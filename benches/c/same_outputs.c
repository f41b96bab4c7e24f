// Runs two builds side by side for N steps of H and compares every Real output bit for bit.
#include "/work/main/benches/c/fmu_driver.h"
#include <string.h>
int main(int argc, char **argv) {
  void *sa = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL), *sb = dlopen(argv[2], RTLD_NOW | RTLD_LOCAL);
  Step fa, fb; C a = make(sa, &fa), b = make(sb, &fb);
  GetReal ga = dlsym(sa, "fmi2GetReal"), gb = dlsym(sb, "fmi2GetReal");
  int n = atoi(argv[3]); double h = argc > 4 ? atof(argv[4]) : 1e-3;
  unsigned vrs[27]; int k = 0; for (unsigned v = 35; v <= 61; v++) if (v != 55 && v != 47) vrs[k++] = v; vrs[k++] = 95;
  double va[27], vb[27]; int differ = 0;
  for (int i = 0; i < n; i++) {
    if (fa(a, i * h, h, 1) || fb(b, i * h, h, 1)) { printf("step %d refused\n", i); return 2; }
    if (i % 997 == 0 || i == n - 1) {
      if (ga(a, vrs, k, va) || gb(b, vrs, k, vb)) { printf("GetReal failed\n"); return 3; }
      for (int j = 0; j < k; j++) if (memcmp(&va[j], &vb[j], 8)) { if (differ < 10) printf("step %d vr %u: %.17g vs %.17g\n", i, vrs[j], va[j], vb[j]); differ++; }
    }
  }
  printf("%s: %d differences; a_wb %.17g DLC %.17g\n", differ ? "DIFFER" : "identical", differ, va[16], va[17]);
  return differ != 0;
}
