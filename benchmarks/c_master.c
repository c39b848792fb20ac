/* A small FMI 2.0 co-simulation master in C for the benchmark (benchmarks/native_cosim.py writes its plan).
 *
 *     c_master PLAN FINAL.csv
 *
 * The plan (text, written from the harness's own wiring and plan): the FMUs (instance name, extracted
 * folder, model identifier, guid), the parameters and constants, the inputs the master's sources drive with
 * one row of source values per communication point, the connections (output -> input, by value reference
 * and type), the evaluation order. The algorithm is harness/master.py's: set-up and initialisation mode
 * with every connected input set in dependency order, then at each point t_k each instance in order gets
 * its inputs (connections and sources) and its outputs are read, and every FMU, given the inputs that came
 * from instances later in the order, steps t_k -> t_k + h (Jacobi). As in the harness, the inputs of one
 * type of one instance go in one fmi2SetReal / fmi2SetBoolean call with the entries that changed since
 * they were last sent, and the connected outputs of one type of one instance come in one fmi2GetReal /
 * fmi2GetBoolean call: per communication step, at most two set calls, two get calls and one doStep per
 * instance.
 * The logged signals of the plan (the harness's: plant states, residuals) are read at every point, as the
 * harness records them, into a time series in memory.
 * Prints the wall and processor time of the stepping loop and the real-time factor; writes the logged
 * signals at the last point to FINAL.csv (instance,vr,value) for comparison with the harness.
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

#define MAXI 8
#define MAXV 256         /* inputs or outputs of one type of one instance */
typedef struct {
    char name[64], dir[1024], id[128], guid[128];
    void *lib;
    fmi2Component c;
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter_init;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2TerminateTYPE *terminate;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2SetIntegerTYPE *set_integer;
    fmi2SetBooleanTYPE *set_boolean;
    fmi2GetBooleanTYPE *get_boolean;
    fmi2DoStepTYPE *do_step;
} Fmu;

typedef struct { int src, type, src_vr, dst, dst_vr; } Conn;     /* type 0 Real, 2 Boolean */
typedef struct { int inst, type, vr; double value; } Param;     /* type 0 Real, 1 Integer, 2 Boolean */
typedef struct { int inst, vr; } Source;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    va_list ap;
    (void)env; (void)category;
    if (status == fmi2OK) return;
    fprintf(stderr, "[%s] %d: ", name, status);
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fprintf(stderr, "\n");
}

static void *sym(Fmu *f, const char *name)
{
    void *p = dlsym(f->lib, name);
    if (!p) {
        fprintf(stderr, "c_master: %s: no symbol %s\n", f->id, name);
        exit(2);
    }
    return p;
}

static double now(clockid_t clock)
{
    struct timespec ts;
    clock_gettime(clock, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

#define CHECK(call, what) do { if ((call) > fmi2Warning) { fprintf(stderr, "c_master: %s failed\n", what); exit(1); } } while (0)

static Fmu fmus[MAXI];
static int n_fmus, order[MAXI];

/* The inputs of one type of one instance that the stepping loop drives (harness/master.py _InputBlock):
 * each entry takes its value from a slot of values[] (an output read from another instance) or from a
 * column of the source table; flush() sends the entries that changed since they were last sent in one
 * fmi2SetReal / fmi2SetBoolean call. */
typedef struct {
    int n, type;                     /* type 0 Real, 2 Boolean */
    fmi2ValueReference vr[MAXV];
    int from[MAXV];                  /* >= 0: slot of values[]; < 0: source column -1 - from */
    double sent[MAXV];
    int ever_sent;
} InputBlock;

/* The outputs of one type of one instance read at each point (one fmi2GetReal / fmi2GetBoolean call). */
typedef struct {
    int n, type;
    fmi2ValueReference vr[MAXV];
    int slot[MAXV];
} OutputBlock;

static InputBlock inputs[MAXI][2];
static OutputBlock outputs[MAXI][2];

static void block_add_input(InputBlock *b, int type, unsigned vr, int from)
{
    if (b->n >= MAXV) {
        fprintf(stderr, "c_master: more than %d inputs of one type on one instance\n", MAXV);
        exit(2);
    }
    b->type = type;
    b->vr[b->n] = vr;
    b->from[b->n++] = from;
}

/* slot of output (instance, vr) in values[], added to the instance's output block when new */
static int output_slot(int inst, int type, unsigned vr)
{
    OutputBlock *b = &outputs[inst][type == 0 ? 0 : 1];
    int k;
    for (k = 0; k < b->n; k++)
        if (b->vr[k] == vr) return b->slot[k];
    if (b->n >= MAXV) {
        fprintf(stderr, "c_master: more than %d outputs of one type read from one instance\n", MAXV);
        exit(2);
    }
    b->type = type;
    b->vr[b->n] = vr;
    b->slot[b->n] = inst * 2 * MAXV + (type == 0 ? 0 : MAXV) + b->n;
    return b->slot[b->n++];
}

static void flush(int i, const double *values, const double *source_row)
{
    int t, k;
    for (t = 0; t < 2; t++) {
        InputBlock *b = &inputs[i][t];
        fmi2ValueReference vr[MAXV];
        fmi2Real real[MAXV];
        fmi2Boolean boolean[MAXV];
        size_t m = 0;
        for (k = 0; k < b->n; k++) {
            double v = b->from[k] >= 0 ? values[b->from[k]] : source_row[-1 - b->from[k]];
            if (b->ever_sent && v == b->sent[k]) continue;
            b->sent[k] = v;
            vr[m] = b->vr[k];
            if (b->type == 0) real[m] = v;
            else boolean[m] = v != 0.0;
            m++;
        }
        b->ever_sent = 1;
        if (m == 0) continue;
        if (b->type == 0) CHECK(fmus[i].set_real(fmus[i].c, vr, m, real), "fmi2SetReal");
        else CHECK(fmus[i].set_boolean(fmus[i].c, vr, m, boolean), "fmi2SetBoolean");
    }
}

/* the inputs of instance i, then its outputs read into values[] */
static void propagate(int i, double *values, const double *source_row)
{
    int t, k;
    flush(i, values, source_row);
    for (t = 0; t < 2; t++) {
        OutputBlock *b = &outputs[i][t];
        if (b->n == 0) continue;
        if (b->type == 0) {
            fmi2Real v[MAXV];
            CHECK(fmus[i].get_real(fmus[i].c, b->vr, (size_t)b->n, v), "fmi2GetReal");
            for (k = 0; k < b->n; k++) values[b->slot[k]] = v[k];
        } else {
            fmi2Boolean v[MAXV];
            CHECK(fmus[i].get_boolean(fmus[i].c, b->vr, (size_t)b->n, v), "fmi2GetBoolean");
            for (k = 0; k < b->n; k++) values[b->slot[k]] = v[k] ? 1.0 : 0.0;
        }
    }
}

int main(int argc, char **argv)
{
    FILE *in, *out;
    int n_params, n_sources, n_conns, n_steps, n_logs, i, k, j;
    double h, *table, *values, t0, c0, wall, cpu;
    Param *params;
    Source *sources;
    Conn *conns;
    int (*logs)[2], *log_slot;
    double *series;
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    if (argc != 3) {
        fprintf(stderr, "usage: c_master PLAN FINAL.csv\n");
        return 2;
    }
    in = fopen(argv[1], "r");
    if (!in || fscanf(in, "%d", &n_fmus) != 1 || n_fmus > MAXI) {
        fprintf(stderr, "c_master: %s: not a plan\n", argv[1]);
        return 2;
    }
    for (i = 0; i < n_fmus; i++) {
        char path[1400], uri[1100];
        Fmu *f = &fmus[i];
        if (fscanf(in, "%63s %1023s %127s %127s", f->name, f->dir, f->id, f->guid) != 4) return 2;
        snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", f->dir, f->id);
        f->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
        if (!f->lib) {
            fprintf(stderr, "c_master: %s\n", dlerror());
            return 2;
        }
        f->instantiate = (fmi2InstantiateTYPE *)sym(f, "fmi2Instantiate");
        f->free_instance = (fmi2FreeInstanceTYPE *)sym(f, "fmi2FreeInstance");
        f->setup = (fmi2SetupExperimentTYPE *)sym(f, "fmi2SetupExperiment");
        f->enter_init = (fmi2EnterInitializationModeTYPE *)sym(f, "fmi2EnterInitializationMode");
        f->exit_init = (fmi2ExitInitializationModeTYPE *)sym(f, "fmi2ExitInitializationMode");
        f->terminate = (fmi2TerminateTYPE *)sym(f, "fmi2Terminate");
        f->set_real = (fmi2SetRealTYPE *)sym(f, "fmi2SetReal");
        f->get_real = (fmi2GetRealTYPE *)sym(f, "fmi2GetReal");
        f->set_integer = (fmi2SetIntegerTYPE *)sym(f, "fmi2SetInteger");
        f->set_boolean = (fmi2SetBooleanTYPE *)sym(f, "fmi2SetBoolean");
        f->get_boolean = (fmi2GetBooleanTYPE *)sym(f, "fmi2GetBoolean");
        f->do_step = (fmi2DoStepTYPE *)sym(f, "fmi2DoStep");
        snprintf(uri, sizeof uri, "file://%s/resources", f->dir);
        f->c = f->instantiate(f->name, fmi2CoSimulation, f->guid, uri, &cb, fmi2False, fmi2False);
        if (!f->c) {
            fprintf(stderr, "c_master: %s: fmi2Instantiate failed\n", f->name);
            return 1;
        }
    }
    if (fscanf(in, "%d", &n_params) != 1) return 2;
    params = calloc((size_t)n_params + 1, sizeof(Param));
    for (k = 0; k < n_params; k++)
        if (fscanf(in, "%d %d %d %lf", &params[k].inst, &params[k].type, &params[k].vr, &params[k].value) != 4) return 2;
    if (fscanf(in, "%d", &n_conns) != 1) return 2;
    conns = calloc((size_t)n_conns + 1, sizeof(Conn));
    for (k = 0; k < n_conns; k++)
        if (fscanf(in, "%d %d %d %d %d", &conns[k].src, &conns[k].type, &conns[k].src_vr, &conns[k].dst,
                   &conns[k].dst_vr) != 5) return 2;
    for (i = 0; i < n_fmus; i++)
        if (fscanf(in, "%d", &order[i]) != 1) return 2;
    if (fscanf(in, "%d %d %lf", &n_sources, &n_steps, &h) != 3) return 2;
    sources = calloc((size_t)n_sources + 1, sizeof(Source));
    for (k = 0; k < n_sources; k++)
        if (fscanf(in, "%d %d", &sources[k].inst, &sources[k].vr) != 2) return 2;
    table = calloc((size_t)(n_steps + 1) * (size_t)(n_sources + 1), sizeof(double));
    for (k = 0; k <= n_steps; k++)
        for (j = 0; j < n_sources; j++)
            if (fscanf(in, "%lf", &table[k * n_sources + j]) != 1) return 2;
    if (fscanf(in, "%d", &n_logs) != 1) return 2;
    logs = calloc((size_t)n_logs + 1, sizeof *logs);
    for (k = 0; k < n_logs; k++)
        if (fscanf(in, "%d %d", &logs[k][0], &logs[k][1]) != 2) return 2;
    fclose(in);
    for (k = 0; k < n_conns; k++)
        if (conns[k].src < 0 || conns[k].src >= n_fmus || conns[k].dst < 0 || conns[k].dst >= n_fmus) {
            fprintf(stderr, "c_master: %s: connection %d names an instance outside 0..%d\n", argv[1], k, n_fmus - 1);
            return 2;
        }
    for (j = 0; j < n_sources; j++)
        if (sources[j].inst < 0 || sources[j].inst >= n_fmus) {
            fprintf(stderr, "c_master: %s: source %d names an instance outside 0..%d\n", argv[1], j, n_fmus - 1);
            return 2;
        }
    values = calloc((size_t)MAXI * 2 * MAXV, sizeof(double));
    for (k = 0; k < n_conns; k++) {
        const Conn *c = &conns[k];
        int t = c->type == 0 ? 0 : 1;
        block_add_input(&inputs[c->dst][t], c->type, (unsigned)c->dst_vr, output_slot(c->src, c->type, (unsigned)c->src_vr));
    }
    for (j = 0; j < n_sources; j++) block_add_input(&inputs[sources[j].inst][0], 0, (unsigned)sources[j].vr, -1 - j);
    log_slot = calloc((size_t)n_logs + 1, sizeof(int));
    series = calloc((size_t)(n_steps + 1) * (size_t)(n_logs + 1), sizeof(double));
    for (k = 0; k < n_logs; k++) {
        if (logs[k][0] < 0 || logs[k][0] >= n_fmus) {
            fprintf(stderr, "c_master: %s: logged signal %d names an instance outside 0..%d\n", argv[1], k, n_fmus - 1);
            return 2;
        }
        log_slot[k] = output_slot(logs[k][0], 0, (unsigned)logs[k][1]);    /* read at every point, like the harness */
    }

    for (k = 0; k < n_params; k++) {
        Fmu *f = &fmus[params[k].inst];
        fmi2ValueReference vr = (fmi2ValueReference)params[k].vr;
        if (params[k].type == 0) {
            fmi2Real v = params[k].value;
            CHECK(f->set_real(f->c, &vr, 1, &v), "fmi2SetReal (parameter)");
        } else if (params[k].type == 1) {
            fmi2Integer v = (fmi2Integer)params[k].value;
            CHECK(f->set_integer(f->c, &vr, 1, &v), "fmi2SetInteger (parameter)");
        } else {
            fmi2Boolean v = params[k].value != 0.0;
            CHECK(f->set_boolean(f->c, &vr, 1, &v), "fmi2SetBoolean (parameter)");
        }
    }
    for (i = 0; i < n_fmus; i++) CHECK(fmus[i].setup(fmus[i].c, fmi2False, 0.0, 0.0, fmi2False, 0.0), "fmi2SetupExperiment");
    for (i = 0; i < n_fmus; i++) CHECK(fmus[i].enter_init(fmus[i].c), "fmi2EnterInitializationMode");
    for (i = 0; i < n_fmus; i++) propagate(order[i], values, table);
    for (i = 0; i < n_fmus; i++) propagate(order[i], values, table);
    for (i = 0; i < n_fmus; i++) CHECK(fmus[order[i]].exit_init(fmus[order[i]].c), "fmi2ExitInitializationMode");

    t0 = now(CLOCK_MONOTONIC);
    c0 = now(CLOCK_PROCESS_CPUTIME_ID);
    for (k = 0; k <= n_steps; k++) {
        double t = h * (double)k;
        const double *row = table + (size_t)k * (size_t)n_sources;
        for (i = 0; i < n_fmus; i++) propagate(order[i], values, row);
        for (j = 0; j < n_logs; j++) series[(size_t)k * (size_t)n_logs + j] = values[log_slot[j]];
        if (k == n_steps) break;
        for (i = 0; i < n_fmus; i++) {     /* inputs from instances later in the order, then the step */
            flush(order[i], values, row);
            CHECK(fmus[order[i]].do_step(fmus[order[i]].c, t, h, fmi2True), "fmi2DoStep");
        }
    }
    wall = now(CLOCK_MONOTONIC) - t0;
    cpu = now(CLOCK_PROCESS_CPUTIME_ID) - c0;
    printf("steps %d wall %.6f cpu %.6f realtime_factor %.1f cpu_realtime_factor %.1f us_per_step %.2f\n", n_steps,
           wall, cpu, n_steps * h / wall, n_steps * h / cpu, 1e6 * wall / n_steps);
    out = fopen(argv[2], "w");
    if (!out) return 1;
    for (k = 0; k < n_logs; k++)
        fprintf(out, "%s,%d,%.17g\n", fmus[logs[k][0]].name, logs[k][1], series[(size_t)n_steps * (size_t)n_logs + k]);
    fclose(out);
    for (i = 0; i < n_fmus; i++) {
        fmus[i].terminate(fmus[i].c);
        fmus[i].free_instance(fmus[i].c);
    }
    for (i = 0; i < n_fmus; i++) dlclose(fmus[i].lib);
    free(params); free(conns); free(sources); free(table); free(logs); free(values); free(log_slot); free(series);
    return 0;
}
