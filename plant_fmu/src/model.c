/*
 * The plant as a whole: initialization from the operating point, one
 * derivative evaluation (network, then every device), outputs, scheduled
 * events and the fixed-step integrator of the co-simulation.  The state
 * layout is in states.c, the variables by value reference in variables.c.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "model.h"

/* Current that the rest of the network draws from bus i at the voltages V
 * (branches, shunts, loads, motor, SVC): at a machine bus it is the
 * machine's current, elsewhere it must vanish. */
static void injections(const Model *m, const cplx *V, cplx *Iinj)
{
    const Case *c = &m->c;
    for (int i = 0; i < c->nbus; i++) {
        const Bus *b = &c->bus[i];
        Iinj[i] = (b->gsh + I * b->bsh + b->yz) * V[i] + load_current(b, V[i], NULL);
    }
    for (int k = 0; k < c->nbr; k++) {
        if (!m->d.in_service[k]) continue;
        const Branch *br = &c->br[k];
        double xs = br->x, sh = br->shift;
        if (k == c->csc.br) xs = br->x * (1.0 - c->csc.kc0);
        if (k == c->cps.br) sh = br->shift + c->cps.sign * c->cps.phi0;
        cplx y, t;
        branch_stamp(br, xs, sh, &y, &t);
        cplx bc = I * 0.5 * br->b;
        cplx Vf = V[br->f], Vt = V[br->t];
        Iinj[br->f] += (y + bc) / (br->tap * br->tap) * Vf - y / conj(t) * Vt;
        Iinj[br->t] += -y / t * Vf + (y + bc) * Vt;
    }
    if (c->svc.bus >= 0) Iinj[c->svc.bus] += I * c->svc.B0 * V[c->svc.bus];
}

/* The model of the operating point in the file `oppath`, with every variable
 * at its default: what fmi2Instantiate and fmi2Reset build.  On failure the
 * model is cleared (m->msg says why); model_free is still safe. */
int model_load(Model *m, const char *oppath)
{
    net_free(&m->net);
    memset(m, 0, sizeof *m);
    if (op_read(&m->c, oppath, m->msg)) return -1;
    if (net_alloc(&m->net, m->c.nbus)) { snprintf(m->msg, MSG_LEN, "out of memory"); return -1; }
    if (model_setup(m)) return -1;
    model_set_defaults(m);
    return 0;
}

void model_free(Model *m) { net_free(&m->net); }

int model_setup(Model *m)
{
    Case *c = &m->c;
    char *msg = m->msg;
    model_layout(c);
    if (model_check_state_names(c, msg)) return -1;
    if (c->ref_mach < 0 || c->ref_mach >= c->nmach) { snprintf(msg, MSG_LEN, "bad reference machine"); return -1; }
    for (int k = 0; k < c->nexc; k++)
        if (c->mach[c->exc[k].mach].kind == MACH_GENCLS) {
            snprintf(msg, MSG_LEN, "machine G%d is GENCLS (a constant E'): it takes no exciter", c->mach[c->exc[k].mach].number);
            return -1;
        }
    Dyn *d = &m->d;
    for (int k = 0; k < c->nbr; k++) d->in_service[k] = (unsigned char)(c->br[k].in_service0 != 0);
    double *x = d->x;

    /* motor first: it takes its share of its bus's load */
    double qmot = 0.0, pmot = 0.0;
    if (c->motor.enabled) {
        Motor *mo = &c->motor;
        pmot = mo->pfrac * c->bus[mo->bus].pl;
        if (!(pmot > 0.0 && mo->loading > 0.0)) {
            snprintf(msg, MSG_LEN, "induction motor at bus %d: the bus has no active load to serve", c->bus[mo->bus].number);
            return -1;
        }
        mo->S = pmot / mo->loading;
        if (motor_init(mo, c->bus[mo->bus].v0, c->wb, x + mo->ix, &qmot, msg)) return -1;
    }
    for (int i = 0; i < c->nbus; i++) {
        Bus *b = &c->bus[i];
        double pl = b->pl, ql = b->ql;
        if (c->motor.enabled && i == c->motor.bus) { pl -= pmot; ql -= qmot; }
        double v = cabs(b->v0);
        b->yz = (b->mixp[0] * pl - I * b->mixq[0] * ql) / (v * v);
        b->ci = (b->mixp[1] * pl - I * b->mixq[1] * ql) / v;
        b->cp = (b->mixp[2] * pl - I * b->mixq[2] * ql);
        b->nonlin = (b->ci != 0.0 || b->cp != 0.0);
        if (v < LOAD_VLOW && b->nonlin) {
            snprintf(msg, MSG_LEN, "bus %d: solved voltage %.3f pu is below %.1f pu where non-impedance loads "
                     "turn into impedance; the conversion at V0 would not hold", b->number, v, LOAD_VLOW);
            return -1;
        }
    }
    Svc *sv = &c->svc;
    if (sv->bus >= 0) {
        double vs = cabs(c->bus[sv->bus].v0);
        sv->B0 = sv->B0 / (vs * vs);     /* the reader stored Q (pu): B0 = Q / V0^2 */
        if (svc_init(sv, vs, x, msg)) return -1;
    }
    if (c->csc.br >= 0) csc_init(&c->csc, x);
    if (c->cps.br >= 0) cps_init(&c->cps, x);

    cplx V0[MAX_BUS], Iinj[MAX_BUS];
    for (int i = 0; i < c->nbus; i++) V0[i] = c->bus[i].v0;
    injections(m, V0, Iinj);
    int is_gen[MAX_BUS] = {0};
    for (int g = 0; g < c->nmach; g++) is_gen[c->mach[g].bus]++;
    if (c->motor.enabled) Iinj[c->motor.bus] += V0[c->motor.bus] / c->motor.Zp - motor_source(&c->motor, x + c->motor.ix);
    double worst = 0.0; int wbus = 0;
    for (int i = 0; i < c->nbus; i++)
        if (!is_gen[i] && cabs(Iinj[i]) > worst) { worst = cabs(Iinj[i]); wbus = i; }
    if (worst > 1e-6) {
        snprintf(msg, MSG_LEN, "the operating point does not satisfy the network equations: current mismatch "
                 "%.3g pu at bus %d (is it a converged power flow of this case?)", worst, c->bus[wbus].number);
        return -1;
    }
    /* Machines sharing a bus: each its own share of the bus's generation
     * (the reader's P, Q, from the power flow), the shares checked against
     * the bus's current; alone on its bus a machine takes that current. */
    cplx Ishare[MAX_BUS];
    for (int i = 0; i < c->nbus; i++) Ishare[i] = 0.0;
    for (int g = 0; g < c->nmach; g++) {
        Machine *mg = &c->mach[g];
        cplx Ig = Iinj[mg->bus];
        if (is_gen[mg->bus] > 1) {
            Ig = conj((mg->Pg + I * mg->Qg) / V0[mg->bus]);
            Ishare[mg->bus] += Ig;
        }
        if (machine_init(mg, V0[mg->bus], Ig, x + mg->ix, msg)) return -1;
    }
    for (int i = 0; i < c->nbus; i++)
        if (is_gen[i] > 1 && cabs(Ishare[i] - Iinj[i]) > 1e-6) {
            snprintf(msg, MSG_LEN, "bus %d: the shares of its %d machines add up to a current %.3g pu away from "
                     "the bus's (are their P and Q the power flow's?)", c->bus[i].number, is_gen[i],
                     cabs(Ishare[i] - Iinj[i]));
            return -1;
        }
    for (int k = 0; k < c->ngov; k++) {
        Gov *t = &c->gov[k];
        if (gov_init(t, c->mach[t->mach].Pm, x + t->ix, msg)) return -1;
    }
    for (int k = 0; k < c->nexc; k++) {
        Exciter *e = &c->exc[k];
        const Machine *mg = &c->mach[e->mach];
        if (exc_init(e, mg->Efd0, cabs(V0[mg->bus]), x + e->ix, msg)) return -1;
    }
    for (int k = 0; k < c->npss; k++) pss_init(&c->pss[k], x + c->pss[k].ix);
    m->eval_valid = m->out_valid = 0;
    m->net.valid = 0;
    return 0;
}

static double clip_input(double u) { return clampd(u, -INPUT_CLIP, INPUT_CLIP); }

/* The message for a non-finite state or derivative: a state first (the
 * cause: its derivatives and its neighbours' follow), else a derivative. */
static int eval_fail(Model *m)
{
    const Case *c = &m->c;
    char name[NAME_LEN];
    for (int pass = 0; pass < 2; pass++)
        for (int i = 0; i < c->nx; i++) {
            double v = pass ? m->dx[i] : m->d.x[i];
            if (isfinite(v)) continue;
            model_state_name(c, i, name, sizeof name);
            snprintf(m->msg, MSG_LEN, "non-finite %s of %s (value %g, derivative %g) at t = %.9g s",
                     pass ? "derivative" : "value", name, m->d.x[i], m->dx[i], m->d.t);
            return -1;
        }
    snprintf(m->msg, MSG_LEN, "non-finite state or derivative at t = %.9g s", m->d.t);
    return -1;
}

int model_eval(Model *m)
{
    Case *c = &m->c;
    Net *n = &m->net;
    const double *x = m->d.x;
    double *dx = m->dx;
    m->n_eval++;
    m->epoch++;
    /* A non-finite state (restored, set or diverged) is named before the
     * network or a device turns it into a less telling failure.  x * 0 is 0
     * for a finite x and NaN otherwise: one sum tests them all. */
    double xchk = 0.0;
    for (int i = 0; i < c->nx; i++) xchk += x[i] * 0.0;
    if (!(xchk == 0.0)) return eval_fail(m);
    if (net_prepare(m)) return -1;
    cplx Isrc[MAX_BUS], Epp[MAX_MACH], rot[MAX_MACH];
    for (int k = 0; k < n->nK; k++) Isrc[k] = 0.0;
    for (int g = 0; g < c->nmach; g++)
        Isrc[n->kpos[c->mach[g].bus]] += machine_source(&c->mach[g], x + c->mach[g].ix, &Epp[g], &rot[g]);
    if (c->motor.enabled) Isrc[n->kpos[c->motor.bus]] += motor_source(&c->motor, x + c->motor.ix);
    m->kc = c->csc.br >= 0 ? csc_kc(&c->csc, x) : 0.0;
    m->phi = c->cps.br >= 0 ? cps_phi(&c->cps, x) : 0.0;
    m->B = c->svc.bus >= 0 ? svc_B(&c->svc, x) : 0.0;
    if (net_solve(m, Isrc, m->kc, m->phi, m->B)) return -1;
    for (int g = 0; g < c->nmach; g++) {
        const Machine *mg = &c->mach[g];
        const double *xg = x + mg->ix;
        cplx V = m->Vk[n->kpos[mg->bus]];
        cplx dE = Epp[g] - V;
        double yr = creal(mg->ypp), yi = cimag(mg->ypp);
        cplx Ig = (creal(dE) * yr - cimag(dE) * yi) + I * (creal(dE) * yi + cimag(dE) * yr);
        double vt = sqrt(creal(V) * creal(V) + cimag(V) * cimag(V)), vs = 0.0, efd = mg->Efd0;
        if (mg->pss >= 0) {
            const Pss *p = &c->pss[mg->pss];
            vs = pss_out(p, x + p->ix, xg[1]);
            pss_deriv(p, x + p->ix, xg[1], dx + p->ix);
        }
        if (mg->exc >= 0) {
            const Exciter *e = &c->exc[mg->exc];
            efd = exc_efd(e, x + e->ix, vt, vs);
            exc_deriv(e, x + e->ix, vt, vs, dx + e->ix);
        }
        double pm = mg->Pm;
        if (mg->gov >= 0) {
            const Gov *t = &c->gov[mg->gov];
            pm = gov_pm(t, x + t->ix, xg[1]);
            gov_deriv(t, x + t->ix, xg[1], dx + t->ix);
        }
        machine_deriv(mg, xg, Ig, rot[g], efd, pm, c->wb, dx + mg->ix, &m->Pe[g]);
        m->Ig[g] = Ig;
        m->Qe[g] = cimag(V * conj(Ig));
        m->Efd[g] = efd;
    }
    if (c->csc.br >= 0) csc_deriv(&c->csc, x, clip_input(m->d.u_csc), dx);
    if (c->cps.br >= 0) cps_deriv(&c->cps, x, clip_input(m->d.u_cps), dx);
    if (c->svc.bus >= 0) {
        cplx Vs = m->Vk[n->kpos[c->svc.bus]];
        svc_deriv(&c->svc, x, clip_input(m->d.u_svc), sqrt(creal(Vs) * creal(Vs) + cimag(Vs) * cimag(Vs)), dx);
    }
    if (c->motor.enabled)
        motor_deriv(&c->motor, x + c->motor.ix, m->Vk[n->kpos[c->motor.bus]], c->wb, dx + c->motor.ix);
    /* Likewise for the derivatives. */
    double chk = 0.0;
    for (int i = 0; i < c->nx; i++) chk += dx[i] * 0.0;
    if (!(chk == 0.0)) return eval_fail(m);
    m->eval_valid = 1;
    m->out_valid = 0;
    return 0;
}

int model_ensure_eval(Model *m) { return m->eval_valid ? 0 : model_eval(m); }

int model_outputs(Model *m)
{
    if (!m->eval_valid && model_eval(m)) return -1;
    m->out_valid = 1;
    return 0;
}

cplx model_bus_voltage(Model *m, int i)
{
    if (m->vepoch[i] != m->epoch) { m->V[i] = net_bus_voltage(m, i); m->vepoch[i] = m->epoch; }
    return m->V[i];
}

void model_branch_flow(Model *m, int k, double *P, double *Q)
{
    if (m->fepoch[k] != m->epoch) { net_branch_flow(m, k, &m->Pf[k], &m->Qf[k]); m->fepoch[k] = m->epoch; }
    *P = m->Pf[k]; *Q = m->Qf[k];
}

#define EV_EPS 1e-9

int model_check_topology(Model *m, char *msg) { return net_islands(&m->c, m->d.in_service, msg); }

int model_apply_schedule(Model *m, double t)
{
    Dyn *d = &m->d;
    int changed = 0;
    if (d->sf_bus > 0 && d->sf_start >= 0.0 && !d->sf_done) {
        if (!d->sf_on && t >= d->sf_start - EV_EPS) { d->sf_on = 1; changed = 1; }
        if (d->sf_on && t >= d->sf_start + d->sf_dur - EV_EPS) { d->sf_on = 0; d->sf_done = 1; changed = 1; }
    }
    if (d->st_br >= 0 && d->st_time >= 0.0 && !d->st_done && t >= d->st_time - EV_EPS) {
        unsigned char trial[MAX_BR];
        memcpy(trial, d->in_service, (size_t)m->c.nbr);
        trial[d->st_br] = 0;
        char why[MSG_LEN];
        if (net_islands(&m->c, trial, why)) {
            snprintf(m->msg, MSG_LEN, "scheduled opening of %s at t = %g s: %s", m->c.br[d->st_br].name, t, why);
            return -1;
        }
        d->in_service[d->st_br] = 0;
        d->st_done = 1;
        changed = 1;
    }
    if (changed) m->eval_valid = m->out_valid = 0;
    return 0;
}

double model_next_event(const Model *m, double t)
{
    const Dyn *d = &m->d;
    double next = INFINITY;
    if (d->sf_bus > 0 && d->sf_start >= 0.0 && !d->sf_done) {
        double te = d->sf_on ? d->sf_start + d->sf_dur : d->sf_start;
        if (te > t + EV_EPS && te < next) next = te;
    }
    if (d->st_br >= 0 && d->st_time >= 0.0 && !d->st_done && d->st_time > t + EV_EPS && d->st_time < next)
        next = d->st_time;
    return next;
}

/* Hold the limited states inside their limits after an integrator step
 * (the non-windup derivatives keep them there in exact arithmetic; a finite
 * step can overshoot). */
void model_project_limits(Model *m)
{
    Case *c = &m->c;
    for (int j = 0; j < c->nlim; j++) {
        int i = c->lim_ix[j];
        m->d.x[i] = clampd(m->d.x[i], c->lim_lo[j], c->lim_hi[j]);
    }
}

/* One classical Runge-Kutta step of length h from the current state (no projection). */
static int rk4_raw(Model *m, const double *x0, double h)
{
    int nx = m->c.nx;
    double *x = m->d.x;
    static const double a[3] = {0.5, 0.5, 1.0};
    memcpy(x, x0, sizeof(double) * nx);
    m->eval_valid = 0;
    for (int s = 0; s < 4; s++) {
        if (model_eval(m)) { memcpy(x, x0, sizeof(double) * nx); return -1; }
        memcpy(m->rk[s + 1], m->dx, sizeof(double) * nx);
        if (s < 3)
            for (int i = 0; i < nx; i++) x[i] = x0[i] + a[s] * h * m->rk[s + 1][i];
    }
    for (int i = 0; i < nx; i++)
        x[i] = x0[i] + h / 6.0 * (m->rk[1][i] + 2.0 * m->rk[2][i] + 2.0 * m->rk[3][i] + m->rk[4][i]);
    m->eval_valid = m->out_valid = 0;
    return 0;
}

/* Switching functions of the integrator: g > 0 beyond a limit.  Where one
 * changes sign the right-hand side is not smooth: a non-windup state hitting
 * its limit makes its derivative jump to zero (kind SW_HIT); the algebraic
 * clamps of the static exciter (K_A = 200: practically bang-bang after a
 * fault) and of the PSS output put a kink in it (SW_KINK, either direction).
 * A fixed step across such a point is only first-order accurate, so the
 * step is shortened to end on it.  All are functions of the states alone. */
enum { SW_HIT = 1, SW_KINK = 2 };

static int switches(const Model *m, const double *x, double *g, int *kind, int *state, double *lim)
{
    const Case *c = &m->c;
    int n = 0;
    for (int j = 0; j < c->nlim; j++) {
        int i = c->lim_ix[j];
        g[n] = x[i] - c->lim_hi[j]; kind[n] = SW_HIT; state[n] = i; lim[n] = c->lim_hi[j]; n++;
        g[n] = c->lim_lo[j] - x[i]; kind[n] = SW_HIT; state[n] = i; lim[n] = c->lim_lo[j]; n++;
    }
    for (int k = 0; k < c->npss && n + 2 <= MAX_SW; k++) {
        const Pss *p = &c->pss[k];
        double y = pss_raw(p, x + p->ix, x[c->mach[p->mach].ix + 1]);
        g[n] = y - p->vmax; kind[n] = SW_KINK; state[n] = -1; n++;
        g[n] = p->vmin - y; kind[n] = SW_KINK; state[n] = -1; n++;
    }
    for (int k = 0; k < c->nexc && n + 2 <= MAX_SW; k++) {
        const Exciter *e = &c->exc[k];
        if (e->type != EXC_STATIC || !e->has_tr) continue;
        const Machine *mg = &c->mach[e->mach];
        double vs = 0.0;
        if (mg->pss >= 0) vs = pss_out(&c->pss[mg->pss], x + c->pss[mg->pss].ix, x[mg->ix + 1]);
        double u = exc_static_raw(e, x + e->ix, vs);
        g[n] = u - e->VRmax; kind[n] = SW_KINK; state[n] = -1; n++;
        g[n] = e->VRmin - u; kind[n] = SW_KINK; state[n] = -1; n++;
    }
    return n;
}

#define SW_TOL 1e-10     /* a switching point is located to |g| below this */
#define SW_MAX_SPLITS 16 /* per integrator step */

static int crossed(int kind, double g0, double g1)
{
    if (kind == SW_HIT) return g0 < -SW_TOL && g1 > 0.0;
    return (g0 < -SW_TOL && g1 > 0.0) || (g0 > SW_TOL && g1 < 0.0);
}

/* RK4 over h with switching-point location: when a switching function
 * changes sign within the step, the step is shortened (secant iteration on
 * its length, bracketed) to end on the switching point; a limited state is
 * set exactly on its limit; the rest of the step follows.  Deterministic:
 * the same inputs give the same sub-steps. */
static int rk4(Model *m, double h)
{
    Case *c = &m->c;
    int nx = c->nx;
    double *x0 = m->rk[0];
    double g0[MAX_SW], g1[MAX_SW], lim[MAX_SW];
    int kind[MAX_SW], st[MAX_SW];
    double rest = h;
    for (int split = 0; rest > 0.0; split++) {
        memcpy(x0, m->d.x, sizeof(double) * nx);
        int ns = switches(m, x0, g0, kind, st, lim);
        if (rk4_raw(m, x0, rest)) return -1;
        switches(m, m->d.x, g1, kind, st, lim);
        int jhit = -1; double th = 1.0;
        if (split < SW_MAX_SPLITS)
            for (int j = 0; j < ns; j++)
                if (crossed(kind[j], g0[j], g1[j])) {
                    double t = g0[j] / (g0[j] - g1[j]);
                    if (t < th) { th = t; jhit = j; }
                }
        if (jhit < 0 || th * rest < 1e-9 * h) { model_project_limits(m); return 0; }
        double sa = 0.0, ga = g0[jhit], sb = rest, gb = g1[jhit], s = th * rest;
        double gs[MAX_SW];
        for (int it = 0; it < 10; it++) {
            if (rk4_raw(m, x0, s)) return -1;
            switches(m, m->d.x, gs, kind, st, lim);
            double v = gs[jhit];
            if (fabs(v) < SW_TOL) break;
            if ((v > 0) == (gb > 0)) { sb = s; gb = v; } else { sa = s; ga = v; }
            s = sa - ga * (sb - sa) / (gb - ga);
        }
        m->n_split++;
        if (kind[jhit] == SW_HIT) m->d.x[st[jhit]] = lim[jhit];
        model_project_limits(m);
        rest -= s;
        if (rest < 1e-12 * h) break;
    }
    return 0;
}

/* The divergence guard's message for state i (kind 0 angle, 1 speed, 2 other). */
static int guard_fail(Model *m, int i, int kind)
{
    char name[NAME_LEN];
    double v = m->d.x[i];
    model_state_name(&m->c, i, name, sizeof name);
    if (!isfinite(v))
        snprintf(m->msg, MSG_LEN, "divergence guard: at t = %.9g s the state %s = %g is not finite", m->d.t, name, v);
    else if (kind == 1)
        snprintf(m->msg, MSG_LEN, "divergence guard: at t = %.9g s the rotor speed %s = %.6g pu is more than "
                 "%g pu from synchronous speed (the integration diverged or the machine is lost)",
                 m->d.t, name, v, GUARD_OMEGA_DEV);
    else
        snprintf(m->msg, MSG_LEN, "divergence guard: at t = %.9g s the state %s = %.6g is beyond +-%g "
                 "(the integration diverged)", m->d.t, name, v, GUARD_STATE_MAX);
    return -1;
}

/* Divergence guard (bounds and their reasons in model.h): every state
 * finite, every speed within GUARD_OMEGA_DEV of synchronous, every other
 * state within GUARD_STATE_MAX but two kinds that only have to be finite:
 * the absolute angles, and the SVC regulator's x_reg, a lag of K_r times
 * its input, which may be anything up to INPUT_CLIP (its output reaches the
 * network only through the clamped susceptance).  The outputs are
 * functions of the states, so the states are what is checked, after each
 * internal step (fmi2GetReal refuses a non-finite output besides).  The
 * machines' states come first in the layout (angle, speed, then the
 * fluxes: four, none for GENCLS), the devices' after them. */
int model_check_states(Model *m)
{
    const Case *c = &m->c;
    const double *x = m->d.x;
    int end = 0;
    for (int g = 0; g < c->nmach; g++) {
        int ix = c->mach[g].ix;
        if (!isfinite(x[ix])) return guard_fail(m, ix, 0);
        if (!(fabs(x[ix + 1] - 1.0) <= GUARD_OMEGA_DEV)) return guard_fail(m, ix + 1, 1);
        for (int i = ix + 2; i < ix + c->mach[g].nx; i++)
            if (!(fabs(x[i]) <= GUARD_STATE_MAX)) return guard_fail(m, i, 2);
        end = ix + c->mach[g].nx;
    }
    for (int i = end; i < c->nx; i++) {
        double bound = (c->svc.bus >= 0 && i == c->svc.ix + 1) ? INFINITY : GUARD_STATE_MAX;
        if (!(fabs(x[i]) <= bound)) return guard_fail(m, i, 2);
    }
    return 0;
}

/* Internal steps a communication step H needs: ceil(H / d.h), at least 1.
 * A double, so that an absurd H cannot overflow an int before it is
 * checked against COMM_MAX_SUBSTEPS. */
double model_substeps(const Model *m, double H)
{
    double n = ceil(H / m->d.h - 1e-9);
    return n < 1.0 ? 1.0 : n;
}

/* Co-simulation step from t0 over H: internal steps of at most d.h, equal
 * within the communication step, split at scheduled event times; the
 * divergence guard after each.  The caller has checked model_substeps(H)
 * against COMM_MAX_SUBSTEPS. */
int model_do_step(Model *m, double t0, double H)
{
    Dyn *d = &m->d;
    int nsub = (int)model_substeps(m, H);
    double hs = H / nsub, t = t0;
    if (model_apply_schedule(m, t)) return -1;
    for (int i = 1; i <= nsub; i++) {
        double tg = (i == nsub) ? t0 + H : t0 + i * hs;
        while (t < tg - EV_EPS) {
            double te = model_next_event(m, t), tn = tg;
            if (te < tg - EV_EPS) tn = te;
            d->t = t;
            if (rk4(m, tn - t)) return -1;
            t = tn;
            d->t = t;
            if (model_check_states(m)) return -1;
            if (model_apply_schedule(m, t)) return -1;
        }
    }
    d->t = t0 + H;
    return 0;
}
