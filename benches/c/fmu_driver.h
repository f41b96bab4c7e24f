// Shared by the C drivers in this folder (side_by_side.c, get_real_loop.c, init_time.c): the
// few FMI 2.0 types they need, the thread's CPU clock, and an initialized Co-Simulation
// instance of the quarter car from a dlopen'ed build of the library.
//
// QCFG="roadSource airSpring evaluation" sets roadSource (1 internal, 2 external), airSpring
// (1 nonlinear, 2 linear) and evaluation (1/0) by their value references in
// modelDescription/quarter_car.xml.
#ifndef FMU_DRIVER_H
#define FMU_DRIVER_H
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

typedef void *C;
typedef struct { void *logger, *allocate, *free, *step_finished, *env; } Callbacks;
typedef int (*Step)(C, double, double, int);
typedef int (*GetReal)(C, const unsigned *, size_t, double *);
typedef int (*GetInteger)(C, const unsigned *, size_t, int *);

enum { VR_ROAD_SOURCE = 16, VR_AIR_SPRING = 13, VR_EVALUATION = 63, VR_ROAD_CLASS = 19 };
static const char *GUID = "{76070a0a-4f3e-50fa-b8df-6dfe351a90bf}";

static inline double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e9 + t.tv_nsec;
}

// An initialized Co-Simulation instance; with stop > 0 the experiment has that stop time
// (the road is sized for it), else none.
static inline C make_until(void *so, double stop) {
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
  // QCLASS: the internal road's class (1 = A ... 5 = E; class E lifts the wheel off).
  if (getenv("QCLASS")) {
    unsigned vc = VR_ROAD_CLASS;
    int road_class = atoi(getenv("QCLASS"));
    set_integer(c, &vc, 1, &road_class);
  }
  setup(c, 0, 0, 0, stop > 0, stop > 0 ? stop : 0);
  enter(c);
  if (leave(c)) { fprintf(stderr, "initialization failed\n"); exit(3); }
  return c;
}

// An initialized instance without a stop time, and its fmi2DoStep.
static inline C make(void *so, Step *step) {
  C c = make_until(so, 0);
  *step = dlsym(so, "fmi2DoStep");
  return c;
}

#endif
