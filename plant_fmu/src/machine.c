/*
 * Synchronous machine: the subtransient model of PST's mac_sub (Sauer and
 * Pai, "Power System Dynamics and Stability", sec. 3.6 / 6.6), six states
 *
 *   x[0] delta  rotor angle (q axis) in the network frame, rad
 *   x[1] omega  speed, pu
 *   x[2] E'q    x[3] psi_kd    (d axis: field and damper winding)
 *   x[4] E'd    x[5] psi_kq    (q axis: two damper windings)
 *
 * Convention: a network phasor X relates to its d,q components by
 * X = (Xd + j Xq) e^{j(delta - pi/2)}; currents leave the machine.  psi_kq
 * has PST's sign (Sauer-Pai's psi_2q = -psi_kq), so in steady state
 * psi_kq = E'd + (x'q - xl) Iq and E'd = (xq - x'q) Iq.
 *
 * Subtransient fluxes (voltages behind x''):
 *   E''q = a_d E'q + b_d psi_kd,  a_d = (x''d-xl)/(x'd-xl), b_d = (x'd-x''d)/(x'd-xl)
 *   E''d = a_q E'd + b_q psi_kq,  likewise on the q axis
 * Stator (speed taken as 1 pu in the stator, as PST does; x''d = x''q):
 *   V = E'' - (ra + j x'') I       =>  a constant Norton admittance
 *   1/(ra + j x'') and a current source E''/(ra + j x'') at the terminal.
 * Rotor:
 *   d delta/dt = wb (omega - 1)
 *   2H d omega/dt = Pm - Pe - D (omega - 1),   Pe = Re(E'' conj(I)) (air gap)
 *   T'd0 dE'q/dt  = Efd - E'q - (xd-x'd) [Id - (x'd-x''d)/(x'd-xl)^2 (psi_kd + (x'd-xl) Id - E'q)]
 *   T''d0 dpsi_kd/dt = -psi_kd + E'q - (x'd-xl) Id
 *   T'q0 dE'd/dt  = -E'd + (xq-x'q) [Iq - (x'q-x''q)/(x'q-xl)^2 (-psi_kq + (x'q-xl) Iq + E'd)]
 *   T''q0 dpsi_kq/dt = -psi_kq + E'd + (x'q-xl) Iq
 * The 68-bus case's machines (kind MACH_SUB) have no saturation: their
 * data's factors are zero.
 *
 * PSS/E GENROU (kind MACH_GENROU) is this model with saturation of the
 * air-gap flux psi'' = |E''| (PSS/E's; ANDES' andes/models/synchronous/
 * genrou.py has the same equations, which makes it the oracle):
 *   S_e = S(psi''), quadratic through S(1.0) = S10, S(1.2) = S12 (saturation.c)
 *   T'd0 dE'q/dt gets - S_e E''q,   T'q0 dE'd/dt gets - S_e gqd E''d,
 *   gqd = (xq - xl)/(xd - xl).
 * Steady state with saturation, from V and I: psi'' = V + (ra + j x'') I
 * fixes S_e0; the q axis lies along (1 + S_e0 gqd) psi'' + j (xq - x'') I
 * (the steady-state E'd equation), then
 *   E_fd0 = (1 + S_e0) E''q + (xd - x'') Id,  E'q = E_fd0 - (xd - x'd) Id - S_e0 E''q,
 *   E'd = (xq - x'q) Iq - S_e0 gqd E''d   (and the dampers as above).
 * Without saturation this is the closed form below (delta along E_Q = V + (ra + j xq) I).
 *
 * PSS/E GENCLS (kind MACH_GENCLS): two states, delta and omega; a constant
 * E' behind ra + j x'd, E'' = j E' in the dq frame (E''d = 0).
 */
#include <math.h>
#include <stdio.h>
#include "model.h"

void machine_dq(const Machine *g, const double *x, double *Edpp, double *Eqpp)
{
    if (g->kind == MACH_GENCLS) { *Eqpp = g->Efd0; *Edpp = 0.0; return; }
    double ad = (g->xdpp - g->xl) / (g->xdp - g->xl), bd = (g->xdp - g->xdpp) / (g->xdp - g->xl);
    double aq = (g->xqpp - g->xl) / (g->xqp - g->xl), bq = (g->xqp - g->xqpp) / (g->xqp - g->xl);
    *Eqpp = ad * x[2] + bd * x[3];
    *Edpp = aq * x[4] + bq * x[5];
}

/* dq -> network frame rotation e^{j(delta - pi/2)} = sin(delta) - j cos(delta) */
static cplx rot(double delta) { return sin(delta) - I * cos(delta); }

/* Norton current source E''/(ra + j x'') in the network frame; *Epp gets E''. */
cplx machine_source(const Machine *g, const double *x, cplx *Epp, cplx *r)
{
    double Ed, Eq;
    machine_dq(g, x, &Ed, &Eq);
    double sn = sin(x[0]), cs = cos(x[0]);
    /* (Ed + j Eq)(sin - j cos), written out: one sincos per machine per evaluation */
    double er = Ed * sn + Eq * cs, ei = Eq * sn - Ed * cs;
    *r = sn - I * cs;
    *Epp = er + I * ei;
    double yr = creal(g->ypp), yi = cimag(g->ypp);
    return (er * yr - ei * yi) + I * (er * yi + ei * yr);
}

void machine_deriv(const Machine *g, const double *x, cplx Inet, cplx r, double efd, double pm, double wb,
                   double *dx, double *pe)
{
    /* Idq = Inet conj(r), r = e^{j(delta - pi/2)} */
    double ir = creal(Inet), ii = cimag(Inet), rr = creal(r), ri = cimag(r);
    double Id = ir * rr + ii * ri, Iq = ii * rr - ir * ri;
    double Ed, Eq;
    machine_dq(g, x, &Ed, &Eq);
    double P = Ed * Id + Eq * Iq;              /* Re(E'' conj(I)) in dq */
    *pe = P;
    dx[0] = wb * (x[1] - 1.0);
    dx[1] = (pm - P - g->D * (x[1] - 1.0)) / (2.0 * g->H);
    if (g->kind == MACH_GENCLS) return;
    double kd = (g->xdp - g->xdpp) / ((g->xdp - g->xl) * (g->xdp - g->xl));
    double kq = (g->xqp - g->xqpp) / ((g->xqp - g->xl) * (g->xqp - g->xl));
    dx[2] = (efd - x[2] - (g->xd - g->xdp) * (Id - kd * (x[3] + (g->xdp - g->xl) * Id - x[2]))) / g->Td0p;
    dx[3] = (-x[3] + x[2] - (g->xdp - g->xl) * Id) / g->Td0pp;
    dx[4] = (-x[4] + (g->xq - g->xqp) * (Iq - kq * (-x[5] + (g->xqp - g->xl) * Iq + x[4]))) / g->Tq0p;
    dx[5] = (-x[5] + x[4] + (g->xqp - g->xl) * Iq) / g->Tq0pp;
    if (g->satB != 0.0) {
        double se = quadsat(g->satA, g->satB, sqrt(Ed * Ed + Eq * Eq));
        dx[2] -= se * Eq / g->Td0p;
        dx[4] -= se * g->gqd * Ed / g->Tq0p;
    }
}

/* GENCLS steady state: E' = V + (ra + j x'd) I, delta its angle. */
static int gencls_init(Machine *g, cplx V, cplx Inet, double *x, char *msg)
{
    if (!(g->xdp > 0)) {
        snprintf(msg, MSG_LEN, "machine G%d: GENCLS needs x'd > 0", g->number);
        return -1;
    }
    cplx E = V + (g->ra + I * g->xdp) * Inet;
    x[0] = carg(E);
    x[1] = 1.0;
    g->Efd0 = cabs(E);
    g->ypp = 1.0 / (g->ra + I * g->xdp);
    g->Pm = creal(E * conj(Inet));
    return 0;
}

/* The six rotor states at rest from the angle, the transient EMFs and the dq currents: the
 * subtransient fluxes follow from the leakage (psi''d = E'q - (x'd - xl) Id, psi''q = E'd + (x'q - xl) Iq). */
static void rotor_steady_state(const Machine *g, double delta, double Eqp, double Edp, double Id, double Iq,
                               double *x)
{
    x[0] = delta;
    x[1] = 1.0;
    x[2] = Eqp;
    x[3] = Eqp - (g->xdp - g->xl) * Id;
    x[4] = Edp;
    x[5] = Edp + (g->xqp - g->xl) * Iq;
}

/* GENROU steady state with saturation (the header's closed form). */
static void genrou_sat_init(Machine *g, cplx V, cplx Inet, double *x)
{
    cplx psi = V + (g->ra + I * g->xdpp) * Inet;
    double se = quadsat(g->satA, g->satB, cabs(psi));
    double delta = carg((1.0 + se * g->gqd) * psi + I * (g->xq - g->xdpp) * Inet);
    cplx r = conj(rot(delta));
    cplx Edq = psi * r, Idq = Inet * r;
    double Edpp = creal(Edq), Eqpp = cimag(Edq), Id = creal(Idq), Iq = cimag(Idq);
    double efd = (1.0 + se) * Eqpp + (g->xd - g->xdpp) * Id;
    double Eqp = efd - (g->xd - g->xdp) * Id - se * Eqpp;
    double Edp = (g->xq - g->xqp) * Iq - se * g->gqd * Edpp;
    rotor_steady_state(g, delta, Eqp, Edp, Id, Iq, x);
    g->Efd0 = efd;
    g->ypp = 1.0 / (g->ra + I * g->xdpp);
    g->Pm = Edpp * Id + Eqpp * Iq;
}

/* Steady state from the terminal voltage V and the current I leaving the
 * machine: closed form (no saturation).  Sets Pm and Efd0. */
int machine_init(Machine *g, cplx V, cplx Inet, double *x, char *msg)
{
    if (g->kind == MACH_GENCLS) return gencls_init(g, V, Inet, x, msg);
    if (!(g->xdp > g->xl && g->xqp > g->xl && g->xdpp < g->xdp && g->xqpp < g->xqp)) {
        snprintf(msg, MSG_LEN, "machine G%d: reactances must satisfy xl < x''d < x'd and xl < x''q < x'q", g->number);
        return -1;
    }
    if (fabs(g->xdpp - g->xqpp) > 1e-12 * g->xdpp) {
        snprintf(msg, MSG_LEN, "machine G%d: x''d = %g differs from x''q = %g; this model needs them equal",
                 g->number, g->xdpp, g->xqpp);
        return -1;
    }
    g->satA = g->satB = 0.0;
    g->gqd = (g->xq - g->xl) / (g->xd - g->xl);
    if (g->kind == MACH_GENROU && quadsat_coeffs(1.0, g->S10, 1.2, g->S12, &g->satA, &g->satB)) {
        snprintf(msg, MSG_LEN, "machine G%d: saturation S10 = %g, S12 = %g define no quadratic curve "
                 "(1.0 S10 = 1.2 S12)", g->number, g->S10, g->S12);
        return -1;
    }
    if (g->satB != 0.0) { genrou_sat_init(g, V, Inet, x); return 0; }
    cplx EQ = V + (g->ra + I * g->xq) * Inet;
    double delta = carg(EQ);
    cplx r = conj(rot(delta));
    cplx Vdq = V * r, Idq = Inet * r;
    double Id = creal(Idq), Iq = cimag(Idq);
    /* With ra: Vq = E'q - x'd Id - ra Iq on the d axis, Vd = E'd + x'q Iq - ra Id. */
    double Edp = (g->xq - g->xqp) * Iq;
    double Eqp = cimag(Vdq) + g->xdp * Id + g->ra * Iq;
    rotor_steady_state(g, delta, Eqp, Edp, Id, Iq, x);
    g->Efd0 = Eqp + (g->xd - g->xdp) * Id;
    g->ypp = 1.0 / (g->ra + I * g->xdpp);
    double Ed, Eq;
    machine_dq(g, x, &Ed, &Eq);
    g->Pm = Ed * Id + Eq * Iq;
    return 0;
}
