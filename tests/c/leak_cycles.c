/* Instantiate / step / get, serialize and restore state / free, N times, through the FMU's C ABI
 * loaded with dlopen as an importer would. Run under valgrind by scripts/leak_check.sh: any
 * definite or indirect leak, or invalid memory access, fails it.
 * Usage: leak_cycles FMU.so GUID CYCLES VR_roadSource VR_roadHarmonics VR_q_in VR_a_wb
 * (the value references come from modelDescription.xml, passed by the script). */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *Component;
typedef void *FMUstate;
typedef struct {
  void (*logger)(void *, const char *, int, const char *, const char *, ...);
  void *(*allocateMemory)(size_t, size_t);
  void (*freeMemory)(void *);
  void (*stepFinished)(void *, int);
  void *componentEnvironment;
} Callbacks;

static void logger(void *env, const char *name, int status, const char *category, const char *message, ...) {
  (void)env; (void)name; (void)status; (void)category; (void)message;
}

#define LOAD(ret, name, args) \
  ret(*name) args = (ret(*) args)dlsym(lib, #name); \
  if (!name) { fprintf(stderr, "missing %s\n", #name); return 2; }

int main(int argc, char **argv) {
  if (argc != 8) { fprintf(stderr, "usage: %s FMU.so GUID CYCLES VR_roadSource VR_roadHarmonics VR_q_in VR_a_wb\n", argv[0]); return 2; }
  void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
  if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 2; }
  LOAD(Component, fmi2Instantiate, (const char *, int, const char *, const char *, const Callbacks *, int, int));
  LOAD(void, fmi2FreeInstance, (Component));
  LOAD(int, fmi2SetupExperiment, (Component, int, double, double, int, double));
  LOAD(int, fmi2EnterInitializationMode, (Component));
  LOAD(int, fmi2ExitInitializationMode, (Component));
  LOAD(int, fmi2DoStep, (Component, double, double, int));
  LOAD(int, fmi2SetInteger, (Component, const unsigned *, size_t, const int *));
  LOAD(int, fmi2SetReal, (Component, const unsigned *, size_t, const double *));
  LOAD(int, fmi2GetReal, (Component, const unsigned *, size_t, double *));
  LOAD(int, fmi2GetFMUstate, (Component, FMUstate *));
  LOAD(int, fmi2SetFMUstate, (Component, FMUstate));
  LOAD(int, fmi2FreeFMUstate, (Component, FMUstate *));
  LOAD(int, fmi2SerializedFMUstateSize, (Component, FMUstate, size_t *));
  LOAD(int, fmi2SerializeFMUstate, (Component, FMUstate, char *, size_t));
  LOAD(int, fmi2DeSerializeFMUstate, (Component, const char *, size_t, FMUstate *));
  LOAD(int, fmi2Terminate, (Component));

  Callbacks cb = {logger, calloc, free, NULL, NULL};
  long cycles = atol(argv[3]);
  const unsigned vr_road_source = (unsigned)atoi(argv[4]), vr_harmonics = (unsigned)atoi(argv[5]),
                 vr_q_in = (unsigned)atoi(argv[6]), vr_a_wb = (unsigned)atoi(argv[7]);
  int failures = 0;
  for (long i = 0; i < cycles; i++) {
    Component c = fmi2Instantiate("leak", 1, argv[2], "file:///tmp", &cb, 0, i % 7 == 0);
    if (!c) { fprintf(stderr, "instantiate failed at cycle %ld\n", i); return 1; }
    /* Every 10th cycle generates an internal road (small); the others use the external road. */
    int internal = i % 10 == 0;
    int source = internal ? 1 : 2, harmonics = 64;
    fmi2SetInteger(c, &vr_road_source, 1, &source);
    fmi2SetInteger(c, &vr_harmonics, 1, &harmonics);
    fmi2SetupExperiment(c, 0, 0.0, 0.0, 1, 1.0);
    fmi2EnterInitializationMode(c);
    if (fmi2ExitInitializationMode(c) != 0) failures++;
    double t = 0.0, q = 0.001 * (double)(i % 5);
    fmi2SetReal(c, &vr_q_in, 1, &q);
    for (int k = 0; k < 5; k++, t += 0.002) failures += fmi2DoStep(c, t, 0.002, 1) != 0;
    FMUstate state = NULL, restored = NULL;
    fmi2GetFMUstate(c, &state);
    size_t size = 0;
    fmi2SerializedFMUstateSize(c, state, &size);
    char *buffer = malloc(size);
    fmi2SerializeFMUstate(c, state, buffer, size);
    if (fmi2DeSerializeFMUstate(c, buffer, size, &restored) != 0) failures++;
    free(buffer);
    fmi2SetFMUstate(c, restored);
    fmi2DoStep(c, t, 0.002, 1);
    double a_wb;
    fmi2GetReal(c, &vr_a_wb, 1, &a_wb);
    fmi2FreeFMUstate(c, &state);
    if (i % 3 != 0) fmi2FreeFMUstate(c, &restored); /* else: left for fmi2FreeInstance to free */
    fmi2Terminate(c);
    fmi2FreeInstance(c);
  }
  dlclose(lib);
  printf("%ld cycles, %d failed calls\n", cycles, failures);
  return failures != 0;
}
