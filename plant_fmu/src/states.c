/*
 * The state layout: which states each device has, in which order, and what
 * they are called.  The one definition: the builder asks the compiled model
 * for it (interarea_state_table below, through plant_fmu/layout.py) to write
 * modelDescription.xml and the resource file, and fmi2Instantiate checks the
 * names the resource file lists against it (model_check_state_names).
 *
 * State vector:
 *   for each machine G1..Gn:  delta, omega, E'q, psi_kd, E'd, psi_kq
 *                             (GENCLS: delta, omega)
 *   for each exciter (case order): DC1 [V_TR if T_R>0], V_R, E_fd, R_f;
 *                                  static [V_TR if T_R>0];
 *                                  IEEEX1 [V_TR if T_R>0], [x_LL if T_B>0], V_R, E_fd, x_F
 *   for each PSS: x_w, x_1, x_2
 *   for each governor (TGOV1): valve, x_LL
 *   CSC kc; SVC V_m, x_reg, B; CPS phi (each when the case has it)
 *   induction motor (when enabled): Re E', Im E', slip
 * delta is the absolute rotor angle in the synchronous frame: with zero
 * damping and constant mechanical power the linearization has a zero
 * eigenvalue for the common angle (outputs G<k>.delta are relative to the
 * reference machine, G13).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "model.h"

/* One state of a device: its name (after the owner's prefix "G<k>." for a
 * machine's own devices), its unit, and what it is (after "G<k> " or the
 * motor's "induction motor (bus <n>) "). */
typedef struct { const char *name, *unit, *what; } Slot;

#define NSLOTS(t) ((int)(sizeof(t) / sizeof(t[0])))

static const Slot MACHINE[] = {
    {"delta_abs", "rad", "rotor (q-axis) angle in the synchronous frame, absolute"},
    {"omega", "pu", "rotor speed"},
    {"E_q_t", "pu", "transient q-axis voltage E'q (field winding)"},
    {"psi_kd", "pu", "d-axis damper flux psi_kd"},
    {"E_d_t", "pu", "transient d-axis voltage E'd"},
    {"psi_kq", "pu", "q-axis damper flux psi_kq (PST sign)"}};
static const Slot EXC_TRANSDUCER[] = {{"exc.V_TR", "pu", "exciter voltage transducer output"}};
static const Slot EXC_DC1_STATES[] = {
    {"exc.V_R", "pu", "DC1 regulator output V_R (non-windup limits)"},
    {"exc.E_fd", "pu", "DC1 field voltage E_fd"},
    {"exc.R_f", "pu", "DC1 rate-feedback state"}};
static const Slot EXC_IEEEX1_LL[] = {{"exc.x_LL", "pu", "IEEEX1 lead-lag state"}};
static const Slot EXC_IEEEX1_STATES[] = {
    {"exc.V_R", "pu", "IEEEX1 regulator output V_R (non-windup limits)"},
    {"exc.E_fd", "pu", "IEEEX1 field voltage E_fd"},
    {"exc.x_F", "pu", "IEEEX1 rate-feedback washout state"}};
static const Slot GOV_STATES[] = {
    {"gov.valve", "pu", "TGOV1 valve position (non-windup limits)"},
    {"gov.x_LL", "pu", "TGOV1 reheater lead-lag state"}};
static const Slot PSS_STATES[] = {
    {"pss.x_w", "pu", "PSS washout state"},
    {"pss.x_1", "pu", "PSS first lead-lag state"},
    {"pss.x_2", "pu", "PSS second lead-lag state"}};
static const Slot CSC_STATES[] = {{"csc.kc_state", "pu", "CSC compensation lag state (kc before the output clamp)"}};
static const Slot SVC_STATES[] = {
    {"svc.V_m", "pu", "SVC measured voltage"},
    {"svc.x_reg", "pu", "SVC voltage-regulator lead-lag state"},
    {"svc.B_state", "pu", "SVC susceptance lag state (before the output clamp)"}};
static const Slot CPS_STATES[] = {{"cps.phi_state", "rad", "CPS angle lag state (before the output clamp)"}};
static const Slot MOTOR_STATES[] = {
    {"motor.E_re", "pu", "transient voltage, real part"},
    {"motor.E_im", "pu", "transient voltage, imaginary part"},
    {"motor.slip", "pu", "slip"}};

/* The slot of an exciter's j-th state. */
static const Slot *exciter_slot(const Exciter *e, int j)
{
    if (e->has_tr && j == 0) return &EXC_TRANSDUCER[0];
    j -= e->has_tr;
    if (e->type == EXC_DC1) return &EXC_DC1_STATES[j];
    if (e->has_ll && j == 0) return &EXC_IEEEX1_LL[0];
    return &EXC_IEEEX1_STATES[j - e->has_ll];
}

int model_layout(Case *c)
{
    int nx = 0;
    for (int g = 0; g < c->nmach; g++) {
        Machine *mg = &c->mach[g];
        mg->ix = nx;
        mg->nx = mg->kind == MACH_GENCLS ? 2 : NSLOTS(MACHINE);
        nx += mg->nx;
    }
    for (int k = 0; k < c->nexc; k++) {
        Exciter *e = &c->exc[k];
        e->has_tr = e->TR > 0.0;
        e->has_ll = e->type == EXC_IEEEX1 && e->TB > 0.0;
        e->ix = nx;
        nx += exc_nx(e);
        c->mach[e->mach].exc = k;
    }
    for (int k = 0; k < c->npss; k++) {
        c->pss[k].ix = nx;
        nx += NSLOTS(PSS_STATES);
        c->mach[c->pss[k].mach].pss = k;
    }
    for (int k = 0; k < c->ngov; k++) {
        c->gov[k].ix = nx;
        nx += NSLOTS(GOV_STATES);
        c->mach[c->gov[k].mach].gov = k;
    }
    if (c->csc.br >= 0) { c->csc.ix = nx; nx += NSLOTS(CSC_STATES); }
    if (c->svc.bus >= 0) { c->svc.ix = nx; nx += NSLOTS(SVC_STATES); }
    if (c->cps.br >= 0) { c->cps.ix = nx; nx += NSLOTS(CPS_STATES); }
    if (c->motor.enabled) { c->motor.ix = nx; nx += NSLOTS(MOTOR_STATES); }
    c->nx = nx;
    /* states with non-windup limits, for the integrator's limit-hit location */
    int nl = 0;
#define LIM(i, lo, hi) do { c->lim_ix[nl] = (i); c->lim_lo[nl] = (lo); c->lim_hi[nl] = (hi); nl++; } while (0)
    if (c->csc.br >= 0) LIM(c->csc.ix, c->csc.kmin, c->csc.kmax);
    if (c->cps.br >= 0) LIM(c->cps.ix, c->cps.pmin, c->cps.pmax);
    if (c->svc.bus >= 0) LIM(c->svc.ix + 2, c->svc.Bmin, c->svc.Bmax);
    for (int k = 0; k < c->nexc; k++)
        if (c->exc[k].type == EXC_DC1) LIM(c->exc[k].ix + c->exc[k].has_tr, c->exc[k].VRmin, c->exc[k].VRmax);
        else if (c->exc[k].type == EXC_IEEEX1)
            LIM(c->exc[k].ix + c->exc[k].has_tr + c->exc[k].has_ll, c->exc[k].VRmin, c->exc[k].VRmax);
    for (int k = 0; k < c->ngov; k++) LIM(c->gov[k].ix, c->gov[k].Vmin, c->gov[k].Vmax);
#undef LIM
    c->nlim = nl;
    return nx;
}

/* Who owns a state, for its name and description prefix. */
enum { OWNER_NONE, OWNER_MACHINE, OWNER_MOTOR };

/* The slot of state i, its owner's kind and, for a machine's, the machine
 * number, from the first states model_layout gave each device. */
static const Slot *locate(const Case *c, int i, int *owner, int *machine)
{
    *owner = OWNER_MACHINE;
    for (int g = 0; g < c->nmach; g++)
        if (i >= c->mach[g].ix && i < c->mach[g].ix + c->mach[g].nx) {
            *machine = c->mach[g].number;
            return &MACHINE[i - c->mach[g].ix];
        }
    for (int k = 0; k < c->nexc; k++) {
        const Exciter *e = &c->exc[k];
        int j = i - e->ix;
        if (j < 0 || j >= exc_nx(e)) continue;
        *machine = c->mach[e->mach].number;
        return exciter_slot(e, j);
    }
    for (int k = 0; k < c->npss; k++)
        if (i >= c->pss[k].ix && i < c->pss[k].ix + NSLOTS(PSS_STATES)) {
            *machine = c->mach[c->pss[k].mach].number;
            return &PSS_STATES[i - c->pss[k].ix];
        }
    for (int k = 0; k < c->ngov; k++)
        if (i >= c->gov[k].ix && i < c->gov[k].ix + NSLOTS(GOV_STATES)) {
            *machine = c->mach[c->gov[k].mach].number;
            return &GOV_STATES[i - c->gov[k].ix];
        }
    *owner = OWNER_NONE;
    if (c->csc.br >= 0 && i >= c->csc.ix && i < c->csc.ix + NSLOTS(CSC_STATES)) return &CSC_STATES[i - c->csc.ix];
    if (c->svc.bus >= 0 && i >= c->svc.ix && i < c->svc.ix + NSLOTS(SVC_STATES)) return &SVC_STATES[i - c->svc.ix];
    if (c->cps.br >= 0 && i >= c->cps.ix && i < c->cps.ix + NSLOTS(CPS_STATES)) return &CPS_STATES[i - c->cps.ix];
    *owner = OWNER_MOTOR;
    if (c->motor.enabled && i >= c->motor.ix && i < c->motor.ix + NSLOTS(MOTOR_STATES))
        return &MOTOR_STATES[i - c->motor.ix];
    return NULL;
}

/* Name, unit and description of state i, as modelDescription.xml has them
 * (after model_layout). */
void model_state_info(const Case *c, int i, char *name, int n, const char **unit, char *what, int nw)
{
    int owner, g = 0;
    const Slot *s = locate(c, i, &owner, &g);
    if (!s) {
        snprintf(name, n, "state %d", i);
        snprintf(what, nw, "state %d", i);
        *unit = "pu";
        return;
    }
    *unit = s->unit;
    if (owner == OWNER_MACHINE) {
        snprintf(name, n, "G%d.%s", g, s->name);
        snprintf(what, nw, "G%d %s", g, s->what);
    } else if (owner == OWNER_MOTOR) {
        snprintf(name, n, "%s", s->name);
        snprintf(what, nw, "induction motor (bus %d) %s", c->bus[c->motor.bus].number, s->what);
    } else {
        snprintf(name, n, "%s", s->name);
        snprintf(what, nw, "%s", s->what);
    }
}

/* Name of state i: for the messages of the divergence guard and the
 * evaluation. */
void model_state_name(const Case *c, int i, char *buf, int n)
{
    const char *unit;
    char what[1];
    model_state_info(c, i, buf, n, &unit, what, sizeof what);
}

/* The resource file lists the states of the modelDescription, by name and
 * in order; they must be this binary's.  A mismatch means the FMU's binary
 * and its model description come from different C sources (or one was
 * edited): every value reference of a state would point at another state. */
int model_check_state_names(const Case *c, char *msg)
{
    if (c->nx_named != c->nx) {
        snprintf(msg, MSG_LEN, "state layout mismatch: the model description (resources/operating_point.txt) "
                 "lists %d states, this binary's model has %d (the binary and the model description were "
                 "built from different C sources)", c->nx_named, c->nx);
        return -1;
    }
    char name[NAME_LEN];
    for (int i = 0; i < c->nx; i++) {
        model_state_name(c, i, name, sizeof name);
        if (strcmp(name, c->x_name[i]) != 0) {
            snprintf(msg, MSG_LEN, "state layout mismatch: state %d is %s in the model description "
                     "(resources/operating_point.txt), %s in this binary's model (the binary and the model "
                     "description were built from different C sources)", i, c->x_name[i], name);
            return -1;
        }
    }
    return 0;
}

#if defined(_WIN32)
#define MODEL_EXPORT __declspec(dllexport)
#else
#define MODEL_EXPORT __attribute__((visibility("default")))
#endif

/* For the builder (not an FMI function): the state table of the case in the
 * operating-point file at `path` (its state records are not needed), one
 * line a state, "name<TAB>unit<TAB>description\n", written to buf (n bytes,
 * NUL-terminated).  Returns the number of states, or -1 with the reason in
 * buf. */
MODEL_EXPORT int interarea_state_table(const char *path, char *buf, size_t n)
{
    if (!buf || n == 0) return -1;
    Case *c = calloc(1, sizeof *c);
    if (!c) { snprintf(buf, n, "out of memory"); return -1; }
    char msg[MSG_LEN];
    if (op_read(c, path, msg)) { snprintf(buf, n, "%s", msg); free(c); return -1; }
    int nx = model_layout(c);
    size_t used = 0;
    buf[0] = 0;
    for (int i = 0; i < nx; i++) {
        char name[NAME_LEN], what[256];
        const char *unit;
        model_state_info(c, i, name, sizeof name, &unit, what, sizeof what);
        int k = snprintf(buf + used, n - used, "%s\t%s\t%s\n", name, unit, what);
        if (k < 0 || (size_t)k >= n - used) {
            snprintf(buf, n, "state table longer than the %zu-byte buffer", n);
            free(c);
            return -1;
        }
        used += (size_t)k;
    }
    free(c);
    return nx;
}
