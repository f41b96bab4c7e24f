// Side-by-side timing of two builds of the FMU's library (docs/performance.md, "Issue 15,
// third session" and "fourth session"): loads both (dlopen), makes one Co-Simulation instance of
// each and runs rounds of QN fmi2DoStep(QH) calls on each in turn (with QGET, each followed by
// fmi2GetReal of the output with that value reference, as a master's step; with QGETI too,
// preceded by fmi2GetInteger of the Integer with that reference, e.g. 55 comfortLevel); prints
// each build's minimum over the rounds (ns per step), the ratio B/A, and the medians. Run it
// in both orders (the build loaded first may read faster) and take the geometric mean of B/A
// and A/B. CPU time of the thread, not wall time: the machine may be shared.
//
//   gcc -O2 -o side_by_side benches/c/side_by_side.c -ldl
//   [QCFG="roadSource airSpring evaluation"] [QH=0.001] [QN=10000] [QGET=39 [QGETI=55]]
//     ./side_by_side A.so B.so [rounds]
//
// A.so and B.so must be different files (copy one build to compare it with itself); QCFG sets
// roadSource (1 internal, 2 external), airSpring (1 nonlinear, 2 linear) and evaluation (1/0)
// by their value references in modelDescription/quarter_car.xml.
#include "fmu_driver.h"

static int by_value(const void *x, const void *y) {
  double a = *(const double *)x, b = *(const double *)y;
  return (a > b) - (a < b);
}

int main(int argc, char **argv) {
  if (argc < 3) { fprintf(stderr, "usage: %s A.so B.so [rounds]\n", argv[0]); return 1; }
  void *sa = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL), *sb = dlopen(argv[2], RTLD_NOW | RTLD_LOCAL);
  if (!sa || !sb) { fprintf(stderr, "%s\n", dlerror()); return 1; }
  Step fa, fb;
  C a = make(sa, &fa), b = make(sb, &fb);
  GetReal ga = dlsym(sa, "fmi2GetReal"), gb = dlsym(sb, "fmi2GetReal");
  GetInteger ia = dlsym(sa, "fmi2GetInteger"), ib = dlsym(sb, "fmi2GetInteger");
  int get = getenv("QGET") != NULL, geti = get && getenv("QGETI") != NULL;
  unsigned vr = get ? (unsigned)atoi(getenv("QGET")) : 0;
  unsigned vri = geti ? (unsigned)atoi(getenv("QGETI")) : 0;
  double value = 0, sum = 0;
  int level = 0;
  int rounds = argc > 3 ? atoi(argv[3]) : 1000;
  int n = getenv("QN") ? atoi(getenv("QN")) : 10000;
  double h = getenv("QH") ? atof(getenv("QH")) : 1e-3;
  double best_a = 1e30, best_b = 1e30, t = 0;
  double *all_a = malloc(rounds * sizeof(double)), *all_b = malloc(rounds * sizeof(double));
  for (int r = 0; r < rounds; r++) {
    double s0 = now();
    for (int i = 0; i < n; i++) {
      if (fa(a, t + i * h, h, 1)) { fprintf(stderr, "A: step refused\n"); return 4; }
      if (geti) { ia(a, &vri, 1, &level); sum += level; }
      if (get) { ga(a, &vr, 1, &value); sum += value; }
    }
    double s1 = now();
    for (int i = 0; i < n; i++) {
      if (fb(b, t + i * h, h, 1)) { fprintf(stderr, "B: step refused\n"); return 4; }
      if (geti) { ib(b, &vri, 1, &level); sum += level; }
      if (get) { gb(b, &vr, 1, &value); sum += value; }
    }
    double s2 = now();
    t += n * h;
    if (s1 - s0 < best_a) best_a = s1 - s0;
    if (s2 - s1 < best_b) best_b = s2 - s1;
    all_a[r] = s1 - s0;
    all_b[r] = s2 - s1;
  }
  qsort(all_a, rounds, sizeof(double), by_value);
  qsort(all_b, rounds, sizeof(double), by_value);
  printf("A %.1f ns  B %.1f ns per step (minimum of %d rounds of %d)  B/A %.3f  medians A %.1f B %.1f\n",
         best_a / n, best_b / n, rounds, n, best_b / best_a, all_a[rounds / 2] / n,
         all_b[rounds / 2] / n);
  return sum != sum;  // the values are used (NaN would be a failure)
}
