/*
 * Generic FMI 2.0 shim (Model Exchange and Co-Simulation in one binary) around two
 * CasADi-generated functions of an explicit ODE:
 *     xdot = tv_f(x, u, p, t)        y = tv_g(x, u, p, t)
 * Written once for every tendonvib model; the model-specific part is model_config.h
 * (sizes, start values, GUID) and model_functions.c (CasADi output).
 *
 * Value references: [0, NP) parameters, NP solver.maxStep, then NU inputs, NY outputs,
 * NX states and NX state derivatives.
 *
 * Co-Simulation holds the inputs over each step. A linear model (MODEL_LINEAR: xdot = A x +
 * B u + c, with A, B, c functions of the parameters, generated as tv_abc) steps by its exact
 * zero-order-hold discretisation, x <- Ad x + Bd [u; 1], with [Ad Bd] from the matrix
 * exponential of [[A B c]; 0] h (Van Loan), recomputed when h or a parameter changes. Other
 * models integrate with classical RK4 in equal substeps no longer than solver.maxStep.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model_config.h"

#ifndef casadi_real
#define casadi_real double
#endif
#ifndef casadi_int
#define casadi_int long long int
#endif

int tv_f(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem);
int tv_f_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw, casadi_int* sz_w);
int tv_g(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem);
int tv_g_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw, casadi_int* sz_w);

#if MODEL_LINEAR
int tv_abc(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem);
int tv_abc_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw, casadi_int* sz_w);
#define NM (NX + NU + 1) /* size of the augmented matrix [[A B c]; 0] */
#endif

#define VR_MAXSTEP (NP)
#define VR_U0 (NP + 1)
#define VR_Y0 (VR_U0 + NU)
#define VR_X0 (VR_Y0 + NY)
#define VR_DX0 (VR_X0 + NX)
#define NVR (VR_DX0 + NX)
#define ALEN(n) ((n) > 0 ? (n) : 1)

typedef struct {
    double x[ALEN(NX)];
    double u[ALEN(NU)];
    double p[ALEN(NP)];
    double max_step;
    double time;
} State;

typedef struct {
    State s;
    double y[ALEN(NY)];
    double dx[ALEN(NX)];
    int dirty; /* bit 0: outputs stale, bit 1: derivatives stale */
    fmi2Type type;
    fmi2String instance_name;
    const fmi2CallbackFunctions* cb;
    const casadi_real* arg[8];
    casadi_real* res[8];
    casadi_int* iw;
    casadi_real* w;
    double k[4][ALEN(NX)];
    double xt[ALEN(NX)];
#if MODEL_LINEAR
    double zoh_h;         /* step of the cached discretisation, 0: none */
    double phi[NM * NM];  /* expm([[A B c]; 0] h), column-major */
    double m1[NM * NM], m2[NM * NM], m3[NM * NM];
    double ua[NM];
#endif
} Instance;

static void log_error(Instance* c, const char* msg) {
    if (c && c->cb && c->cb->logger)
        c->cb->logger(c->cb->componentEnvironment, c->instance_name, fmi2Error, "error", msg);
}

static void rhs(Instance* c, const double* x, double t, double* dx) {
    c->arg[0] = x; c->arg[1] = c->s.u; c->arg[2] = c->s.p; c->arg[3] = &t;
    c->res[0] = dx;
    tv_f(c->arg, c->res, c->iw, c->w, 0);
}

/* Outputs and derivatives are evaluated lazily, each only when read after a change. */
static void update_outputs(Instance* c) {
    if (!(c->dirty & 1)) return;
    c->arg[0] = c->s.x; c->arg[1] = c->s.u; c->arg[2] = c->s.p; c->arg[3] = &c->s.time;
    c->res[0] = c->y;
    tv_g(c->arg, c->res, c->iw, c->w, 0);
    c->dirty &= ~1;
}

static void update_derivatives(Instance* c) {
    if (!(c->dirty & 2)) return;
    if (NX > 0) rhs(c, c->s.x, c->s.time, c->dx);
    c->dirty &= ~2;
}

static void rk4(Instance* c, double t, double h) {
    int i;
    rhs(c, c->s.x, t, c->k[0]);
    for (i = 0; i < NX; i++) c->xt[i] = c->s.x[i] + 0.5 * h * c->k[0][i];
    rhs(c, c->xt, t + 0.5 * h, c->k[1]);
    for (i = 0; i < NX; i++) c->xt[i] = c->s.x[i] + 0.5 * h * c->k[1][i];
    rhs(c, c->xt, t + 0.5 * h, c->k[2]);
    for (i = 0; i < NX; i++) c->xt[i] = c->s.x[i] + h * c->k[2][i];
    rhs(c, c->xt, t + h, c->k[3]);
    for (i = 0; i < NX; i++)
        c->s.x[i] += h / 6.0 * (c->k[0][i] + 2.0 * c->k[1][i] + 2.0 * c->k[2][i] + c->k[3][i]);
}

#if MODEL_LINEAR
/* c = a b for n x n column-major matrices */
static void matmul(int n, const double* a, const double* b, double* c) {
    int i, j, k;
    for (j = 0; j < n; j++)
        for (i = 0; i < n; i++) {
            double s = 0.0;
            for (k = 0; k < n; k++) s += a[i + k * n] * b[k + j * n];
            c[i + j * n] = s;
        }
}

/* Matrix exponential by scaling and squaring of a degree-18 Taylor polynomial: the scaled
 * matrix has infinity norm <= 1/4, so the truncation error is below 4^-19 / 19! ~ 1e-29. */
static void expm(int n, const double* a, double* out, double* t1, double* t2) {
    int i, j, k, s = 0;
    double norm = 0.0, scale;
    for (i = 0; i < n; i++) {
        double row = 0.0;
        for (j = 0; j < n; j++) row += fabs(a[i + j * n]);
        if (row > norm) norm = row;
    }
    while (norm / ldexp(1.0, s) > 0.25) s++;
    scale = ldexp(1.0, -s);
    /* Horner: out = I + A/1 (I + A/2 (I + ... (I + A/18))) */
    for (i = 0; i < n * n; i++) out[i] = 0.0;
    for (i = 0; i < n; i++) out[i + i * n] = 1.0;
    for (k = 18; k >= 1; k--) {
        for (i = 0; i < n * n; i++) t1[i] = a[i] * scale / (double)k;
        matmul(n, t1, out, t2);
        for (i = 0; i < n * n; i++) out[i] = t2[i];
        for (i = 0; i < n; i++) out[i + i * n] += 1.0;
    }
    for (k = 0; k < s; k++) {
        matmul(n, out, out, t2);
        for (i = 0; i < n * n; i++) out[i] = t2[i];
    }
}

static void discretise(Instance* c, double h) {
    int i, j;
    casadi_real* res[3];
    const casadi_real* arg[1];
    double Ab[NX * NX > 0 ? NX * NX : 1], Bb[NX * NU > 0 ? NX * NU : 1], cb[ALEN(NX)];
    arg[0] = c->s.p;
    res[0] = Ab; res[1] = Bb; res[2] = cb;
    tv_abc(arg, res, c->iw, c->w, 0);
    /* m3 = [[A B c]; 0] h */
    for (i = 0; i < NM * NM; i++) c->m3[i] = 0.0;
    for (j = 0; j < NX; j++)
        for (i = 0; i < NX; i++) c->m3[i + j * NM] = Ab[i + j * NX] * h;
    for (j = 0; j < NU; j++)
        for (i = 0; i < NX; i++) c->m3[i + (NX + j) * NM] = Bb[i + j * NX] * h;
    for (i = 0; i < NX; i++) c->m3[i + (NX + NU) * NM] = cb[i] * h;
    expm(NM, c->m3, c->phi, c->m1, c->m2);
    c->zoh_h = h;
}

static void zoh_step(Instance* c, double h) {
    int i, j;
    if (c->zoh_h != h) discretise(c, h);
    for (i = 0; i < NX; i++) c->ua[i] = c->s.x[i];
    for (j = 0; j < NU; j++) c->ua[NX + j] = c->s.u[j];
    c->ua[NX + NU] = 1.0;
    for (i = 0; i < NX; i++) {
        double s = 0.0;
        for (j = 0; j < NM; j++) s += c->phi[i + j * NM] * c->ua[j];
        c->xt[i] = s;
    }
    for (i = 0; i < NX; i++) c->s.x[i] = c->xt[i];
}
#endif

static void reset_values(Instance* c) {
    memcpy(c->s.p, P_START, sizeof(double) * ALEN(NP));
    memcpy(c->s.x, X_START, sizeof(double) * ALEN(NX));
    memset(c->s.u, 0, sizeof(c->s.u));
    c->s.max_step = MAX_STEP_START;
    c->s.time = 0.0;
    c->dirty = 3;
#if MODEL_LINEAR
    c->zoh_h = 0.0;
#endif
}

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)c; (void)on; (void)n; (void)cat;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String location,
                              const fmi2CallbackFunctions* cb, fmi2Boolean visible, fmi2Boolean logging) {
    casadi_int a, r, iw1, w1, iw2, w2;
    Instance* c;
    (void)location; (void)visible; (void)logging;
    if (!guid || strcmp(guid, MODEL_GUID) != 0) {
        if (cb && cb->logger)
            cb->logger(cb->componentEnvironment, name, fmi2Error, "error", "GUID does not match this binary");
        return NULL;
    }
    c = (Instance*)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    c->type = type;
    c->instance_name = name;
    c->cb = cb;
    tv_f_work(&a, &r, &iw1, &w1);
    tv_g_work(&a, &r, &iw2, &w2);
#if MODEL_LINEAR
    {
        casadi_int iw3, w3;
        tv_abc_work(&a, &r, &iw3, &w3);
        if (iw3 > iw1) iw1 = iw3;
        if (w3 > w1) w1 = w3;
    }
#endif
    c->iw = (casadi_int*)calloc((size_t)(iw1 > iw2 ? iw1 : iw2) + 1, sizeof(casadi_int));
    c->w = (casadi_real*)calloc((size_t)(w1 > w2 ? w1 : w2) + 1, sizeof(casadi_real));
    if (!c->iw || !c->w) { free(c->iw); free(c->w); free(c); return NULL; }
    reset_values(c);
    return c;
}

void fmi2FreeInstance(fmi2Component comp) {
    Instance* c = (Instance*)comp;
    if (!c) return;
    free(c->iw);
    free(c->w);
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stopDefined, fmi2Real stop) {
    Instance* c = (Instance*)comp;
    (void)tolDefined; (void)tol; (void)stopDefined; (void)stop;
    c->s.time = start;
    c->dirty = 3;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { ((Instance*)c)->dirty = 3; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { reset_values((Instance*)c); return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    Instance* c = (Instance*)comp;
    size_t i;
    for (i = 0; i < n; i++) {
        fmi2ValueReference v = vr[i];
        if (v >= VR_Y0 && v < VR_X0) update_outputs(c);
        else if (v >= VR_DX0 && v < NVR) update_derivatives(c);
        if (v < NP) value[i] = c->s.p[v];
        else if (v == VR_MAXSTEP) value[i] = c->s.max_step;
        else if (v < VR_Y0) value[i] = c->s.u[v - VR_U0];
        else if (v < VR_X0) value[i] = c->y[v - VR_Y0];
        else if (v < VR_DX0) value[i] = c->s.x[v - VR_X0];
        else if (v < NVR) value[i] = c->dx[v - VR_DX0];
        else { log_error(c, "fmi2GetReal: unknown value reference"); return fmi2Error; }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    Instance* c = (Instance*)comp;
    size_t i;
    for (i = 0; i < n; i++) {
        fmi2ValueReference v = vr[i];
        if (v < NP) {
            c->s.p[v] = value[i];
#if MODEL_LINEAR
            c->zoh_h = 0.0; /* parameters changed: discretise again */
#endif
        }
        else if (v == VR_MAXSTEP) {
            if (!(value[i] > 0.0)) { log_error(c, "solver.maxStep must be positive"); return fmi2Error; }
            c->s.max_step = value[i];
        }
        else if (v < VR_Y0) c->s.u[v - VR_U0] = value[i];
        else if (v >= VR_X0 && v < VR_DX0) c->s.x[v - VR_X0] = value[i];
        else { log_error(c, "fmi2SetReal: value reference is not settable"); return fmi2Error; }
    }
    c->dirty = 3;
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    (void)vr; (void)v; if (n) { log_error((Instance*)c, "no Integer variables"); return fmi2Error; } return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    (void)vr; (void)v; if (n) { log_error((Instance*)c, "no Boolean variables"); return fmi2Error; } return fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)vr; (void)v; if (n) { log_error((Instance*)c, "no String variables"); return fmi2Error; } return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    (void)vr; (void)v; if (n) { log_error((Instance*)c, "no Integer variables"); return fmi2Error; } return fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    (void)vr; (void)v; if (n) { log_error((Instance*)c, "no Boolean variables"); return fmi2Error; } return fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)vr; (void)v; if (n) { log_error((Instance*)c, "no String variables"); return fmi2Error; } return fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate* state) {
    Instance* c = (Instance*)comp;
    State* s = *state ? (State*)*state : (State*)malloc(sizeof(State));
    if (!s) return fmi2Error;
    *s = c->s;
    *state = s;
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate state) {
    Instance* c = (Instance*)comp;
    if (!state) return fmi2Error;
    c->s = *(State*)state;
    c->dirty = 3;
#if MODEL_LINEAR
    c->zoh_h = 0.0;
#endif
    return fmi2OK;
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* state) {
    (void)c;
    if (state && *state) { free(*state); *state = NULL; }
    return fmi2OK;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t* size) {
    (void)c; (void)state; *size = sizeof(State); return fmi2OK;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte buf[], size_t size) {
    (void)c;
    if (size < sizeof(State) || !state) return fmi2Error;
    memcpy(buf, state, sizeof(State));
    return fmi2OK;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte buf[], size_t size, fmi2FMUstate* state) {
    (void)c;
    if (size != sizeof(State)) return fmi2Error;
    if (!*state) *state = malloc(sizeof(State));
    if (!*state) return fmi2Error;
    memcpy(*state, buf, sizeof(State));
    return fmi2OK;
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference a[], size_t na,
                                        const fmi2ValueReference b[], size_t nb, const fmi2Real dv[], fmi2Real df[]) {
    (void)a; (void)na; (void)b; (void)nb; (void)dv; (void)df;
    log_error((Instance*)c, "directional derivatives are not provided");
    return fmi2Error;
}

/* Model Exchange */
fmi2Status fmi2EnterEventMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo* info) {
    (void)c;
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSet, fmi2Boolean* enter, fmi2Boolean* term) {
    (void)c; (void)noSet; *enter = fmi2False; *term = fmi2False; return fmi2OK;
}
fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real t) {
    Instance* c = (Instance*)comp; c->s.time = t; c->dirty = 3; return fmi2OK;
}
fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx) {
    Instance* c = (Instance*)comp;
    if (nx != NX) { log_error(c, "wrong number of states"); return fmi2Error; }
    if (NX) memcpy(c->s.x, x, sizeof(double) * nx);
    c->dirty = 3;
    return fmi2OK;
}
fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real dx[], size_t nx) {
    Instance* c = (Instance*)comp;
    if (nx != NX) { log_error(c, "wrong number of states"); return fmi2Error; }
    update_derivatives(c);
    if (NX) memcpy(dx, c->dx, sizeof(double) * nx);
    return fmi2OK;
}
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) {
    (void)c; (void)z; return nz == 0 ? fmi2OK : fmi2Error;
}
fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx) {
    Instance* c = (Instance*)comp;
    if (nx != NX) { log_error(c, "wrong number of states"); return fmi2Error; }
    if (NX) memcpy(x, c->s.x, sizeof(double) * nx);
    return fmi2OK;
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real xn[], size_t nx) {
    size_t i; (void)c;
    for (i = 0; i < nx; i++) xn[i] = 1.0;
    return fmi2OK;
}

/* Co-Simulation */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[]) {
    (void)vr; (void)n; (void)order; (void)v;
    log_error((Instance*)c, "input derivatives are not supported");
    return fmi2Error;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[]) {
    (void)vr; (void)n; (void)order; (void)v;
    log_error((Instance*)c, "output derivatives are not supported");
    return fmi2Error;
}
fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance* c = (Instance*)comp;
    long n, i;
    double dt;
    (void)noSetPrior;
    if (h < 0.0) { log_error(c, "negative communication step"); return fmi2Error; }
#if MODEL_LINEAR
    (void)n; (void)i; (void)dt;
    if (h > 0.0) zoh_step(c, h);
#else
    n = (long)ceil(h / c->s.max_step - 1e-9);
    if (n < 1) n = 1;
    dt = h / (double)n;
    /* substep times are t + i*dt, computed from the index: no drift */
    for (i = 0; i < n && NX > 0; i++) rk4(c, t + (double)i * dt, dt);
#endif
    c->s.time = t + h;
    c->dirty = 3;
    return fmi2OK;
}
fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status* v) { (void)c; (void)k; (void)v; return fmi2Discard; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real* v) {
    Instance* ci = (Instance*)c;
    if (k == fmi2LastSuccessfulTime) { *v = ci->s.time; return fmi2OK; }
    return fmi2Discard;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer* v) { (void)c; (void)k; (void)v; return fmi2Discard; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean* v) { (void)c; (void)k; (void)v; return fmi2Discard; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String* v) { (void)c; (void)k; (void)v; return fmi2Discard; }
