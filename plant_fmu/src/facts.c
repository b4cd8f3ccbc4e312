/*
 * FACTS devices: the structure of the paper's Figs. 3 (CSC), 4 (SVC), 6 (CPS),
 * with the limits of the case file, enforced whatever the input.
 *
 * CSC (1 state):  T_csc dkc/dt = kc_ref + u_ss - kc, non-windup in [kc_min, kc_max].
 *   Series reactance of its branch x (1 - kc).
 * CPS (1 state):  T_cps dphi/dt = phi_ref + u_ss - phi, non-windup in [phi_min, phi_max].
 *   Added to the phase shift of its branch at the CPS's from end.
 * SVC (3 states, V_m, x_reg, B):
 *   T_m dV_m/dt = |V| - V_m                                  (measurement)
 *   e = V_ref + u_ss - V_m
 *   T_v2 dx_reg/dt = K_r e - x_reg;  y = x_reg + (T_v1/T_v2)(K_r e - x_reg)   (regulator K_r (1+sT_v1)/(1+sT_v2))
 *   T_svc dB/dt = y - B, non-windup in [B_min, B_max]        (thyristor lag)
 *   A shunt susceptance B at its bus (B > 0 capacitive), B0 = Q_pf / V0^2.
 * The reference settings (kc_ref, phi_ref, V_ref) follow from the operating point.
 */
#include <math.h>
#include <stdio.h>
#include "model.h"

double csc_kc(const Csc *d, const double *x) { return clampd(x[d->ix], d->kmin, d->kmax); }
double cps_phi(const Cps *d, const double *x) { return clampd(x[d->ix], d->pmin, d->pmax); }
double svc_B(const Svc *d, const double *x) { return clampd(x[d->ix + 2], d->Bmin, d->Bmax); }

void csc_deriv(const Csc *d, const double *x, double u, double *dx)
{
    double k = x[d->ix];
    dx[d->ix] = nonwindup((d->ref + u - clampd(k, d->kmin, d->kmax)) / d->T, k, d->kmin, d->kmax);
}

void cps_deriv(const Cps *d, const double *x, double u, double *dx)
{
    double p = x[d->ix];
    dx[d->ix] = nonwindup((d->ref + u - clampd(p, d->pmin, d->pmax)) / d->T, p, d->pmin, d->pmax);
}

void svc_deriv(const Svc *d, const double *x, double u, double vmag, double *dx)
{
    const double *s = x + d->ix;
    double e = d->Vref + u - s[0];
    double y = s[1] + d->Tv1 / d->Tv2 * (d->Kr * e - s[1]);
    dx[d->ix] = (vmag - s[0]) / d->Tm;
    dx[d->ix + 1] = (d->Kr * e - s[1]) / d->Tv2;
    dx[d->ix + 2] = nonwindup((y - clampd(s[2], d->Bmin, d->Bmax)) / d->Tsvc, s[2], d->Bmin, d->Bmax);
}

void csc_init(Csc *d, double *x) { x[d->ix] = d->kc0; d->ref = d->kc0; }
void cps_init(Cps *d, double *x) { x[d->ix] = d->phi0; d->ref = d->phi0; }

int svc_init(Svc *d, double vmag, double *x, char *msg)
{
    if (d->B0 < d->Bmin || d->B0 > d->Bmax) {
        snprintf(msg, MSG_LEN, "SVC: initial B = %.4g pu is outside [%g, %g]", d->B0, d->Bmin, d->Bmax);
        return -1;
    }
    x[d->ix] = vmag;
    x[d->ix + 1] = d->B0;
    x[d->ix + 2] = d->B0;
    d->Vref = vmag + d->B0 / d->Kr;
    return 0;
}

/* Series admittance y and complex ratio t of a branch with series reactance
 * x_series and total shift (rad): the pi model of design/network.py,
 *   [I_f; I_t] = [y/|t|^2, -y/conj(t); -y/t, y] [V_f; V_t]  (+ charging). */
void branch_stamp(const Branch *br, double x_series, double shift, cplx *y, cplx *tt)
{
    double d = br->r * br->r + x_series * x_series;
    *y = (br->r - I * x_series) / d;
    *tt = shift == 0.0 ? br->tap : br->tap * (cos(shift) + I * sin(shift));
}
