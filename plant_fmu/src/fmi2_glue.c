/*
 * FMI 2.0 entry points (Model Exchange and Co-Simulation in one binary).
 * Generic glue only: instance life cycle, value references, FMU state,
 * logging, argument checks.  The equations are in model.c and the device
 * files; the value references in vrefs.h.
 *
 * Every failure returns fmi2Error after logging one message that names the
 * variable and the value (non-finite inputs, bad parameters, an opening
 * that would island the network, a singular network).  The instance then
 * keeps its last good state: fmi2SetFMUstate can bring back an earlier one.
 *
 * The FMI 2.0 instance state machine (modes below) is enforced for every
 * call that changes or advances the instance: parameters only before
 * initialization ends; fmi2DoStep only in step mode (initialized, not
 * terminated, not after a failed step); the Model Exchange calls only after
 * initialization; after fmi2Terminate only the fmi2Get* calls, fmi2Reset
 * and fmi2FreeInstance.  A refused call changes nothing.  A refused input
 * or parameter leaves the instance usable; a failed step (the integration
 * itself failed: divergence guard, singular network, scheduled islanding)
 * puts it in the error state with the state of the step's start, from which
 * fmi2SetFMUstate or fmi2Reset bring it back.  A NULL component is
 * fmi2Error (nothing can be logged without the instance's logger).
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
#include "vrefs.h"

/* Modes of an instance.  M_ERROR: a step failed (state of the step's start
 * kept); M_BROKEN: fmi2Reset could not rebuild the model, only fmi2Reset
 * and fmi2FreeInstance remain. */
enum { M_INSTANTIATED, M_INIT, M_EVENT, M_CT, M_STEP, M_TERMINATED, M_ERROR, M_BROKEN, N_MODES };

#define BIT(mode) (1u << (mode))
#define S_BEFORE_INIT (BIT(M_INSTANTIATED) | BIT(M_INIT))
#define S_RUNNING (BIT(M_EVENT) | BIT(M_CT) | BIT(M_STEP))
#define S_GET (S_BEFORE_INIT | S_RUNNING | BIT(M_TERMINATED) | BIT(M_ERROR))
#define S_ME_GET (BIT(M_EVENT) | BIT(M_CT) | BIT(M_TERMINATED) | BIT(M_ERROR))

static const char *const mode_name[N_MODES] = {
    "the instantiated state", "initialization mode", "event mode", "continuous-time mode", "step mode",
    "the terminated state", "the error state", "the broken state"};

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
    char st_line[NAME_LEN];
} Inst;

/* An FMU state: the evolution data, the trip line's name and the mode it
 * was taken in (so that a state restored into a fresh instance can step). */
typedef struct { Dyn d; char st_line[NAME_LEN]; int mode; } Saved;

/* Every entry point starts with this: a NULL component is an error. */
#define GET_INST Inst *s = (Inst *)c; if (!s) return fmi2Error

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

/* Is function fn allowed in the instance's mode (a mask of BIT(mode))?
 * If not, log why and what would make it allowed. */
static int allowed(Inst *s, const char *fn, unsigned modes, const char *when)
{
    if (modes & BIT(s->mode)) return 1;
    const char *hint = "";
    if (s->mode == M_INIT) hint = "; fmi2ExitInitializationMode has not succeeded";
    else if (s->mode == M_TERMINATED) hint = "; after fmi2Terminate only fmi2Get*, fmi2Reset and fmi2FreeInstance";
    else if (s->mode == M_ERROR) hint = "; a step failed: restore a good state with fmi2SetFMUstate, or fmi2Reset";
    else if (s->mode == M_BROKEN) hint = "; fmi2Reset failed: only fmi2Reset and fmi2FreeInstance";
    fail(s, "%s is not allowed in %s (only %s)%s", fn, mode_name[s->mode], when, hint);
    return 0;
}

/* Model Exchange calls: an ME instance, after initialization. */
static int me_allowed(Inst *s, const char *fn, unsigned modes, const char *when)
{
    if (s->type != fmi2ModelExchange) {
        fail(s, "%s is a Model Exchange function; this is a co-simulation instance", fn);
        return 0;
    }
    return allowed(s, fn, modes, when);
}

#define ME_AFTER_INIT "after fmi2ExitInitializationMode, before fmi2Terminate"
#define ME_GET_WHEN "after fmi2ExitInitializationMode"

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

static void set_defaults(Inst *s)
{
    Dyn *d = &s->m.d;
    d->h = s->m.c.h_default;
    d->fault_R = d->fault_X = 0.0;
    d->sf_start = 1.0; d->sf_dur = 0.08; d->sf_bus = 0;
    d->st_time = 1.08; d->st_br = -1;
    d->fault_active = 0;
    d->fault_bus = s->m.c.bus[0].number;
    d->u_csc = d->u_svc = d->u_cps = 0.0;
    d->sf_on = d->sf_done = d->st_done = 0;
    d->t = 0.0;
    s->st_line[0] = 0;
}

static int setup(Inst *s)
{
    Model *m = &s->m;
    net_free(&m->net);
    memset(m, 0, sizeof *m);
    if (op_read(&m->c, s->oppath, m->msg)) return -1;
    if (net_alloc(&m->net, m->c.nbus)) { snprintf(m->msg, MSG_LEN, "out of memory"); return -1; }
    if (model_setup(m)) return -1;
    set_defaults(s);
    return 0;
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
    if (setup(s)) {
        fail(s, "fmi2Instantiate: %s", s->m.msg);
        net_free(&s->m.net);
        mem_free(functions, s);
        return NULL;
    }
    if (fmuGUID && strcmp(fmuGUID, s->m.c.guid) != 0) {
        fail(s, "fmi2Instantiate: GUID %s does not match the resources' %s", fmuGUID, s->m.c.guid);
        net_free(&s->m.net);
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
    net_free(&s->m.net);
    fmi2CallbackFunctions cb = s->cb;
    mem_free(&cb, s);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n, const fmi2String cats[])
{
    (void)n; (void)cats;
    GET_INST;
    s->logging = loggingOn;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean stopDef, fmi2Real tstop)
{
    (void)tolDef; (void)tol; (void)stopDef; (void)tstop;
    GET_INST;
    if (!allowed(s, "fmi2SetupExperiment", BIT(M_INSTANTIATED), "after fmi2Instantiate or fmi2Reset"))
        return fmi2Error;
    if (!isfinite(t0)) return fail(s, "fmi2SetupExperiment: start time %g is not finite", t0);
    s->m.d.t = t0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    GET_INST;
    if (!allowed(s, "fmi2EnterInitializationMode", BIT(M_INSTANTIATED), "after fmi2Instantiate or fmi2Reset"))
        return fmi2Error;
    s->mode = M_INIT;
    return fmi2OK;
}

static int find_branch(const Case *cs, const char *name)
{
    for (int k = 0; k < cs->nbr; k++) if (!strcmp(cs->br[k].name, name)) return k;
    return -1;
}

static int find_bus(const Case *cs, int number)
{
    for (int i = 0; i < cs->nbus; i++) if (cs->bus[i].number == number) return i;
    return -1;
}

/* A refusal leaves the instance in initialization mode: nothing has been
 * applied, the parameters can be corrected and the call repeated. */
fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    GET_INST;
    if (!allowed(s, "fmi2ExitInitializationMode", BIT(M_INIT), "after fmi2EnterInitializationMode"))
        return fmi2Error;
    Dyn *d = &s->m.d;
    if (!(isfinite(d->h) && d->h > 0.0 && d->h <= STEP_SIZE_MAX))
        return fail(s, "solver.step_size = %g s is invalid: it must lie in (0, %g] s (%g s is the largest "
                    "stable step of the plant's RK4 integrator, with at least a factor-2 margin: its fastest "
                    "eigenvalue, ~ -100 1/s, makes RK4 unstable above about 27.6 ms)",
                    d->h, STEP_SIZE_MAX, STEP_SIZE_MAX);
    if (!(isfinite(d->fault_R) && d->fault_R >= 0.0)) return fail(s, "fault.R = %g pu is invalid: it must be finite and >= 0", d->fault_R);
    if (!(isfinite(d->fault_X) && d->fault_X >= 0.0)) return fail(s, "fault.X = %g pu is invalid: it must be finite and >= 0", d->fault_X);
    if (!isfinite(d->sf_start)) return fail(s, "sched.fault_start = %g s is not finite", d->sf_start);
    if (!(isfinite(d->sf_dur) && d->sf_dur >= 0.0)) return fail(s, "sched.fault_duration = %g s is invalid: it must be >= 0", d->sf_dur);
    if (!isfinite(d->st_time)) return fail(s, "sched.trip_time = %g s is not finite", d->st_time);
    if (d->sf_bus != 0 && find_bus(&s->m.c, d->sf_bus) < 0)
        return fail(s, "sched.fault_bus = %d is not a bus of the case (0 = no scheduled fault)", d->sf_bus);
    d->st_br = -1;
    if (s->st_line[0]) {
        d->st_br = find_branch(&s->m.c, s->st_line);
        if (d->st_br < 0) return fail(s, "sched.trip_line = '%s' is not a branch of the case (e.g. line_1_2_1)", s->st_line);
    }
    s->m.eval_valid = 0;
    if (model_apply_schedule(&s->m, d->t)) return model_fail(s, "fmi2ExitInitializationMode");
    if (model_eval(&s->m)) return model_fail(s, "fmi2ExitInitializationMode");
    s->mode = (s->type == fmi2ModelExchange) ? M_EVENT : M_STEP;
    return fmi2OK;
}

/* Also from the error state: ending a run after a failed step is not a
 * second error. */
fmi2Status fmi2Terminate(fmi2Component c)
{
    GET_INST;
    if (!allowed(s, "fmi2Terminate", S_RUNNING | BIT(M_ERROR), "after fmi2ExitInitializationMode"))
        return fmi2Error;
    s->mode = M_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    GET_INST;
    if (setup(s)) {
        s->mode = M_BROKEN;    /* the model was cleared and could not be rebuilt */
        return fail(s, "fmi2Reset: %s", s->m.msg);
    }
    s->mode = M_INSTANTIATED;
    return fmi2OK;
}

static int ensure_eval(Inst *s) { return s->m.eval_valid ? 0 : model_eval(&s->m); }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    GET_INST;
    if (!allowed(s, "fmi2GetReal", S_GET, "while the model is intact")) return fmi2Error;
    Model *m = &s->m;
    int nx = m->c.nx;
    for (size_t i = 0; i < nvr; i++) {
        unsigned r = vr[i];
        if (r == VR_STEP_SIZE) value[i] = m->d.h;
        else if (r == VR_FAULT_R) value[i] = m->d.fault_R;
        else if (r == VR_FAULT_X) value[i] = m->d.fault_X;
        else if (r == VR_SF_START) value[i] = m->d.sf_start;
        else if (r == VR_SF_DUR) value[i] = m->d.sf_dur;
        else if (r == VR_ST_TIME) value[i] = m->d.st_time;
        else if (r == VR_U_CSC) value[i] = m->d.u_csc;
        else if (r == VR_U_SVC) value[i] = m->d.u_svc;
        else if (r == VR_U_CPS) value[i] = m->d.u_cps;
        else if (r >= VR_STATE0 && r < VR_STATE0 + (unsigned)nx) value[i] = m->d.x[r - VR_STATE0];
        else {
            if (ensure_eval(s)) return model_fail(s, "fmi2GetReal");
            if (r == VR_CSC_KC) value[i] = m->kc;
            else if (r == VR_SVC_B) value[i] = m->B;
            else if (r == VR_CPS_PHI) value[i] = m->phi;
            else if (r >= VR_DER0 && r < VR_DER0 + (unsigned)nx) value[i] = m->dx[r - VR_DER0];
            else if (r >= VR_MACH0 && r < VR_MACH0 + 10u * m->c.nmach) {
                int g = (r - VR_MACH0) / 10, q = (r - VR_MACH0) % 10;
                const Case *cs = &m->c;
                if (q == 0) value[i] = m->d.x[cs->mach[g].ix] - m->d.x[cs->mach[cs->ref_mach].ix];
                else if (q == 1) value[i] = m->Pe[g];
                else if (q == 2) value[i] = m->Qe[g];
                else if (q == 3) value[i] = m->Efd[g];
                else return fail(s, "fmi2GetReal: unknown value reference %u", r);
            } else {
                if (model_outputs(m)) return model_fail(s, "fmi2GetReal");
                if (r >= VR_LINE0 && r < VR_LINE0 + 2u * m->c.nbr) {
                    int k = (r - VR_LINE0) / 2;
                    double P, Q;
                    model_branch_flow(m, k, &P, &Q);
                    value[i] = ((r - VR_LINE0) % 2) ? Q : P;
                } else if (r >= VR_BUSV0 && r < VR_BUSV0 + (unsigned)m->c.nbus) value[i] = cabs(model_bus_voltage(m, r - VR_BUSV0));
                else if (r >= VR_BUSA0 && r < VR_BUSA0 + (unsigned)m->c.nbus) value[i] = carg(model_bus_voltage(m, r - VR_BUSA0));
                else return fail(s, "fmi2GetReal: unknown value reference %u", r);
            }
        }
        /* second line of defence behind the divergence guard: no NaN or inf leaves the FMU */
        if (!isfinite(value[i]))
            return fail(s, "fmi2GetReal: value reference %u is %g at t = %g (not finite)", r, value[i], m->d.t);
    }
    return fmi2OK;
}

static const char *real_name(unsigned r)
{
    switch (r) {
    case VR_STEP_SIZE: return "solver.step_size";
    case VR_FAULT_R: return "fault.R";
    case VR_FAULT_X: return "fault.X";
    case VR_SF_START: return "sched.fault_start";
    case VR_SF_DUR: return "sched.fault_duration";
    case VR_ST_TIME: return "sched.trip_time";
    case VR_U_CSC: return "csc.u_ss";
    case VR_U_SVC: return "svc.u_ss";
    case VR_U_CPS: return "cps.u_ss";
    default: return "variable";
    }
}

#define SET_WHEN "before fmi2Terminate, and not after a failed step"

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    GET_INST;
    if (!allowed(s, "fmi2SetReal", S_BEFORE_INIT | S_RUNNING, SET_WHEN)) return fmi2Error;
    Dyn *d = &s->m.d;
    int before_init = (s->mode == M_INSTANTIATED || s->mode == M_INIT);
    for (size_t i = 0; i < nvr; i++) {
        unsigned r = vr[i];
        double v = value[i];
        if (!isfinite(v)) return fail(s, "fmi2SetReal: %s = %g is not finite (value reference %u)", real_name(r), v, r);
        if (r <= VR_ST_TIME && !before_init)
            return fail(s, "fmi2SetReal: parameter %s can only be set before initialization ends", real_name(r));
        switch (r) {
        case VR_STEP_SIZE: d->h = v; break;
        case VR_FAULT_R: d->fault_R = v; break;
        case VR_FAULT_X: d->fault_X = v; break;
        case VR_SF_START: d->sf_start = v; break;
        case VR_SF_DUR: d->sf_dur = v; break;
        case VR_ST_TIME: d->st_time = v; break;
        case VR_U_CSC: d->u_csc = v; break;
        case VR_U_SVC: d->u_svc = v; break;
        case VR_U_CPS: d->u_cps = v; break;
        default:
            return fail(s, "fmi2SetReal: value reference %u is not an input or a parameter", r);
        }
        s->m.eval_valid = s->m.out_valid = 0;
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    GET_INST;
    if (!allowed(s, "fmi2GetInteger", S_GET, "while the model is intact")) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == VR_FAULT_BUS) value[i] = s->m.d.fault_bus;
        else if (vr[i] == VR_SF_BUS) value[i] = s->m.d.sf_bus;
        else return fail(s, "fmi2GetInteger: unknown value reference %u", vr[i]);
    }
    return fmi2OK;
}

/* Discrete inputs change the equations at once: not in continuous-time
 * mode, where the importer's integrator assumes a smooth right-hand side
 * (FMI 2.0: enter event mode first). */
#define SET_DISCRETE (S_BEFORE_INIT | BIT(M_EVENT) | BIT(M_STEP))
#define SET_DISCRETE_WHEN "before fmi2Terminate, in event mode for Model Exchange, not after a failed step"

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    GET_INST;
    if (!allowed(s, "fmi2SetInteger", SET_DISCRETE, SET_DISCRETE_WHEN)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == VR_FAULT_BUS) {
            if (find_bus(&s->m.c, value[i]) < 0) return fail(s, "fmi2SetInteger: fault.bus = %d is not a bus of the case", value[i]);
            /* Moving a fault that is on would silently clear one fault and
             * start another without either event: refused. */
            if (s->m.d.fault_active && value[i] != s->m.d.fault_bus)
                return fail(s, "fmi2SetInteger: fault.bus = %d refused: the fault at bus %d is on (fault.active = "
                            "true); clear it first (fault.active = false), then set the new bus",
                            value[i], s->m.d.fault_bus);
            s->m.d.fault_bus = value[i];
        } else if (vr[i] == VR_SF_BUS) {
            if (!(s->mode == M_INSTANTIATED || s->mode == M_INIT))
                return fail(s, "fmi2SetInteger: parameter sched.fault_bus can only be set before initialization ends");
            if (value[i] != 0 && find_bus(&s->m.c, value[i]) < 0)
                return fail(s, "fmi2SetInteger: sched.fault_bus = %d is not a bus of the case (0 = none)", value[i]);
            s->m.d.sf_bus = value[i];
        } else return fail(s, "fmi2SetInteger: value reference %u is not an input or a parameter", vr[i]);
        s->m.eval_valid = s->m.out_valid = 0;
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    GET_INST;
    if (!allowed(s, "fmi2GetBoolean", S_GET, "while the model is intact")) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        unsigned r = vr[i];
        if (r == VR_FAULT_ACTIVE) value[i] = s->m.d.fault_active;
        else if (r >= VR_INSERVICE0 && r < VR_INSERVICE0 + (unsigned)s->m.c.nbr) value[i] = s->m.d.in_service[r - VR_INSERVICE0];
        else return fail(s, "fmi2GetBoolean: unknown value reference %u", r);
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    GET_INST;
    if (!allowed(s, "fmi2SetBoolean", SET_DISCRETE, SET_DISCRETE_WHEN)) return fmi2Error;
    Model *m = &s->m;
    for (size_t i = 0; i < nvr; i++) {
        unsigned r = vr[i];
        if (r == VR_FAULT_ACTIVE) m->d.fault_active = value[i] ? 1 : 0;
        else if (r >= VR_INSERVICE0 && r < VR_INSERVICE0 + (unsigned)m->c.nbr) {
            int k = r - VR_INSERVICE0;
            unsigned char want = value[i] ? 1 : 0;
            if (want != m->d.in_service[k]) {
                unsigned char trial[MAX_BR];
                memcpy(trial, m->d.in_service, (size_t)m->c.nbr);
                trial[k] = want;
                char why[MSG_LEN];
                if (net_islands(&m->c, trial, why))
                    return fail(s, "fmi2SetBoolean: %s.in_service = %s refused: %s", m->c.br[k].name,
                                want ? "true" : "false", why);
                m->d.in_service[k] = want;
            }
        } else return fail(s, "fmi2SetBoolean: value reference %u is not an input", r);
        m->eval_valid = m->out_valid = 0;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    GET_INST;
    if (!allowed(s, "fmi2GetString", S_GET, "while the model is intact")) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == VR_ST_LINE) value[i] = s->st_line;
        else return fail(s, "fmi2GetString: unknown value reference %u", vr[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    GET_INST;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] != VR_ST_LINE) return fail(s, "fmi2SetString: value reference %u is not a parameter", vr[i]);
        if (!(s->mode == M_INSTANTIATED || s->mode == M_INIT))
            return fail(s, "fmi2SetString: parameter sched.trip_line can only be set before initialization ends");
        const char *v = value[i] ? value[i] : "";
        if (v[0] && find_branch(&s->m.c, v) < 0)
            return fail(s, "fmi2SetString: sched.trip_line = '%s' is not a branch of the case (e.g. line_1_2_1)", v);
        snprintf(s->st_line, sizeof s->st_line, "%s", v);
    }
    return fmi2OK;
}

/* ---- FMU state ---------------------------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    GET_INST;
    if (!allowed(s, "fmi2GetFMUstate", S_GET, "while the model is intact")) return fmi2Error;
    if (!state) return fail(s, "fmi2GetFMUstate: null pointer");
    Saved *p = *state ? (Saved *)*state : mem_alloc(&s->cb, sizeof(Saved));
    if (!p) return fail(s, "fmi2GetFMUstate: out of memory");
    p->d = s->m.d;
    memcpy(p->st_line, s->st_line, NAME_LEN);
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
    GET_INST;
    if (!allowed(s, "fmi2SetFMUstate", S_BEFORE_INIT | S_RUNNING | BIT(M_ERROR), "before fmi2Terminate"))
        return fmi2Error;
    if (!state) return fail(s, "fmi2SetFMUstate: null state");
    const Saved *p = state;
    if (p->mode < 0 || p->mode >= N_MODES || p->mode == M_BROKEN)
        return fail(s, "fmi2SetFMUstate: not a state of this FMU (mode %d)", p->mode);
    s->m.d = p->d;
    memcpy(s->st_line, p->st_line, NAME_LEN);
    s->mode = mode_after_restore(s, p->mode);
    s->m.eval_valid = s->m.out_valid = 0;   /* the network cache checks its own topology key */
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    GET_INST;
    if (state && *state) { mem_free(&s->cb, *state); *state = NULL; }
    return fmi2OK;
}

/* Version tag of serialized states (bumped when Saved changes). */
#define SER_MAGIC 0x1A7EA69u

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    (void)state;
    GET_INST;
    if (!size) return fail(s, "fmi2SerializedFMUstateSize: null pointer");
    *size = sizeof(unsigned) + sizeof(Saved);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    GET_INST;
    if (!state || !bytes) return fail(s, "fmi2SerializeFMUstate: null state or buffer");
    if (size < sizeof(unsigned) + sizeof(Saved)) return fail(s, "fmi2SerializeFMUstate: buffer too small");
    unsigned magic = SER_MAGIC;
    memcpy(bytes, &magic, sizeof magic);
    memcpy(bytes + sizeof magic, state, sizeof(Saved));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{
    GET_INST;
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
    GET_INST;
    return fail(s, "fmi2GetDirectionalDerivative is not provided (providesDirectionalDerivative = false)");
}

/* ---- Model Exchange ----------------------------------------------------- */

#define ME_MODES (BIT(M_EVENT) | BIT(M_CT))

fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    GET_INST;
    if (!me_allowed(s, "fmi2EnterEventMode", ME_MODES, ME_AFTER_INIT)) return fmi2Error;
    s->mode = M_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *ev)
{
    GET_INST;
    if (!me_allowed(s, "fmi2NewDiscreteStates", BIT(M_EVENT), "in event mode")) return fmi2Error;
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
    GET_INST;
    if (!me_allowed(s, "fmi2EnterContinuousTimeMode", ME_MODES, ME_AFTER_INIT)) return fmi2Error;
    s->mode = M_CT;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSet, fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminate)
{
    (void)noSet;
    GET_INST;
    if (!me_allowed(s, "fmi2CompletedIntegratorStep", BIT(M_CT), "in continuous-time mode")) return fmi2Error;
    if (!enterEventMode || !terminate) return fail(s, "fmi2CompletedIntegratorStep: null pointer");
    *enterEventMode = fmi2False;
    *terminate = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t)
{
    GET_INST;
    if (!me_allowed(s, "fmi2SetTime", ME_MODES, ME_AFTER_INIT)) return fmi2Error;
    if (!isfinite(t)) return fail(s, "fmi2SetTime: t = %g is not finite", t);
    s->m.d.t = t;
    return fmi2OK;
}

/* Event mode too (FMI 2.0 asks for continuous-time mode): perturbing the
 * states right after initialization, as a linearization does, is harmless
 * in a model whose discrete states change only at scheduled times. */
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    GET_INST;
    if (!me_allowed(s, "fmi2SetContinuousStates", ME_MODES, ME_AFTER_INIT)) return fmi2Error;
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
    GET_INST;
    if (!me_allowed(s, "fmi2GetDerivatives", S_ME_GET, ME_GET_WHEN)) return fmi2Error;
    if ((int)nx != s->m.c.nx) return fail(s, "fmi2GetDerivatives: %zu asked, the model has %d states", nx, s->m.c.nx);
    if (!dx) return fail(s, "fmi2GetDerivatives: null pointer");
    if (ensure_eval(s)) return model_fail(s, "fmi2GetDerivatives");
    memcpy(dx, s->m.dx, nx * sizeof(double));
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz)
{
    (void)z;
    GET_INST;
    if (!me_allowed(s, "fmi2GetEventIndicators", S_ME_GET, ME_GET_WHEN)) return fmi2Error;
    return nz == 0 ? fmi2OK : fail(s, "fmi2GetEventIndicators: the model has no event indicators");
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    GET_INST;
    if (!me_allowed(s, "fmi2GetContinuousStates", S_ME_GET, ME_GET_WHEN)) return fmi2Error;
    if ((int)nx != s->m.c.nx) return fail(s, "fmi2GetContinuousStates: %zu asked, the model has %d states", nx, s->m.c.nx);
    if (!x) return fail(s, "fmi2GetContinuousStates: null pointer");
    memcpy(x, s->m.d.x, nx * sizeof(double));
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    GET_INST;
    if (!me_allowed(s, "fmi2GetNominalsOfContinuousStates", S_ME_GET, ME_GET_WHEN)) return fmi2Error;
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
    GET_INST;
    return fail(s, "fmi2SetRealInputDerivatives: input interpolation is not supported");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    GET_INST;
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
    GET_INST;
    if (s->type != fmi2CoSimulation) return fail(s, "fmi2DoStep: instance is not a co-simulation instance");
    if (!allowed(s, "fmi2DoStep", BIT(M_STEP), "in step mode: after a successful fmi2ExitInitializationMode, "
                 "before fmi2Terminate"))
        return fmi2Error;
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
    GET_INST;
    return fail(s, "fmi2CancelStep: steps are synchronous");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v)
{
    (void)k; (void)v;
    GET_INST;
    return fail(s, "fmi2GetStatus: steps are synchronous, there is no status to ask for");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v)
{
    GET_INST;
    if (!v) return fail(s, "fmi2GetRealStatus: null pointer");
    if (k == fmi2LastSuccessfulTime) { *v = s->m.d.t; return fmi2OK; }
    return fail(s, "fmi2GetRealStatus: status kind %d not supported", (int)k);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v)
{
    (void)k; (void)v;
    GET_INST;
    return fail(s, "fmi2GetIntegerStatus: not supported");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v)
{
    GET_INST;
    if (!v) return fail(s, "fmi2GetBooleanStatus: null pointer");
    if (k == fmi2Terminated) { *v = fmi2False; return fmi2OK; }
    return fail(s, "fmi2GetBooleanStatus: status kind %d not supported", (int)k);
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v)
{
    (void)k; (void)v;
    GET_INST;
    return fail(s, "fmi2GetStringStatus: not supported");
}
