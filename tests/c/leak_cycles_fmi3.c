/* FMI 3.0 leak cycles: instantiate (Co-Simulation and Model Exchange in turn) / initialize /
 * step or integrate / get, serialize, deserialize and restore the FMU state / free, N times,
 * through the fmi3* C ABI loaded with dlopen as an importer would. Run under valgrind by
 * scripts/leak_check.sh: any definite or indirect leak, or invalid access, fails it.
 * Usage: leak_cycles_fmi3 FMU.so TOKEN CYCLES VR_roadSource VR_roadHarmonics VR_q_in VR_a_wb
 * (the value references come from the FMI 3.0 modelDescription.xml, passed by the script). */
#include <dlfcn.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *Instance;
typedef void *FMUState;
typedef void (*LogMessage)(void *, int, const char *, const char *);

static void log_message(void *env, int status, const char *category, const char *message) {
  (void)env; (void)status; (void)category; (void)message;
}

#define LOAD(ret, name, args) \
  ret(*name) args = (ret(*) args)dlsym(lib, #name); \
  if (!name) { fprintf(stderr, "missing %s\n", #name); return 2; }

int main(int argc, char **argv) {
  if (argc != 8) { fprintf(stderr, "usage: %s FMU.so TOKEN CYCLES VR_roadSource VR_roadHarmonics VR_q_in VR_a_wb\n", argv[0]); return 2; }
  void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
  if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 2; }
  LOAD(Instance, fmi3InstantiateCoSimulation, (const char *, const char *, const char *, bool, bool, bool, bool,
                                               const unsigned *, size_t, void *, LogMessage, void *));
  LOAD(Instance, fmi3InstantiateModelExchange, (const char *, const char *, const char *, bool, bool, void *, LogMessage));
  LOAD(void, fmi3FreeInstance, (Instance));
  LOAD(int, fmi3EnterInitializationMode, (Instance, bool, double, double, bool, double));
  LOAD(int, fmi3ExitInitializationMode, (Instance));
  LOAD(int, fmi3DoStep, (Instance, double, double, bool, bool *, bool *, bool *, double *));
  LOAD(int, fmi3SetInt32, (Instance, const unsigned *, size_t, const int *, size_t));
  LOAD(int, fmi3SetFloat64, (Instance, const unsigned *, size_t, const double *, size_t));
  LOAD(int, fmi3GetFloat64, (Instance, const unsigned *, size_t, double *, size_t));
  LOAD(int, fmi3GetFMUState, (Instance, FMUState *));
  LOAD(int, fmi3SetFMUState, (Instance, FMUState));
  LOAD(int, fmi3FreeFMUState, (Instance, FMUState *));
  LOAD(int, fmi3SerializedFMUStateSize, (Instance, FMUState, size_t *));
  LOAD(int, fmi3SerializeFMUState, (Instance, FMUState, unsigned char *, size_t));
  LOAD(int, fmi3DeserializeFMUState, (Instance, const unsigned char *, size_t, FMUState *));
  LOAD(int, fmi3UpdateDiscreteStates, (Instance, bool *, bool *, bool *, bool *, bool *, double *));
  LOAD(int, fmi3EnterContinuousTimeMode, (Instance));
  LOAD(int, fmi3SetTime, (Instance, double));
  LOAD(int, fmi3GetContinuousStates, (Instance, double *, size_t));
  LOAD(int, fmi3SetContinuousStates, (Instance, const double *, size_t));
  LOAD(int, fmi3GetContinuousStateDerivatives, (Instance, double *, size_t));
  LOAD(int, fmi3CompletedIntegratorStep, (Instance, bool, bool *, bool *));
  LOAD(int, fmi3EnterStepMode, (Instance));
  LOAD(int, fmi3Terminate, (Instance));

  long cycles = atol(argv[3]);
  const unsigned vr_road_source = (unsigned)atoi(argv[4]), vr_harmonics = (unsigned)atoi(argv[5]),
                 vr_q_in = (unsigned)atoi(argv[6]), vr_a_wb = (unsigned)atoi(argv[7]);
  int failures = 0;
  for (long i = 0; i < cycles; i++) {
    int me = i % 2 == 1;
    Instance c = me ? fmi3InstantiateModelExchange("leak", argv[2], "/tmp/", false, i % 7 == 0, NULL, log_message)
                    : fmi3InstantiateCoSimulation("leak", argv[2], "/tmp/", false, i % 7 == 0, i % 4 == 0, false, NULL, 0,
                                                  NULL, log_message, NULL);
    if (!c) { fprintf(stderr, "instantiate failed at cycle %ld\n", i); return 1; }
    /* Every 10th cycle generates an internal road (small); the others use the external road. */
    int source = i % 10 == 0 ? 1 : 2, harmonics = 64;
    fmi3SetInt32(c, &vr_road_source, 1, &source, 1);
    fmi3SetInt32(c, &vr_harmonics, 1, &harmonics, 1);
    fmi3EnterInitializationMode(c, false, 0.0, 0.0, true, 1.0);
    if (fmi3ExitInitializationMode(c) != 0) failures++;
    double t = 0.0, q = 0.001 * (double)(i % 5);
    fmi3SetFloat64(c, &vr_q_in, 1, &q, 1);
    bool a, b, d, e, f;
    double next, last;
    if (me) {
      failures += fmi3UpdateDiscreteStates(c, &a, &b, &d, &e, &f, &next) != 0;
      failures += fmi3EnterContinuousTimeMode(c) != 0;
      double x[17], dx[17];
      fmi3GetContinuousStates(c, x, 17);
      for (int k = 0; k < 5; k++) {
        failures += fmi3GetContinuousStateDerivatives(c, dx, 17) != 0;
        for (int j = 0; j < 17; j++) x[j] += 0.001 * dx[j];
        t += 0.001;
        fmi3SetTime(c, t);
        fmi3SetContinuousStates(c, x, 17);
        fmi3CompletedIntegratorStep(c, true, &a, &b);
      }
    } else {
      if (i % 4 == 0) { /* eventModeUsed: leave Event Mode first */
        failures += fmi3UpdateDiscreteStates(c, &a, &b, &d, &e, &f, &next) != 0;
        failures += fmi3EnterStepMode(c) != 0;
      }
      for (int k = 0; k < 5; k++, t += 0.002) failures += fmi3DoStep(c, t, 0.002, true, &a, &b, &d, &last) != 0;
    }
    FMUState state = NULL, restored = NULL;
    fmi3GetFMUState(c, &state);
    size_t size = 0;
    fmi3SerializedFMUStateSize(c, state, &size);
    unsigned char *buffer = malloc(size);
    fmi3SerializeFMUState(c, state, buffer, size);
    if (fmi3DeserializeFMUState(c, buffer, size, &restored) != 0) failures++;
    free(buffer);
    if (fmi3SetFMUState(c, restored) != 0) failures++;
    if (!me) fmi3DoStep(c, t, 0.002, true, &a, &b, &d, &last);
    double a_wb;
    fmi3GetFloat64(c, &vr_a_wb, 1, &a_wb, 1);
    fmi3FreeFMUState(c, &state);
    if (i % 3 != 0) fmi3FreeFMUState(c, &restored); /* else: left for fmi3FreeInstance to free */
    fmi3Terminate(c);
    fmi3FreeInstance(c);
  }
  dlclose(lib);
  printf("%ld cycles, %d failed calls\n", cycles, failures);
  return failures != 0;
}
