// Side-by-side timing of two builds of the FMU's library (docs/performance.md, "Issue 15,
// third session" and "fourth session"): loads both (dlopen), makes one Co-Simulation instance of
// each and runs rounds of QN fmi2DoStep(QH) calls on each in turn (with QGET, each followed by
// fmi2GetReal of the output with that value reference, as a master's step); prints each build's minimum over the
// rounds (ns per step) and the ratio B/A. Run it in both orders (the build loaded first may
// read faster) and take the geometric mean of B/A and A/B. CPU time of the thread, not wall
// time: the machine may be shared.
//
//   gcc -O2 -o side_by_side benches/c/side_by_side.c -ldl
//   [QCFG="roadSource airSpring evaluation"] [QH=0.001] [QN=10000] [QGET=39] ./side_by_side A.so B.so [rounds]
//
// A.so and B.so must be different files (copy one build to compare it with itself); QCFG sets
// roadSource (1 internal, 2 external), airSpring (1 nonlinear, 2 linear) and evaluation (1/0)
// by their value references in modelDescription/quarter_car.xml.
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

typedef void *C;
typedef struct { void *logger, *allocate, *free, *step_finished, *env; } Callbacks;
typedef int (*Step)(C, double, double, int);
typedef int (*GetReal)(C, const unsigned *, size_t, double *);

enum { VR_ROAD_SOURCE = 16, VR_AIR_SPRING = 13, VR_EVALUATION = 63 };
static const char *GUID = "{76070a0a-4f3e-50fa-b8df-6dfe351a90bf}";

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e9 + t.tv_nsec;
}

static C make(void *so, Step *step) {
  C (*instantiate)(const char *, int, const char *, const char *, const Callbacks *, int, int) =
      dlsym(so, "fmi2Instantiate");
  int (*setup)(C, int, double, double, int, double) = dlsym(so, "fmi2SetupExperiment");
  int (*enter)(C) = dlsym(so, "fmi2EnterInitializationMode");
  int (*leave)(C) = dlsym(so, "fmi2ExitInitializationMode");
  int (*set_integer)(C, const unsigned *, size_t, const int *) = dlsym(so, "fmi2SetInteger");
  int (*set_boolean)(C, const unsigned *, size_t, const int *) = dlsym(so, "fmi2SetBoolean");
  static Callbacks callbacks = {0};
  C c = instantiate("side_by_side", 1, GUID, "", &callbacks, 0, 0);
  if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); exit(2); }
  const char *cfg = getenv("QCFG");
  if (cfg) {
    int road = 1, spring = 1, evaluation = 1;
    sscanf(cfg, "%d %d %d", &road, &spring, &evaluation);
    unsigned vi[2] = {VR_ROAD_SOURCE, VR_AIR_SPRING}, vb = VR_EVALUATION;
    int xi[2] = {road, spring};
    set_integer(c, vi, 2, xi);
    set_boolean(c, &vb, 1, &evaluation);
  }
  setup(c, 0, 0, 0, 0, 0);
  enter(c);
  if (leave(c)) { fprintf(stderr, "initialization failed\n"); exit(3); }
  *step = dlsym(so, "fmi2DoStep");
  return c;
}

int main(int argc, char **argv) {
  if (argc < 3) { fprintf(stderr, "usage: %s A.so B.so [rounds]\n", argv[0]); return 1; }
  void *sa = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL), *sb = dlopen(argv[2], RTLD_NOW | RTLD_LOCAL);
  if (!sa || !sb) { fprintf(stderr, "%s\n", dlerror()); return 1; }
  Step fa, fb;
  C a = make(sa, &fa), b = make(sb, &fb);
  GetReal ga = dlsym(sa, "fmi2GetReal"), gb = dlsym(sb, "fmi2GetReal");
  int get = getenv("QGET") != NULL;
  unsigned vr = get ? (unsigned)atoi(getenv("QGET")) : 0;
  double value = 0, sum = 0;
  int rounds = argc > 3 ? atoi(argv[3]) : 1000;
  int n = getenv("QN") ? atoi(getenv("QN")) : 10000;
  double h = getenv("QH") ? atof(getenv("QH")) : 1e-3;
  double best_a = 1e30, best_b = 1e30, t = 0;
  for (int r = 0; r < rounds; r++) {
    double s0 = now();
    for (int i = 0; i < n; i++) {
      if (fa(a, t + i * h, h, 1)) { fprintf(stderr, "A: step refused\n"); return 4; }
      if (get) { ga(a, &vr, 1, &value); sum += value; }
    }
    double s1 = now();
    for (int i = 0; i < n; i++) {
      if (fb(b, t + i * h, h, 1)) { fprintf(stderr, "B: step refused\n"); return 4; }
      if (get) { gb(b, &vr, 1, &value); sum += value; }
    }
    double s2 = now();
    t += n * h;
    if (s1 - s0 < best_a) best_a = s1 - s0;
    if (s2 - s1 < best_b) best_b = s2 - s1;
  }
  printf("A %.1f ns  B %.1f ns per step (minimum of %d rounds of %d)  B/A %.3f\n", best_a / n,
         best_b / n, rounds, n, best_b / best_a);
  return sum != sum;  // the values are used (NaN would be a failure)
}
