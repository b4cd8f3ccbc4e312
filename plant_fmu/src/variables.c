/*
 * The model's variables by value reference (vrefs.h): what each reference
 * reads or sets, the parameters' defaults and their checks.  The glue
 * (fmi2_glue.c) only dispatches here: it checks the instance's mode, passes
 * whether the fixed parameters may still be set, and logs the reason of a
 * refusal (m->msg) after the FMI function's name.  modelDescription.xml
 * declares the same variables (plant_fmu/layout.py, from vrefs.h).
 */
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>
#include "model.h"
#include "vrefs.h"

/* The paper's contingency: a bolted fault at bus 1 from 1.0 s for 80 ms,
 * cleared by opening circuit 1 of line 1-2 at 1.08 s.  Its times are the
 * defaults of the schedule, which is off until its bus (sched.fault_bus)
 * and branch (sched.trip_line) are named. */
#define PAPER_FAULT_START 1.0
#define PAPER_FAULT_DURATION 0.08
#define PAPER_TRIP_TIME 1.08

/* The Real parameters and inputs: name, whether a (fixed) parameter, and
 * where the value lives in the evolution data. */
typedef struct { unsigned vr; const char *name; int parameter; size_t offset; } RealScalar;

static const RealScalar REAL_SCALARS[] = {
    {VR_STEP_SIZE, "solver.step_size", 1, offsetof(Dyn, h)},
    {VR_FAULT_R, "fault.R", 1, offsetof(Dyn, fault_R)},
    {VR_FAULT_X, "fault.X", 1, offsetof(Dyn, fault_X)},
    {VR_SF_START, "sched.fault_start", 1, offsetof(Dyn, sf_start)},
    {VR_SF_DUR, "sched.fault_duration", 1, offsetof(Dyn, sf_dur)},
    {VR_ST_TIME, "sched.trip_time", 1, offsetof(Dyn, st_time)},
    {VR_U_CSC, "csc.u_ss", 0, offsetof(Dyn, u_csc)},
    {VR_U_SVC, "svc.u_ss", 0, offsetof(Dyn, u_svc)},
    {VR_U_CPS, "cps.u_ss", 0, offsetof(Dyn, u_cps)}};

static const RealScalar *real_scalar(unsigned vr)
{
    for (size_t k = 0; k < sizeof REAL_SCALARS / sizeof REAL_SCALARS[0]; k++)
        if (REAL_SCALARS[k].vr == vr) return &REAL_SCALARS[k];
    return NULL;
}

static double *real_slot(Dyn *d, const RealScalar *v) { return (double *)((char *)d + v->offset); }

static int refuse(Model *m, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(m->msg, MSG_LEN, fmt, ap);
    va_end(ap);
    return VAR_REFUSED;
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

/* The start values modelDescription.xml declares (plant_fmu/layout.py;
 * tests/test_fmu_build.py compares them): no fault, no opening, no
 * supplementary signal, the resource file's step, and the schedule's times
 * of the paper's contingency. */
void model_set_defaults(Model *m)
{
    Dyn *d = &m->d;
    d->h = m->c.h_default;
    d->fault_R = d->fault_X = 0.0;
    d->sf_start = PAPER_FAULT_START; d->sf_dur = PAPER_FAULT_DURATION; d->sf_bus = 0;
    d->st_time = PAPER_TRIP_TIME; d->st_br = -1;
    d->fault_active = 0;
    d->fault_bus = m->c.bus[0].number;
    d->u_csc = d->u_svc = d->u_cps = 0.0;
    d->sf_on = d->sf_done = d->st_done = 0;
    d->t = 0.0;
    m->st_line[0] = 0;
}

/* The parameters as a whole, when initialization ends; resolves the branch
 * of the scheduled opening.  A refusal changes nothing the next attempt
 * depends on: the parameters can be corrected and the check repeated. */
int model_check_parameters(Model *m)
{
    Dyn *d = &m->d;
    if (!(isfinite(d->h) && d->h > 0.0 && d->h <= STEP_SIZE_MAX))
        return refuse(m, "solver.step_size = %g s is invalid: it must lie in (0, %g] s (%g s is the largest "
                      "stable step of the plant's RK4 integrator, with at least a factor-2 margin: its fastest "
                      "eigenvalue, ~ -100 1/s, makes RK4 unstable above about 27.6 ms)",
                      d->h, STEP_SIZE_MAX, STEP_SIZE_MAX);
    if (!(isfinite(d->fault_R) && d->fault_R >= 0.0)) return refuse(m, "fault.R = %g pu is invalid: it must be finite and >= 0", d->fault_R);
    if (!(isfinite(d->fault_X) && d->fault_X >= 0.0)) return refuse(m, "fault.X = %g pu is invalid: it must be finite and >= 0", d->fault_X);
    if (!isfinite(d->sf_start)) return refuse(m, "sched.fault_start = %g s is not finite", d->sf_start);
    if (!(isfinite(d->sf_dur) && d->sf_dur >= 0.0)) return refuse(m, "sched.fault_duration = %g s is invalid: it must be >= 0", d->sf_dur);
    if (!isfinite(d->st_time)) return refuse(m, "sched.trip_time = %g s is not finite", d->st_time);
    if (d->sf_bus != 0 && find_bus(&m->c, d->sf_bus) < 0)
        return refuse(m, "sched.fault_bus = %d is not a bus of the case (0 = no scheduled fault)", d->sf_bus);
    d->st_br = -1;
    if (m->st_line[0]) {
        d->st_br = find_branch(&m->c, m->st_line);
        if (d->st_br < 0) return refuse(m, "sched.trip_line = '%s' is not a branch of the case (e.g. line_1_2_1)", m->st_line);
    }
    return VAR_OK;
}

/* Parameters, inputs and states are read as they are; every other output
 * is a result of the model's evaluation at the current state, made when the
 * first of them is asked for (and the network outputs on top of it). */
int model_get_real(Model *m, unsigned r, double *value)
{
    const Case *c = &m->c;
    unsigned nx = (unsigned)c->nx;
    const RealScalar *v = real_scalar(r);
    if (v) *value = *real_slot(&m->d, v);
    else if (r >= VR_STATE0 && r < VR_STATE0 + nx) *value = m->d.x[r - VR_STATE0];
    else {
        if (model_ensure_eval(m)) return VAR_EVAL_FAILED;
        if (r == VR_CSC_KC) *value = m->kc;
        else if (r == VR_SVC_B) *value = m->B;
        else if (r == VR_CPS_PHI) *value = m->phi;
        else if (r >= VR_DER0 && r < VR_DER0 + nx) *value = m->dx[r - VR_DER0];
        else if (r >= VR_MACH0 && r < VR_MACH0 + 10u * c->nmach) {
            int g = (r - VR_MACH0) / 10, q = (r - VR_MACH0) % 10;
            if (q == 0) *value = m->d.x[c->mach[g].ix] - m->d.x[c->mach[c->ref_mach].ix];
            else if (q == 1) *value = m->Pe[g];
            else if (q == 2) *value = m->Qe[g];
            else if (q == 3) *value = m->Efd[g];
            else return refuse(m, "unknown value reference %u", r);
        } else {
            if (model_outputs(m)) return VAR_EVAL_FAILED;
            if (r >= VR_LINE0 && r < VR_LINE0 + 2u * c->nbr) {
                int k = (r - VR_LINE0) / 2;
                double P, Q;
                model_branch_flow(m, k, &P, &Q);
                *value = ((r - VR_LINE0) % 2) ? Q : P;
            } else if (r >= VR_BUSV0 && r < VR_BUSV0 + (unsigned)c->nbus) *value = cabs(model_bus_voltage(m, r - VR_BUSV0));
            else if (r >= VR_BUSA0 && r < VR_BUSA0 + (unsigned)c->nbus) *value = carg(model_bus_voltage(m, r - VR_BUSA0));
            else return refuse(m, "unknown value reference %u", r);
        }
    }
    /* second line of defence behind the divergence guard: no NaN or inf leaves the FMU */
    if (!isfinite(*value)) return refuse(m, "value reference %u is %g at t = %g (not finite)", r, *value, m->d.t);
    return VAR_OK;
}

int model_set_real(Model *m, unsigned r, double value, int parameters_open)
{
    const RealScalar *v = real_scalar(r);
    if (!isfinite(value))
        return refuse(m, "%s = %g is not finite (value reference %u)", v ? v->name : "variable", value, r);
    if (!v) return refuse(m, "value reference %u is not an input or a parameter", r);
    if (v->parameter && !parameters_open)
        return refuse(m, "parameter %s can only be set before initialization ends", v->name);
    *real_slot(&m->d, v) = value;
    m->eval_valid = m->out_valid = 0;
    return VAR_OK;
}

int model_get_integer(Model *m, unsigned r, int *value)
{
    if (r == VR_FAULT_BUS) *value = m->d.fault_bus;
    else if (r == VR_SF_BUS) *value = m->d.sf_bus;
    else return refuse(m, "unknown value reference %u", r);
    return VAR_OK;
}

int model_set_integer(Model *m, unsigned r, int value, int parameters_open)
{
    Dyn *d = &m->d;
    if (r == VR_FAULT_BUS) {
        if (find_bus(&m->c, value) < 0) return refuse(m, "fault.bus = %d is not a bus of the case", value);
        /* Moving a fault that is on would silently clear one fault and
         * start another without either event: refused. */
        if (d->fault_active && value != d->fault_bus)
            return refuse(m, "fault.bus = %d refused: the fault at bus %d is on (fault.active = true); clear it "
                          "first (fault.active = false), then set the new bus", value, d->fault_bus);
        d->fault_bus = value;
    } else if (r == VR_SF_BUS) {
        if (!parameters_open) return refuse(m, "parameter sched.fault_bus can only be set before initialization ends");
        if (value != 0 && find_bus(&m->c, value) < 0)
            return refuse(m, "sched.fault_bus = %d is not a bus of the case (0 = none)", value);
        d->sf_bus = value;
    } else return refuse(m, "value reference %u is not an input or a parameter", r);
    m->eval_valid = m->out_valid = 0;
    return VAR_OK;
}

int model_get_boolean(Model *m, unsigned r, int *value)
{
    if (r == VR_FAULT_ACTIVE) *value = m->d.fault_active;
    else if (r >= VR_INSERVICE0 && r < VR_INSERVICE0 + (unsigned)m->c.nbr) *value = m->d.in_service[r - VR_INSERVICE0];
    else return refuse(m, "unknown value reference %u", r);
    return VAR_OK;
}

/* An opening that would island the network is refused (the model has one
 * synchronous frame, with the reference machine in it). */
int model_set_boolean(Model *m, unsigned r, int value)
{
    if (r == VR_FAULT_ACTIVE) m->d.fault_active = value ? 1 : 0;
    else if (r >= VR_INSERVICE0 && r < VR_INSERVICE0 + (unsigned)m->c.nbr) {
        int k = r - VR_INSERVICE0;
        unsigned char want = value ? 1 : 0;
        if (want != m->d.in_service[k]) {
            unsigned char trial[MAX_BR];
            memcpy(trial, m->d.in_service, (size_t)m->c.nbr);
            trial[k] = want;
            char why[MSG_LEN];
            if (net_islands(&m->c, trial, why))
                return refuse(m, "%s.in_service = %s refused: %s", m->c.br[k].name, want ? "true" : "false", why);
            m->d.in_service[k] = want;
        }
    } else return refuse(m, "value reference %u is not an input", r);
    m->eval_valid = m->out_valid = 0;
    return VAR_OK;
}

int model_get_string(Model *m, unsigned r, const char **value)
{
    if (r != VR_ST_LINE) return refuse(m, "unknown value reference %u", r);
    *value = m->st_line;
    return VAR_OK;
}

int model_set_string(Model *m, unsigned r, const char *value, int parameters_open)
{
    if (r != VR_ST_LINE) return refuse(m, "value reference %u is not a parameter", r);
    if (!parameters_open) return refuse(m, "parameter sched.trip_line can only be set before initialization ends");
    const char *v = value ? value : "";
    if (v[0] && find_branch(&m->c, v) < 0)
        return refuse(m, "sched.trip_line = '%s' is not a branch of the case (e.g. line_1_2_1)", v);
    snprintf(m->st_line, sizeof m->st_line, "%s", v);
    return VAR_OK;
}
