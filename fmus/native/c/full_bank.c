/* Native full-model FDI bank FMU (fmus/pythonfmu/slaves/fdi_full_bank_fmu.py): the residual generators
 * w' = N w - G y + F(rho) [1], r = M w - H y of the bank file, y = [V, alpha, beta, p, q, r, phi, theta],
 * rho = f(y, h, u) - A_ref y (design/fdi/full_scheduling.py: the rigid-body equations of plant.c at the
 * measured state and the nominal actuator outputs u), u from healthy actuator and engine models driven by
 * the commands (fmus/pythonfmu/nominal_actuators.py) or the measured actuator outputs. A step holds the
 * mid-step values (y, h extrapolated from the previous point, u averaged over the step) through the exact
 * zero-order hold of w (truncated Taylor series, as filter_bank.c). The same variables, value references
 * and start values as the pythonfmu FMU. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "runtime.h"
#include "plant.h"
#include "model_data.h"

#define NY 8                      /* V alpha beta p q r phi theta */
#define NZ (FB_NW + NY + 1)       /* [w; y; 1] */
#define ZOH_TOL 1e-15

typedef struct {
    double w[FB_NW];
    double nominal[7];            /* thrust, six surfaces */
    int has_previous;
    double prev_dt, prev_y[NY], prev_h;
    PropState prop;
} FullBank;

int model_instantiate(Instance *inst)
{
    inst->model = calloc(1, sizeof(FullBank));
    return inst->model ? 0 : 1;
}

void model_free(Instance *inst) { free(inst->model); inst->model = NULL; }
void model_reset(Instance *inst) { memset(inst->model, 0, sizeof(FullBank)); }
void model_setup_experiment(Instance *inst, double start_time) { (void)inst; (void)start_time; }

static double in(const Instance *inst, int i) { return inst->v[VR_IN[i]]; }

/* FullScheduling.values; 0 ok, 1 with a message */
static int scheduling(const double y[NY], double h, const double u[7], double rho[NY], char *err, size_t nerr)
{
    double x[12] = {0.0}, f[12];
    int k, j, finite = 1;
    for (k = 0; k < NY; k++) finite = finite && isfinite(y[k]);
    if (!(y[0] > 0.0 && finite && isfinite(h))) {
        snprintf(err, nerr, "scheduling: needs finite signals and V > 0, got y=[%.17g, %.17g, %.17g, %.17g, %.17g, "
                 "%.17g, %.17g, %.17g], h=%.17g", y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7], h);
        return 1;
    }
    if (!isfinite(atm_density(h))) {
        snprintf(err, nerr, "altitude: %.17g m is outside the ISA model range -1000 to 20000 m", h);
        return 1;
    }
    for (k = 0; k < NY; k++) x[k] = y[k];           /* STATES are the first eight rigid-body states */
    x[9] = h;
    rigid_body_rates(&PLANT_DATA, x, u, NULL, f);
    for (k = 0; k < NY; k++) {
        double acc = 0.0;
        for (j = 0; j < NY; j++) acc += FB_AREF[k][j] * y[j];
        rho[k] = f[k] - acc;
    }
    return 0;
}

static void measured_u(const Instance *inst, double u[7])
{
    int k;
    for (k = 0; k < 7; k++) u[k] = in(inst, NY + 1 + k);
}

static void current_u(const Instance *inst, const FullBank *s, double u[7])
{
    if (inst->v[VR_USE_COMMANDS] != 0.0) memcpy(u, s->nominal, sizeof s->nominal);
    else measured_u(inst, u);
}

static void initial_state(Instance *inst, FullBank *s)
{
    int j, k;
    for (j = 0; j < FB_NW; j++) {
        double acc = 0.0;
        for (k = 0; k < NY; k++) acc += FB_PMAT[j][k] * in(inst, k);
        s->w[j] = acc;
    }
    measured_u(inst, s->nominal);
    s->has_previous = 0;
}

void model_outputs(Instance *inst)
{
    FullBank *s = (FullBank *)inst->model;
    double y[NY], u[7], rho[NY], z[NZ];
    char err[400];
    int k, j, bad;
    if (inst->mode == MODE_INIT) initial_state(inst, s);    /* the state follows the inputs set so far */
    for (k = 0; k < NY; k++) y[k] = in(inst, k);
    current_u(inst, s, u);
    bad = scheduling(y, in(inst, NY), u, rho, err, sizeof err);
    for (j = 0; j < FB_NW; j++) z[j] = s->w[j];
    for (k = 0; k < NY; k++) z[FB_NW + k] = y[k];
    z[FB_NW + NY] = 1.0;
    for (k = 0; k < FB_NR; k++) {
        double r = 0.0;
        for (j = 0; j < NZ; j++) r += FB_MHJ[k][j] * z[j];
        if (bad) r = NAN;
        inst->v[VR_RESIDUAL[k]] = r;
        inst->v[VR_ALARM[k]] = fabs(r) > inst->v[VR_THRESHOLD[k]] ? 1.0 : 0.0;
    }
}

int model_exit_initialization(Instance *inst)
{
    FullBank *s = (FullBank *)inst->model;
    double substeps = inst->v[VR_SUBSTEPS];
    int k;
    if (!(substeps >= 1.0)) {
        rt_log(inst, ST_ERROR, "substeps: must be an integer >= 1, got %.0f", substeps);
        return ST_ERROR;
    }
    for (k = 0; k < FB_NR; k++) {
        double thr = inst->v[VR_THRESHOLD[k]];
        if (!(thr > 0.0)) {
            char value[40];
            rt_format_double(value, sizeof value, thr);
            rt_log(inst, ST_ERROR, "%s: must be positive, got %s", VARS[VR_THRESHOLD[k]].name, value);
            return ST_ERROR;
        }
    }
    for (k = 0; k < N_IN; k++) {
        if (!isfinite(in(inst, k))) {
            char value[40];
            rt_format_double(value, sizeof value, in(inst, k));
            rt_log(inst, ST_ERROR, "input %s: %s is not a finite number at initialisation", VARS[VR_IN[k]].name, value);
            return ST_ERROR;
        }
    }
    initial_state(inst, s);
    return ST_OK;
}

/* bound a^K / (K+1)! / (1 - a / (K+2)) of the series tail (design/fdi/filter_bank.py) */
static double truncation_bound(double a, int K)
{
    double f = 1.0;
    int k;
    if (a >= K + 2) return INFINITY;
    for (k = 2; k <= K + 1; k++) f *= (double)k;
    return pow(a, (double)K) / f / (1.0 - a / (K + 2));
}

/* w after dt with coef = [1, rho] and z = [w; y; 1] held: the exact zero-order hold */
static void zoh_step(FullBank *s, const double coef[FB_T], const double z[NZ], double dt)
{
    double A[FB_NW][FB_NW], c[FB_NW], a = 0.0, v[FB_NW], sum[FB_NW], nv[FB_NW];
    int i, j, t, substeps, terms, n, k;
    for (i = 0; i < FB_NW; i++) {
        double ci = 0.0;
        for (j = 0; j < FB_NW; j++) {
            double acc = 0.0;
            for (t = 0; t < FB_T; t++) acc += coef[t] * FB_NGF[t][i][j];
            A[i][j] = acc * dt;
        }
        for (j = FB_NW; j < NZ; j++) {
            double acc = 0.0;
            for (t = 0; t < FB_T; t++) acc += coef[t] * FB_NGF[t][i][j];
            ci += acc * z[j];
        }
        c[i] = ci * dt;
    }
    for (j = 0; j < FB_NW; j++) {
        double col = 0.0;
        for (i = 0; i < FB_NW; i++) col += fabs(A[i][j]);
        if (col > a) a = col;
    }
    substeps = a <= 1.0 ? 1 : (int)ceil(a);
    for (i = 0; i < FB_NW; i++) {
        for (j = 0; j < FB_NW; j++) A[i][j] /= substeps;
        c[i] /= substeps;
    }
    terms = 1;
    while (truncation_bound(a / substeps, terms) > ZOH_TOL) terms++;
    for (n = 0; n < substeps; n++) {
        for (i = 0; i < FB_NW; i++) {
            double acc = 0.0;
            for (j = 0; j < FB_NW; j++) acc += A[i][j] * s->w[j];
            v[i] = acc + c[i];
            sum[i] = v[i];
        }
        for (k = 2; k <= terms; k++) {
            for (i = 0; i < FB_NW; i++) {
                double acc = 0.0;
                for (j = 0; j < FB_NW; j++) acc += A[i][j] * v[j];
                nv[i] = acc / k;
            }
            for (i = 0; i < FB_NW; i++) {
                v[i] = nv[i];
                sum[i] += v[i];
            }
        }
        for (i = 0; i < FB_NW; i++) s->w[i] += sum[i];
    }
}

/* NominalActuators.step: the healthy actuators and engine over dt, commands and full-throttle thrust held */
static int nominal_step(Instance *inst, FullBank *s, double V, double h, double dt)
{
    int substeps = (int)inst->v[VR_SUBSTEPS], i, n;
    double hs = dt / substeps, h2 = 0.5 * hs, h6 = hs / 6.0, T_max, T, cmd, c1, c2, c3, c4;
    for (i = 0; i < 6; i++) {
        double lim = PLANT_DATA.pos_limit[i], rl = PLANT_DATA.rate_limit[i], bw = PLANT_DATA.bandwidth[i];
        double c = in(inst, NY + 9 + i), sp = s->nominal[1 + i], b1, b2, b3, b4;
        c = c > lim ? lim : (c < -lim ? -lim : c);
        for (n = 0; n < substeps; n++) {
            b1 = bw * (c - sp);
            b1 = b1 > rl ? rl : (b1 < -rl ? -rl : b1);
            b2 = bw * (c - (sp + h2 * b1));
            b2 = b2 > rl ? rl : (b2 < -rl ? -rl : b2);
            b3 = bw * (c - (sp + h2 * b2));
            b3 = b3 > rl ? rl : (b3 < -rl ? -rl : b3);
            b4 = bw * (c - (sp + hs * b3));
            b4 = b4 > rl ? rl : (b4 < -rl ? -rl : b4);
            sp = sp + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
            sp = sp > lim ? lim : (sp < -lim ? -lim : sp);
        }
        s->nominal[1 + i] = sp;
    }
    T_max = plant_full_thrust(&PLANT_DATA, &s->prop, V, atm_density(h));
    if (!isfinite(T_max)) return 1;
    T_max = T_max > 0.0 ? T_max : 0.0;
    cmd = in(inst, NY + 8);
    T = s->nominal[0];
    for (n = 0; n < substeps; n++) {
        c1 = engine_derivative(&PLANT_DATA, T, cmd, T_max);
        c2 = engine_derivative(&PLANT_DATA, T + h2 * c1, cmd, T_max);
        c3 = engine_derivative(&PLANT_DATA, T + h2 * c2, cmd, T_max);
        c4 = engine_derivative(&PLANT_DATA, T + hs * c3, cmd, T_max);
        T = T + h6 * (c1 + 2.0 * c2 + 2.0 * c3 + c4);
    }
    s->nominal[0] = T;
    return 0;
}

int model_do_step(Instance *inst, double t, double dt)
{
    FullBank *s = (FullBank *)inst->model;
    double y[NY], y_mid[NY], h, h_mid, u[7], u_mid[7], coef[FB_T], z[NZ];
    char err[400];
    int k;
    for (k = 0; k < NY; k++) y[k] = in(inst, k);
    h = in(inst, NY);
    current_u(inst, s, u);
    if (scheduling(y, h, u, coef + 1, err, sizeof err)) {       /* the point of t must be usable */
        rt_log(inst, ST_ERROR, "scheduling at t = %.6g s: %s", t, err);
        return ST_DISCARD;
    }
    if (s->has_previous && s->prev_dt == dt) {
        for (k = 0; k < NY; k++) y_mid[k] = 1.5 * y[k] - 0.5 * s->prev_y[k];
        h_mid = 1.5 * h - 0.5 * s->prev_h;
    } else {
        memcpy(y_mid, y, sizeof y);
        h_mid = h;
    }
    if (inst->v[VR_USE_COMMANDS] != 0.0) {
        if (nominal_step(inst, s, y[0], h, dt)) {
            rt_log(inst, ST_ERROR, "nominal engine at t = %.6g s: V or h outside the propulsion model's range", t);
            return ST_DISCARD;
        }
        for (k = 0; k < 7; k++) u_mid[k] = 0.5 * (u[k] + s->nominal[k]);
    } else {
        memcpy(u_mid, u, sizeof u);
    }
    coef[0] = 1.0;
    if (scheduling(y_mid, h_mid, u_mid, coef + 1, err, sizeof err)) {
        rt_log(inst, ST_ERROR, "scheduling at t = %.6g s: %s", t, err);
        return ST_DISCARD;
    }
    for (k = 0; k < FB_NW; k++) z[k] = s->w[k];
    for (k = 0; k < NY; k++) z[FB_NW + k] = y_mid[k];
    z[FB_NW + NY] = 1.0;
    zoh_step(s, coef, z, dt);
    s->has_previous = 1;
    s->prev_dt = dt;
    memcpy(s->prev_y, y, sizeof y);
    s->prev_h = h;
    return ST_OK;
}
