/* Test driver for the native FMUs under AddressSanitizer / UndefinedBehaviorSanitizer (tests/test_native_fmus.py).
 *
 * Linked with the C sources of one FMI 2.0 native FMU; drives it through its own FMI functions, generically
 * from its variable table (VARS): every Real input at its start value plus a small sinusoid, every Integer
 * and Boolean input at its start value.
 *
 *     driver STEPS CYCLES [NAME=VALUE ...]
 *
 * sets the named parameters (Real or Integer) in initialisation mode, runs STEPS communication steps of 0.01 s (the "60 s scenario": 6000), one NaN input step (must be
 * Discard) at the end, then CYCLES instantiate / initialise / step / free cycles; exit status 0 when every
 * call returned what it should.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "runtime.h"

static int n_errors_logged;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env; (void)name; (void)category; (void)message;
    if (status >= fmi2Error) n_errors_logged++;
}

static int n_settings;
static char **settings;             /* NAME=VALUE */

/* the parameter settings; 0 ok, 1 unknown name or refused */
static int set_parameters(fmi2Component c)
{
    int k, i;
    for (k = 0; k < n_settings; k++) {
        const char *eq = strchr(settings[k], '=');
        size_t len = eq ? (size_t)(eq - settings[k]) : 0;
        for (i = 0; i < N_VARS; i++)
            if (strlen(VARS[i].name) == len && strncmp(VARS[i].name, settings[k], len) == 0) break;
        if (!eq || i == N_VARS) { fprintf(stderr, "no variable %s\n", settings[k]); return 1; }
        {
            fmi2ValueReference vr = (fmi2ValueReference)i;
            double v = atof(eq + 1);
            fmi2Integer n = (fmi2Integer)v;
            if (VARS[i].type == VT_REAL ? fmi2SetReal(c, &vr, 1, &v) != fmi2OK
                                        : fmi2SetInteger(c, &vr, 1, &n) != fmi2OK) return 1;
        }
    }
    return 0;
}

static fmi2Component start(void)
{
    static fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("sanitized", fmi2CoSimulation, MODEL_GUID, "file:///nonexistent", &cb,
                                      fmi2False, fmi2True);
    if (!c) return NULL;
    if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK) return NULL;
    if (fmi2EnterInitializationMode(c) != fmi2OK) return NULL;
    if (set_parameters(c)) return NULL;
    if (fmi2ExitInitializationMode(c) != fmi2OK) return NULL;
    return c;
}

static int set_inputs(fmi2Component c, double t)
{
    int i;
    for (i = 0; i < N_VARS; i++) {
        fmi2ValueReference vr = (fmi2ValueReference)i;
        if (VARS[i].causality != CA_INPUT || VARS[i].type != VT_REAL) continue;
        {
            double s = VARS[i].start, v = s + (fabs(s) * 1e-3 + 1e-4) * sin(0.5 * t + i);
            if (strstr(VARS[i].name, "effectiveness")) v = 1.0 - 0.25 * (t > 20.0 && t < 40.0);
            if (fmi2SetReal(c, &vr, 1, &v) != fmi2OK) return 1;
        }
    }
    return 0;
}

static int read_outputs(fmi2Component c)
{
    int i;
    for (i = 0; i < N_VARS; i++) {
        fmi2ValueReference vr = (fmi2ValueReference)i;
        if (VARS[i].causality != CA_OUTPUT) continue;
        if (VARS[i].type == VT_REAL) {
            fmi2Real v;
            if (fmi2GetReal(c, &vr, 1, &v) != fmi2OK) return 1;
        } else if (VARS[i].type == VT_BOOLEAN) {
            fmi2Boolean b;
            if (fmi2GetBoolean(c, &vr, 1, &b) != fmi2OK) return 1;
        }
    }
    return 0;
}

int main(int argc, char **argv)
{
    int steps = argc > 1 ? atoi(argv[1]) : 6000, cycles = argc > 2 ? atoi(argv[2]) : 100, k, n, i;
    fmi2Component c;
    n_settings = argc > 3 ? argc - 3 : 0;
    settings = argv + 3;
    c = start();
    if (!c) { fprintf(stderr, "instantiate/initialise failed\n"); return 1; }
    for (k = 0; k < steps; k++) {
        double t = 0.01 * k;
        if (set_inputs(c, t) || read_outputs(c)) { fprintf(stderr, "set/get failed at step %d\n", k); return 1; }
        if (fmi2DoStep(c, t, 0.01, fmi2True) != fmi2OK) { fprintf(stderr, "doStep failed at step %d\n", k); return 1; }
    }
    for (i = 0; i < N_VARS; i++) {
        if (VARS[i].causality == CA_INPUT && VARS[i].type == VT_REAL) {
            fmi2ValueReference vr = (fmi2ValueReference)i;
            fmi2Real nan = NAN;
            fmi2SetReal(c, &vr, 1, &nan);
            if (fmi2DoStep(c, 0.01 * steps, 0.01, fmi2True) != fmi2Discard) { fprintf(stderr, "NaN not discarded\n"); return 1; }
            break;
        }
    }
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    for (n = 0; n < cycles; n++) {
        c = start();
        if (!c) { fprintf(stderr, "cycle %d: instantiate failed\n", n); return 1; }
        if (set_inputs(c, 0.0) || read_outputs(c) || fmi2DoStep(c, 0.0, 0.01, fmi2True) != fmi2OK) {
            fprintf(stderr, "cycle %d: step failed\n", n);
            return 1;
        }
        fmi2Terminate(c);
        fmi2FreeInstance(c);
    }
    printf("ok: %d steps, %d cycles, %d error message(s)\n", steps, cycles, n_errors_logged);
    return 0;
}
