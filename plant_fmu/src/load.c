/*
 * Loads.
 *
 * Static loads: per bus a mix of constant impedance (Z), current (I) and
 * power (P), each converted at the solved voltage V0.  The Z part is a
 * constant admittance in the network matrix.  The current drawn by the I and
 * P parts is
 *   I = ci V/max(|V|, VLOW) + cp V/max(|V|, VLOW)^2,
 *   ci = (P_I - j Q_I)/|V0|,  cp = P_P - j Q_P,
 * so below VLOW = 0.7 pu both turn into constant impedance, continuously.
 *
 * Induction motor, third order (PST mac_ind without the double cage; Kundur
 * sec. 7.2), states Re E', Im E' (network frame) and slip s:
 *   V = E' + (r_s + j X') I             (I into the motor)
 *   dE'/dt = -[E' - j (X0 - X') I]/T'0 - j wb s E'
 *   2H ds/dt = T_L - T_e,   T_e = Re(E' conj(I)),  T_L = T_L0 (1 - s)^2
 *   X0 = x_s + x_m,  X' = x_s + x_m x_r/(x_m + x_r),  T'0 = (x_r + x_m)/(wb r_r)
 * In the network: admittance 1/(r_s + j X') to ground at its bus and the
 * current source E'/(r_s + j X').
 */
#include <math.h>
#include <stdio.h>
#include "model.h"

cplx load_current(const Bus *b, cplx V, double D[4])
{
    double vm = cabs(V);
    double v1 = vm > LOAD_VLOW ? vm : LOAD_VLOW;
    cplx k = b->ci / v1 + b->cp / (v1 * v1);
    cplx Il = k * V;
    if (D) {
        /* dI = k dV + V (dk/d|V|) d|V|, d|V| = (Vr dVr + Vi dVi)/|V| */
        cplx dk = 0.0;
        if (vm > LOAD_VLOW) dk = -b->ci / (vm * vm) - 2.0 * b->cp / (vm * vm * vm);
        cplx g = (vm > 0.0) ? V * dk / vm : 0.0;
        cplx dIr = k + g * creal(V), dIi = I * k + g * cimag(V);
        D[0] = creal(dIr); D[1] = creal(dIi); D[2] = cimag(dIr); D[3] = cimag(dIi);
    }
    return Il;
}

static cplx motor_z(const Motor *mo, double s, double wb)
{
    return mo->Zp + I * (mo->X0 - mo->Xp) / (1.0 + I * wb * s * mo->T0p);
}

/* Slip at which the motor draws pfrac of its bus's active load at V; the
 * motor base S = P/loading.  Returns the reactive power drawn in *q_motor. */
int motor_init(Motor *mo, cplx V, double wb, double *x, double *q_motor, char *msg)
{
    double P = mo->S * mo->loading;      /* S set by the reader = P / loading */
    double zb = 1.0 / mo->S;             /* motor base impedance on the system base */
    mo->Rs = mo->rs * zb;
    mo->X0 = (mo->xs + mo->xm) * zb;
    mo->Xp = (mo->xs + mo->xm * mo->xr / (mo->xm + mo->xr)) * zb;
    mo->T0p = (mo->xr + mo->xm) / (wb * mo->rr);
    mo->Hs = mo->H * mo->S;
    mo->Zp = mo->Rs + I * mo->Xp;
    double v2 = creal(V * conj(V));
    /* P(s) rises from no load to the pull-out slip: bracket by a scan, then bisect. */
    double lo = 0.0, hi = -1.0, prev = 0.0;
    for (int k = 1; k <= 400; k++) {
        double s = 0.5 * k / 400.0;
        double p = creal(v2 / conj(motor_z(mo, s, wb)));
        if (p >= P) { hi = s; break; }
        if (p < prev) break;             /* past pull-out */
        prev = p; lo = s;
    }
    if (hi < 0.0) {
        snprintf(msg, MSG_LEN, "induction motor at bus %d: cannot draw %.4g pu at |V| = %.4f "
                 "(beyond pull-out); lower p_fraction or raise loading", mo->bus + 1, P, sqrt(v2));
        return -1;
    }
    for (int it = 0; it < 200 && hi - lo > 1e-15; it++) {
        double s = 0.5 * (lo + hi);
        if (creal(v2 / conj(motor_z(mo, s, wb))) < P) lo = s; else hi = s;
    }
    double s = 0.5 * (lo + hi);
    cplx Im = V / motor_z(mo, s, wb);
    cplx E = V - mo->Zp * Im;
    x[0] = creal(E); x[1] = cimag(E); x[2] = s;
    mo->s0 = s;
    mo->TL0 = creal(E * conj(Im)) / ((1.0 - s) * (1.0 - s));
    *q_motor = cimag(V * conj(Im));
    return 0;
}

cplx motor_source(const Motor *mo, const double *x) { return (x[0] + I * x[1]) / mo->Zp; }

void motor_deriv(const Motor *mo, const double *x, cplx V, double wb, double *dx)
{
    cplx E = x[0] + I * x[1];
    double s = x[2];
    cplx Im = (V - E) / mo->Zp;
    cplx dE = -(E - I * (mo->X0 - mo->Xp) * Im) / mo->T0p - I * wb * s * E;
    double Te = creal(E * conj(Im));
    double TL = mo->TL0 * (1.0 - s) * (1.0 - s);
    dx[0] = creal(dE); dx[1] = cimag(dE);
    dx[2] = (TL - Te) / (2.0 * mo->Hs);
}
