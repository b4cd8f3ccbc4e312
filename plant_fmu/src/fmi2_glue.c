/*
 * FMI 2.0 entry points (Model Exchange and Co-Simulation in one binary).
 * Generic glue only: the instance life cycle and its modes, FMU states,
 * logging, argument checks.  What a value reference means, the parameters'
 * defaults and checks are the model's (variables.c, value references in
 * vrefs.h), the state layout too (states.c), the equations in model.c and
 * the device files.
 *
 * Every failure returns fmi2Error after logging one message that names the
 * variable and the value (non-finite inputs, bad parameters, an opening
 * that would island the network, a singular network).  The instance then
 * keeps its last good state: fmi2SetFMUstate can bring back an earlier one.
 *
 * The FMI 2.0 instance state machine is a table (FUNCTIONS below, as the
 * Modelica Reference FMUs have it): for each function the modes it may be
 * called in, a bit mask checked by the one statement that begins it
 * (BEGIN), with the NULL component and the interface (Model Exchange or
 * Co-Simulation).  In short: parameters only before initialization ends;
 * fmi2DoStep only in step mode (initialized, not terminated, not after a
 * failed step); the Model Exchange calls only after initialization; after
 * fmi2Terminate only the fmi2Get* calls, fmi2Reset and fmi2FreeInstance.
 * A refused call changes nothing.  A refused input or parameter leaves the
 * instance usable; a failed step (the integration itself failed: divergence
 * guard, singular network, scheduled islanding) puts it in the error state
 * with the state of the step's start, from which fmi2SetFMUstate or
 * fmi2Reset bring it back.  A NULL component is fmi2Error (nothing can be
 * logged without the instance's logger).
 *
 * Co-simulation steps: a step starts at the instance's own time (within
 * COMM_T_TOL_ABS + COMM_T_TOL_REL |t| = 1e-9 s + 1e-12 |t|) and needs at
 * most COMM_MAX_SUBSTEPS (model.h: 10000) internal steps of
 * solver.step_size (itself at most STEP_SIZE_MAX, model.h: 0.01 s); other
 * steps are refused, a long one to be split by the caller.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"
#include "model.h"

/* Modes of an instance.  M_ERROR: a step failed (state of the step's start
 * kept); M_BROKEN: fmi2Reset could not rebuild the model, only fmi2Reset
 * and fmi2FreeInstance remain. */
enum { M_INSTANTIATED, M_INIT, M_EVENT, M_CT, M_STEP, M_TERMINATED, M_ERROR, M_BROKEN, N_MODES };

#define BIT(mode) (1u << (mode))
#define S_ALL (BIT(N_MODES) - 1u)
#define S_BEFORE_INIT (BIT(M_INSTANTIATED) | BIT(M_INIT))
#define S_RUNNING (BIT(M_EVENT) | BIT(M_CT) | BIT(M_STEP))
#define S_GET (S_BEFORE_INIT | S_RUNNING | BIT(M_TERMINATED) | BIT(M_ERROR))
#define S_SET (S_BEFORE_INIT | S_RUNNING)
/* Discrete inputs change the equations at once: not in continuous-time
 * mode, where the importer's integrator assumes a smooth right-hand side
 * (FMI 2.0: enter event mode first). */
#define S_SET_DISCRETE (S_BEFORE_INIT | BIT(M_EVENT) | BIT(M_STEP))
#define S_ME (BIT(M_EVENT) | BIT(M_CT))
#define S_ME_GET (S_ME | BIT(M_TERMINATED) | BIT(M_ERROR))

static const char *const mode_name[N_MODES] = {
    "the instantiated state", "initialization mode", "event mode", "continuous-time mode", "step mode",
    "the terminated state", "the error state", "the broken state"};

#define AFTER_INSTANTIATE "after fmi2Instantiate or fmi2Reset"
#define INTACT "while the model is intact"
#define SET_WHEN "before fmi2Terminate, and not after a failed step"
#define SET_DISCRETE_WHEN "before fmi2Terminate, in event mode for Model Exchange, not after a failed step"
#define ME_AFTER_INIT "after fmi2ExitInitializationMode, before fmi2Terminate"
#define ME_GET_WHEN "after fmi2ExitInitializationMode"

/* Every FMI function that takes a component: the modes it may be called in,
 * its interface (ANY, ME: Model Exchange only, CS: Co-Simulation only) and
 * those modes in words for the refusal.  S_ALL functions check their
 * arguments only (the status queries, the FMU-state buffers, the functions
 * that always refuse). */
#define FUNCTIONS(X) \
    X(SetDebugLogging,              S_ALL,               ANY, "") \
    X(SetupExperiment,              BIT(M_INSTANTIATED), ANY, AFTER_INSTANTIATE) \
    X(EnterInitializationMode,      BIT(M_INSTANTIATED), ANY, AFTER_INSTANTIATE) \
    X(ExitInitializationMode,       BIT(M_INIT),         ANY, "after fmi2EnterInitializationMode") \
    /* also from the error state: ending a run after a failed step is not a second error */ \
    X(Terminate,                    S_RUNNING | BIT(M_ERROR), ANY, "after fmi2ExitInitializationMode") \
    X(Reset,                        S_ALL,               ANY, "") \
    X(GetReal,                      S_GET,               ANY, INTACT) \
    X(GetInteger,                   S_GET,               ANY, INTACT) \
    X(GetBoolean,                   S_GET,               ANY, INTACT) \
    X(GetString,                    S_GET,               ANY, INTACT) \
    X(SetReal,                      S_SET,               ANY, SET_WHEN) \
    X(SetInteger,                   S_SET_DISCRETE,      ANY, SET_DISCRETE_WHEN) \
    X(SetBoolean,                   S_SET_DISCRETE,      ANY, SET_DISCRETE_WHEN) \
    X(SetString,                    S_SET,               ANY, SET_WHEN) \
    X(GetFMUstate,                  S_GET,               ANY, INTACT) \
    X(SetFMUstate,                  S_BEFORE_INIT | S_RUNNING | BIT(M_ERROR), ANY, "before fmi2Terminate") \
    X(FreeFMUstate,                 S_ALL,               ANY, "") \
    X(SerializedFMUstateSize,       S_ALL,               ANY, "") \
    X(SerializeFMUstate,            S_ALL,               ANY, "") \
    X(DeSerializeFMUstate,          S_ALL,               ANY, "") \
    X(GetDirectionalDerivative,     S_ALL,               ANY, "") \
    X(EnterEventMode,               S_ME,                ME,  ME_AFTER_INIT) \
    X(NewDiscreteStates,            BIT(M_EVENT),        ME,  "in event mode") \
    X(EnterContinuousTimeMode,      S_ME,                ME,  ME_AFTER_INIT) \
    X(CompletedIntegratorStep,      BIT(M_CT),           ME,  "in continuous-time mode") \
    X(SetTime,                      S_ME,                ME,  ME_AFTER_INIT) \
    X(SetContinuousStates,          S_ME,                ME,  ME_AFTER_INIT) \
    X(GetDerivatives,               S_ME_GET,            ME,  ME_GET_WHEN) \
    X(GetEventIndicators,           S_ME_GET,            ME,  ME_GET_WHEN) \
    X(GetContinuousStates,          S_ME_GET,            ME,  ME_GET_WHEN) \
    X(GetNominalsOfContinuousStates, S_ME_GET,           ME,  ME_GET_WHEN) \
    X(SetRealInputDerivatives,      S_ALL,               ANY, "") \
    X(GetRealOutputDerivatives,     S_ALL,               ANY, "") \
    X(DoStep,                       BIT(M_STEP),         CS,  "in step mode: after a successful " \
                                                              "fmi2ExitInitializationMode, before fmi2Terminate") \
    X(CancelStep,                   S_ALL,               ANY, "") \
    X(GetStatus,                    S_ALL,               ANY, "") \
    X(GetRealStatus,                S_ALL,               ANY, "") \
    X(GetIntegerStatus,             S_ALL,               ANY, "") \
    X(GetBooleanStatus,             S_ALL,               ANY, "") \
    X(GetStringStatus,              S_ALL,               ANY, "")

enum { IF_ANY, IF_ME, IF_CS };

#define AS_ENUM(f, modes, iface, when) F_##f,
enum { FUNCTIONS(AS_ENUM) N_FUNCTIONS };
#undef AS_ENUM

typedef struct { const char *name; unsigned modes; int iface; const char *when; } Rule;

#define AS_RULE(f, modes, iface, when) {"fmi2" #f, (modes), IF_##iface, when},
static const Rule RULES[N_FUNCTIONS] = { FUNCTIONS(AS_RULE) };
#undef AS_RULE

/* A master's currentCommunicationPoint must equal the instance's time to
 * within COMM_T_TOL_ABS + COMM_T_TOL_REL |t| s.  Masters compute t + h, or
 * k h, or t_ns / 1e9 (fmpy: the next output point minus the current one,
 * then that point): they differ from the instance's t + h by a few units in
 * the last place (2.2e-16 |t|), and the instance takes the master's t at
 * every step, so the difference never accumulates.  1e-9 s is also the
 * event logic's resolution (EV_EPS in model.c): a master within it cannot
 * move a step across a scheduled event. */
#define COMM_T_TOL_ABS 1e-9
#define COMM_T_TOL_REL 1e-12

typedef struct {
    Model m;
    fmi2CallbackFunctions cb;
    char name[128];
    char oppath[1024];
    fmi2Type type;
    int mode, logging;
} Inst;

/* An FMU state: the evolution data, the trip line's name and the mode it
 * was taken in (so that a state restored into a fresh instance can step). */
typedef struct { Dyn d; char st_line[NAME_LEN]; int mode; } Saved;

/* Memory through the importer's callbacks (FMI 2.0 default), else the C library. */
static void *mem_alloc(const fmi2CallbackFunctions *cb, size_t n)
{
    return (cb && cb->allocateMemory) ? cb->allocateMemory(1, n) : calloc(1, n);
}

static void mem_free(const fmi2CallbackFunctions *cb, void *p)
{
    if (!p) return;
    if (cb && cb->freeMemory) cb->freeMemory(p); else free(p);
}

static void logmsg(Inst *s, fmi2Status st, const char *cat, const char *fmt, ...)
{
    if (!s->cb.logger) return;
    if (st == fmi2OK && !s->logging) return;
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    s->cb.logger(s->cb.componentEnvironment, s->name, st, cat, "%s", buf);
}

static fmi2Status fail(Inst *s, const char *fmt, ...)
{
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    logmsg(s, fmi2Error, "logStatusError", "%s", buf);
    return fmi2Error;
}

static fmi2Status model_fail(Inst *s, const char *where)
{
    return fail(s, "%s at t = %g: %s", where, s->m.d.t, s->m.msg);
}

/* May function f be called on this instance (its interface, its mode)?
 * If not, log why and what would make it allowed. */
static int allowed(Inst *s, int f)
{
    const Rule *r = &RULES[f];
    if (r->iface == IF_ME && s->type != fmi2ModelExchange) {
        fail(s, "%s is a Model Exchange function; this is a co-simulation instance", r->name);
        return 0;
    }
    if (r->iface == IF_CS && s->type != fmi2CoSimulation) {
        fail(s, "%s is a Co-Simulation function; this is a Model Exchange instance", r->name);
        return 0;
    }
    if (r->modes & BIT(s->mode)) return 1;
    const char *hint = "";
    if (s->mode == M_INIT) hint = "; fmi2ExitInitializationMode has not succeeded";
    else if (s->mode == M_TERMINATED) hint = "; after fmi2Terminate only fmi2Get*, fmi2Reset and fmi2FreeInstance";
    else if (s->mode == M_ERROR) hint = "; a step failed: restore a good state with fmi2SetFMUstate, or fmi2Reset";
    else if (s->mode == M_BROKEN) hint = "; fmi2Reset failed: only fmi2Reset and fmi2FreeInstance";
    fail(s, "%s is not allowed in %s (only %s)%s", r->name, mode_name[s->mode], r->when, hint);
    return 0;
}

/* The first statement of every function with a component: a NULL component
 * is an error (no logger to say so), then the table's rule for function f. */
#define BEGIN(f) \
    Inst *s = (Inst *)c; \
    if (!s || !allowed(s, F_##f)) return fmi2Error

/* The value-reference and value arrays of a get or set call. */
#define NEED_ARRAYS(f, vr, nvr, value) \
    if ((nvr) && (!(vr) || !(value))) return fail(s, "fmi2" #f ": null value-reference or value array")

/* A refusal of the model's variable accessors (variables.c), logged after
 * the function's name; a failed evaluation with the time. */
static fmi2Status var_fail(Inst *s, int f, int rc)
{
    if (rc == VAR_EVAL_FAILED) return model_fail(s, RULES[f].name);
    return fail(s, "%s: %s", RULES[f].name, s->m.msg);
}

static int parameters_open(const Inst *s) { return (S_BEFORE_INIT & BIT(s->mode)) != 0; }

/* file:///a%20b/c -> /a b/c */
static int uri_to_path(const char *uri, char *out, size_t n)
{
    const char *p = uri;
    if (!strncmp(p, "file://", 7)) {
        p += 7;
        if (strncmp(p, "localhost/", 10) == 0) p += 9;
    } else if (!strncmp(p, "file:", 5)) p += 5;
    size_t k = 0;
    while (*p && k + 1 < n) {
        if (p[0] == '%' && p[1] && p[2]) {
            char hex[3] = {p[1], p[2], 0};
            out[k++] = (char)strtol(hex, NULL, 16);
            p += 3;
        } else out[k++] = *p++;
    }
    out[k] = 0;
    return *p ? -1 : 0;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)visible;
    if (!functions || !instanceName) return NULL;
    Inst *s = mem_alloc(functions, sizeof(Inst));
    if (!s) return NULL;
    s->cb = *functions;
    snprintf(s->name, sizeof s->name, "%s", instanceName);
    s->type = fmuType;
    s->logging = loggingOn;
    if (!fmuResourceLocation || uri_to_path(fmuResourceLocation, s->oppath, sizeof s->oppath - 32)) {
        fail(s, "fmi2Instantiate: bad resource location '%s'", fmuResourceLocation ? fmuResourceLocation : "(null)");
        mem_free(functions, s);
        return NULL;
    }
    size_t L = strlen(s->oppath);
    if (L && s->oppath[L - 1] == '/') s->oppath[--L] = 0;
    strcat(s->oppath, "/operating_point.txt");
    if (model_load(&s->m, s->oppath)) {
        fail(s, "fmi2Instantiate: %s", s->m.msg);
        model_free(&s->m);
        mem_free(functions, s);
        return NULL;
    }
    if (fmuGUID && strcmp(fmuGUID, s->m.c.guid) != 0) {
        fail(s, "fmi2Instantiate: GUID %s does not match the resources' %s", fmuGUID, s->m.c.guid);
        model_free(&s->m);
        mem_free(functions, s);
        return NULL;
    }
    s->mode = M_INSTANTIATED;
    logmsg(s, fmi2OK, "logEvents", "instantiated: %d buses, %d branches, %d machines, %d states",
           s->m.c.nbus, s->m.c.nbr, s->m.c.nmach, s->m.c.nx);
    return s;
}

void fmi2FreeInstance(fmi2Component c)
{
    Inst *s = c;
    if (!s) return;
    model_free(&s->m);
    fmi2CallbackFunctions cb = s->cb;
    mem_free(&cb, s);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n, const fmi2String cats[])
{
    (void)n; (void)cats;
    BEGIN(SetDebugLogging);
    s->logging = loggingOn;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean stopDef, fmi2Real tstop)
{
    (void)tolDef; (void)tol; (void)stopDef; (void)tstop;
    BEGIN(SetupExperiment);
    if (!isfinite(t0)) return fail(s, "fmi2SetupExperiment: start time %g is not finite", t0);
    s->m.d.t = t0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    BEGIN(EnterInitializationMode);
    s->mode = M_INIT;
    return fmi2OK;
}

/* A refusal leaves the instance in initialization mode: nothing has been
 * applied, the parameters can be corrected and the call repeated. */
fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    BEGIN(ExitInitializationMode);
    Model *m = &s->m;
    if (model_check_parameters(m)) return fail(s, "%s", m->msg);
    m->eval_valid = 0;
    if (model_apply_schedule(m, m->d.t)) return model_fail(s, "fmi2ExitInitializationMode");
    if (model_eval(m)) return model_fail(s, "fmi2ExitInitializationMode");
    s->mode = (s->type == fmi2ModelExchange) ? M_EVENT : M_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    BEGIN(Terminate);
    s->mode = M_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    BEGIN(Reset);
    if (model_load(&s->m, s->oppath)) {
        s->mode = M_BROKEN;    /* the model was cleared and could not be rebuilt */
        return fail(s, "fmi2Reset: %s", s->m.msg);
    }
    s->mode = M_INSTANTIATED;
    return fmi2OK;
}

/* ---- Variables by value reference: dispatched to the model (variables.c) --- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    BEGIN(GetReal);
    NEED_ARRAYS(GetReal, vr, nvr, value);
    for (size_t i = 0; i < nvr; i++) {
        int rc = model_get_real(&s->m, vr[i], &value[i]);
        if (rc) return var_fail(s, F_GetReal, rc);
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    BEGIN(SetReal);
    NEED_ARRAYS(SetReal, vr, nvr, value);
    for (size_t i = 0; i < nvr; i++) {
        int rc = model_set_real(&s->m, vr[i], value[i], parameters_open(s));
        if (rc) return var_fail(s, F_SetReal, rc);
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    BEGIN(GetInteger);
    NEED_ARRAYS(GetInteger, vr, nvr, value);
    for (size_t i = 0; i < nvr; i++) {
        int v, rc = model_get_integer(&s->m, vr[i], &v);
        if (rc) return var_fail(s, F_GetInteger, rc);
        value[i] = v;
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    BEGIN(SetInteger);
    NEED_ARRAYS(SetInteger, vr, nvr, value);
    for (size_t i = 0; i < nvr; i++) {
        int rc = model_set_integer(&s->m, vr[i], value[i], parameters_open(s));
        if (rc) return var_fail(s, F_SetInteger, rc);
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    BEGIN(GetBoolean);
    NEED_ARRAYS(GetBoolean, vr, nvr, value);
    for (size_t i = 0; i < nvr; i++) {
        int v, rc = model_get_boolean(&s->m, vr[i], &v);
        if (rc) return var_fail(s, F_GetBoolean, rc);
        value[i] = v;
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    BEGIN(SetBoolean);
    NEED_ARRAYS(SetBoolean, vr, nvr, value);
    for (size_t i = 0; i < nvr; i++) {
        int rc = model_set_boolean(&s->m, vr[i], value[i]);
        if (rc) return var_fail(s, F_SetBoolean, rc);
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    BEGIN(GetString);
    NEED_ARRAYS(GetString, vr, nvr, value);
    for (size_t i = 0; i < nvr; i++) {
        int rc = model_get_string(&s->m, vr[i], &value[i]);
        if (rc) return var_fail(s, F_GetString, rc);
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    BEGIN(SetString);
    NEED_ARRAYS(SetString, vr, nvr, value);
    for (size_t i = 0; i < nvr; i++) {
        int rc = model_set_string(&s->m, vr[i], value[i], parameters_open(s));
        if (rc) return var_fail(s, F_SetString, rc);
    }
    return fmi2OK;
}

/* ---- FMU state ---------------------------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    BEGIN(GetFMUstate);
    if (!state) return fail(s, "fmi2GetFMUstate: null pointer");
    Saved *p = *state ? (Saved *)*state : mem_alloc(&s->cb, sizeof(Saved));
    if (!p) return fail(s, "fmi2GetFMUstate: out of memory");
    p->d = s->m.d;
    memcpy(p->st_line, s->m.st_line, NAME_LEN);
    p->mode = s->mode;
    *state = p;
    return fmi2OK;
}

/* The mode after restoring a state saved in mode `saved`: a state from
 * before initialization brings that mode back (its parameters are still to
 * be checked by fmi2ExitInitializationMode); an initialized one (saved
 * while stepping, terminated or after a failed step: its evolution data are
 * the last good ones) makes this instance initialized -- step mode for
 * co-simulation, event mode for Model Exchange unless it is in
 * continuous-time mode already. */
static int mode_after_restore(const Inst *s, int saved)
{
    if (saved == M_INSTANTIATED || saved == M_INIT) return saved;
    if (s->type == fmi2CoSimulation) return M_STEP;
    return s->mode == M_CT ? M_CT : M_EVENT;
}

/* The instance's time becomes the state's: a co-simulation master goes on
 * from there (rollback). */
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    BEGIN(SetFMUstate);
    if (!state) return fail(s, "fmi2SetFMUstate: null state");
    const Saved *p = state;
    if (p->mode < 0 || p->mode >= N_MODES || p->mode == M_BROKEN)
        return fail(s, "fmi2SetFMUstate: not a state of this FMU (mode %d)", p->mode);
    s->m.d = p->d;
    memcpy(s->m.st_line, p->st_line, NAME_LEN);
    s->mode = mode_after_restore(s, p->mode);
    s->m.eval_valid = s->m.out_valid = 0;   /* the network cache checks its own topology key */
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    BEGIN(FreeFMUstate);
    if (state && *state) { mem_free(&s->cb, *state); *state = NULL; }
    return fmi2OK;
}

/* Version tag of serialized states (bumped when Saved changes). */
#define SER_MAGIC 0x1A7EA69u

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    (void)state;
    BEGIN(SerializedFMUstateSize);
    if (!size) return fail(s, "fmi2SerializedFMUstateSize: null pointer");
    *size = sizeof(unsigned) + sizeof(Saved);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    BEGIN(SerializeFMUstate);
    if (!state || !bytes) return fail(s, "fmi2SerializeFMUstate: null state or buffer");
    if (size < sizeof(unsigned) + sizeof(Saved)) return fail(s, "fmi2SerializeFMUstate: buffer too small");
    unsigned magic = SER_MAGIC;
    memcpy(bytes, &magic, sizeof magic);
    memcpy(bytes + sizeof magic, state, sizeof(Saved));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{
    BEGIN(DeSerializeFMUstate);
    unsigned magic;
    if (!bytes || !state) return fail(s, "fmi2DeSerializeFMUstate: null buffer or state");
    if (size != sizeof(unsigned) + sizeof(Saved)) return fail(s, "fmi2DeSerializeFMUstate: wrong size %zu", size);
    memcpy(&magic, bytes, sizeof magic);
    if (magic != SER_MAGIC) return fail(s, "fmi2DeSerializeFMUstate: not a state of this FMU");
    Saved *p = mem_alloc(&s->cb, sizeof(Saved));
    if (!p) return fail(s, "fmi2DeSerializeFMUstate: out of memory");
    memcpy(p, bytes + sizeof magic, sizeof(Saved));
    *state = p;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vu[], size_t nu,
                                        const fmi2ValueReference vk[], size_t nk, const fmi2Real dvk[], fmi2Real dvu[])
{
    (void)vu; (void)nu; (void)vk; (void)nk; (void)dvk; (void)dvu;
    BEGIN(GetDirectionalDerivative);
    return fail(s, "fmi2GetDirectionalDerivative is not provided (providesDirectionalDerivative = false)");
}

/* ---- Model Exchange ----------------------------------------------------- */

fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    BEGIN(EnterEventMode);
    s->mode = M_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *ev)
{
    BEGIN(NewDiscreteStates);
    if (!ev) return fail(s, "fmi2NewDiscreteStates: null event info");
    if (model_apply_schedule(&s->m, s->m.d.t)) return model_fail(s, "fmi2NewDiscreteStates");
    double te = model_next_event(&s->m, s->m.d.t);
    ev->newDiscreteStatesNeeded = fmi2False;
    ev->terminateSimulation = fmi2False;
    ev->nominalsOfContinuousStatesChanged = fmi2False;
    ev->valuesOfContinuousStatesChanged = fmi2False;
    ev->nextEventTimeDefined = isfinite(te) ? fmi2True : fmi2False;
    ev->nextEventTime = isfinite(te) ? te : 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    BEGIN(EnterContinuousTimeMode);
    s->mode = M_CT;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSet, fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminate)
{
    (void)noSet;
    BEGIN(CompletedIntegratorStep);
    if (!enterEventMode || !terminate) return fail(s, "fmi2CompletedIntegratorStep: null pointer");
    *enterEventMode = fmi2False;
    *terminate = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t)
{
    BEGIN(SetTime);
    if (!isfinite(t)) return fail(s, "fmi2SetTime: t = %g is not finite", t);
    s->m.d.t = t;
    return fmi2OK;
}

/* Event mode too (FMI 2.0 asks for continuous-time mode): perturbing the
 * states right after initialization, as a linearization does, is harmless
 * in a model whose discrete states change only at scheduled times. */
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    BEGIN(SetContinuousStates);
    if ((int)nx != s->m.c.nx) return fail(s, "fmi2SetContinuousStates: %zu states given, the model has %d", nx, s->m.c.nx);
    if (!x) return fail(s, "fmi2SetContinuousStates: null pointer");
    for (size_t i = 0; i < nx; i++)
        if (!isfinite(x[i])) return fail(s, "fmi2SetContinuousStates: state %zu = %g is not finite", i, x[i]);
    memcpy(s->m.d.x, x, nx * sizeof(double));
    s->m.eval_valid = s->m.out_valid = 0;
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx)
{
    BEGIN(GetDerivatives);
    if ((int)nx != s->m.c.nx) return fail(s, "fmi2GetDerivatives: %zu asked, the model has %d states", nx, s->m.c.nx);
    if (!dx) return fail(s, "fmi2GetDerivatives: null pointer");
    if (model_ensure_eval(&s->m)) return model_fail(s, "fmi2GetDerivatives");
    memcpy(dx, s->m.dx, nx * sizeof(double));
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz)
{
    (void)z;
    BEGIN(GetEventIndicators);
    return nz == 0 ? fmi2OK : fail(s, "fmi2GetEventIndicators: the model has no event indicators");
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    BEGIN(GetContinuousStates);
    if ((int)nx != s->m.c.nx) return fail(s, "fmi2GetContinuousStates: %zu asked, the model has %d states", nx, s->m.c.nx);
    if (!x) return fail(s, "fmi2GetContinuousStates: null pointer");
    memcpy(x, s->m.d.x, nx * sizeof(double));
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    BEGIN(GetNominalsOfContinuousStates);
    if ((int)nx != s->m.c.nx) return fail(s, "fmi2GetNominalsOfContinuousStates: %zu asked, the model has %d states", nx, s->m.c.nx);
    if (!x_nominal) return fail(s, "fmi2GetNominalsOfContinuousStates: null pointer");
    for (size_t i = 0; i < nx; i++) x_nominal[i] = 1.0;
    return fmi2OK;
}

/* ---- Co-Simulation ------------------------------------------------------ */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    BEGIN(SetRealInputDerivatives);
    return fail(s, "fmi2SetRealInputDerivatives: input interpolation is not supported");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    BEGIN(GetRealOutputDerivatives);
    return fail(s, "fmi2GetRealOutputDerivatives: not supported");
}

/* A step starts where the instance is: at its last step's end, its start
 * time, or the time of a state restored by fmi2SetFMUstate.  Anything else
 * would integrate from a state that belongs to another time (backwards, or
 * jumping over scheduled events). */
static int check_comm_point(Inst *s, double t)
{
    double tol = COMM_T_TOL_ABS + COMM_T_TOL_REL * fabs(s->m.d.t);
    if (fabs(t - s->m.d.t) <= tol) return 0;
    fail(s, "fmi2DoStep: currentCommunicationPoint = %.17g s is not the instance's time %.17g s (difference "
         "%.3g s, tolerance %.3g s): a step starts where the last one ended (or at the time of a state "
         "restored by fmi2SetFMUstate)", t, s->m.d.t, t - s->m.d.t, tol);
    return -1;
}

/* The work of one call is bounded: a communication step needing more than
 * COMM_MAX_SUBSTEPS internal steps would block the caller for minutes. */
static int check_comm_step(Inst *s, double h)
{
    double n = model_substeps(&s->m, h);
    if (n <= COMM_MAX_SUBSTEPS) return 0;
    fail(s, "fmi2DoStep: communication step %g s would need %.3g internal steps of solver.step_size = %g s, "
         "more than the limit of %d per call (a step of at most %g s): split it into shorter doStep calls",
         h, n, s->m.d.h, COMM_MAX_SUBSTEPS, COMM_MAX_SUBSTEPS * s->m.d.h);
    return -1;
}

/* Refused arguments change nothing; a failed integration restores the
 * state of the step's start and leaves the instance in the error state. */
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior)
{
    (void)noSetPrior;
    BEGIN(DoStep);
    if (!(isfinite(t) && isfinite(h) && h > 0.0))
        return fail(s, "fmi2DoStep: communication point %g, step %g: the step must be finite and positive", t, h);
    if (check_comm_point(s, t) || check_comm_step(s, h)) return fmi2Error;
    Dyn save = s->m.d;
    if (model_do_step(&s->m, t, h)) {
        fmi2Status st = fail(s, "fmi2DoStep from t = %.9g s by %g s failed: %s; the state of t = %.9g s is kept "
                             "and the instance is in the error state (fmi2SetFMUstate or fmi2Reset to go on)",
                             t, h, s->m.msg, save.t);
        s->m.d = save;            /* keep the last good state */
        s->m.eval_valid = s->m.out_valid = 0;
        s->mode = M_ERROR;
        return st;
    }
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    BEGIN(CancelStep);
    return fail(s, "fmi2CancelStep: steps are synchronous");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v)
{
    (void)k; (void)v;
    BEGIN(GetStatus);
    return fail(s, "fmi2GetStatus: steps are synchronous, there is no status to ask for");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v)
{
    BEGIN(GetRealStatus);
    if (!v) return fail(s, "fmi2GetRealStatus: null pointer");
    if (k == fmi2LastSuccessfulTime) { *v = s->m.d.t; return fmi2OK; }
    return fail(s, "fmi2GetRealStatus: status kind %d not supported", (int)k);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v)
{
    (void)k; (void)v;
    BEGIN(GetIntegerStatus);
    return fail(s, "fmi2GetIntegerStatus: not supported");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v)
{
    BEGIN(GetBooleanStatus);
    if (!v) return fail(s, "fmi2GetBooleanStatus: null pointer");
    if (k == fmi2Terminated) { *v = fmi2False; return fmi2OK; }
    return fail(s, "fmi2GetBooleanStatus: status kind %d not supported", (int)k);
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v)
{
    (void)k; (void)v;
    BEGIN(GetStringStatus);
    return fail(s, "fmi2GetStringStatus: not supported");
}
