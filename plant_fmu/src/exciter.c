/*
 * Excitation systems and the power system stabilizer.
 *
 * IEEE DC1 (PST exc_dc12 structure), states in order
 *   [V_TR if T_R > 0], V_R, E_fd, R_f
 *   T_R dV_TR/dt = V_t - V_TR                   (V_TR = V_t when T_R = 0)
 *   V_F = (K_F/T_F) E_fd - R_f                  (rate feedback s K_F/(1 + s T_F))
 *   T_A dV_R/dt = K_A (V_ref - V_TR + V_S - V_F) - V_R,  non-windup in [V_Rmin, V_Rmax]
 *   T_E dE_fd/dt = V_R - (K_E + S_E(E_fd)) E_fd, S_E(E) = A exp(B E) through the
 *                  two points (E1, S_E(E1)), (E2, S_E(E2))
 *   T_F dR_f/dt = (K_F/T_F) E_fd - R_f
 *
 * PSS/E IEEEX1 (ANDES' andes/models/exciter/ieeex1.py, its oracle, has the same
 * blocks), states in order [V_TR if T_R > 0], [x_LL if T_B > 0], V_R, E_fd, x_F:
 *   T_R dV_TR/dt = V_t - V_TR
 *   V_F = (K_F/T_F)(E_fd - x_F)                 (rate feedback s K_F/(1 + s T_F))
 *   v_i = V_ref - V_TR + V_S - V_F
 *   T_B dx_LL/dt = v_i - x_LL,  y_LL = x_LL + (T_C/T_B)(v_i - x_LL)   (y_LL = v_i when T_B = 0)
 *   T_A dV_R/dt = K_A y_LL - V_R,  non-windup in [V_Rmin, V_Rmax]
 *   T_E dE_fd/dt = V_R - K_E E_fd - S(E_fd) E_fd,  S quadratic (saturation.c)
 *   T_F dx_F/dt = E_fd - x_F
 * The limits are fixed, as in the IEEE type 1 (DC1A) model, and as ANDES 2.0
 * computes its IEEEX1: it declares bounds V_Rmax V_t, but its anti-windup
 * lag keeps the fixed ones (in the NPCC fault run its V_R stays at
 * V_Rmax = 4.26 while the terminal voltage is 0.85 pu).
 *
 * Static exciter (PST smpexc without lead-lag, T_A = 0), state [V_TR if T_R > 0]:
 *   E_fd = clamp(K_A (V_ref - V_TR + V_S), V_Rmin, V_Rmax)
 *
 * Speed-input PSS, states x_w (washout), x_1, x_2 (lead-lags):
 *   u = K (omega - 1);  T_w dx_w/dt = u - x_w;  y_w = u - x_w
 *   T_d1 dx_1/dt = y_w - x_1;  y_1 = x_1 + (T_n1/T_d1)(y_w - x_1)    (same for x_2)
 *   V_S = clamp(y_2, v_min, v_max)        (output limits: no state to wind up)
 */
#include <math.h>
#include <stdio.h>
#include "model.h"

double clampd(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

/* Non-windup limit on an integrating state: hold it at a limit while the
 * derivative pushes it further out. */
double nonwindup(double dxdt, double x, double lo, double hi)
{
    if (x >= hi && dxdt > 0.0) return 0.0;
    if (x <= lo && dxdt < 0.0) return 0.0;
    return dxdt;
}

static double sat(const Exciter *e, double efd) { return e->satA * exp(e->satB * efd); }

int exc_nx(const Exciter *e)
{
    if (e->type == EXC_DC1) return e->has_tr + 3;
    if (e->type == EXC_IEEEX1) return e->has_tr + e->has_ll + 3;
    return e->has_tr;
}

double exc_efd(const Exciter *e, const double *x, double vt, double vs)
{
    if (e->type == EXC_DC1) return x[e->has_tr + 1];
    if (e->type == EXC_IEEEX1) return x[e->has_tr + e->has_ll + 1];
    double vtr = e->has_tr ? x[0] : vt;
    return clampd(e->KA * (e->Vref - vtr + vs), e->VRmin, e->VRmax);
}

void exc_deriv(const Exciter *e, const double *x, double vt, double vs, double *dx)
{
    int o = e->has_tr;
    double vtr = o ? x[0] : vt;
    if (o) dx[0] = (vt - x[0]) / e->TR;
    if (e->type == EXC_IEEEX1) {
        int r = o + e->has_ll;
        double vr = clampd(x[r], e->VRmin, e->VRmax), efd = x[r + 1], xf = x[r + 2];
        double vi = e->Vref - vtr + vs - e->KF / e->TF * (efd - xf);
        double yll = vi;
        if (e->has_ll) {
            yll = x[o] + e->TC / e->TB * (vi - x[o]);
            dx[o] = (vi - x[o]) / e->TB;
        }
        dx[r] = nonwindup((e->KA * yll - x[r]) / e->TA, x[r], e->VRmin, e->VRmax);
        dx[r + 1] = (vr - e->KE * efd - quadsat(e->satA, e->satB, efd) * efd) / e->TE;
        dx[r + 2] = (efd - xf) / e->TF;
        return;
    }
    if (e->type != EXC_DC1) return;
    double vr = clampd(x[o], e->VRmin, e->VRmax), efd = x[o + 1], rf = x[o + 2];
    double vf = e->KF / e->TF * efd - rf;
    dx[o] = nonwindup((e->KA * (e->Vref - vtr + vs - vf) - vr) / e->TA, x[o], e->VRmin, e->VRmax);
    dx[o + 1] = (vr - (e->KE + sat(e, efd)) * efd) / e->TE;
    dx[o + 2] = (e->KF / e->TF * efd - rf) / e->TF;
}

int exc_init(Exciter *e, double efd, double vt, double *x, char *msg)
{
    int o = e->has_tr;
    if (o) x[0] = vt;
    if (e->type == EXC_IEEEX1) {
        if (!(e->TA > 0 && e->TE > 0 && e->TF > 0 && e->KA > 0 && e->TB >= 0)) {
            snprintf(msg, MSG_LEN, "exciter of machine %d: IEEEX1 needs T_A, T_E, T_F, K_A > 0", e->mach + 1);
            return -1;
        }
        if (e->TB == 0.0 && e->TC != 0.0) {
            snprintf(msg, MSG_LEN, "exciter of machine %d: IEEEX1 with T_B = 0 needs T_C = 0 (a pure lead)", e->mach + 1);
            return -1;
        }
        if (quadsat_coeffs(e->E1, e->SE1, e->E2, e->SE2, &e->satA, &e->satB)) {
            snprintf(msg, MSG_LEN, "exciter of machine %d: saturation points (%g, %g), (%g, %g) define no "
                     "quadratic curve", e->mach + 1, e->E1, e->SE1, e->E2, e->SE2);
            return -1;
        }
        double vr = (e->KE + quadsat(e->satA, e->satB, efd)) * efd;
        if (vr > e->VRmax || vr < e->VRmin) {
            snprintf(msg, MSG_LEN, "exciter of machine %d: initial V_R = %.4g is outside [%g, %g]",
                     e->mach + 1, vr, e->VRmin, e->VRmax);
            return -1;
        }
        int r = o + e->has_ll;
        if (e->has_ll) x[o] = vr / e->KA;
        x[r] = vr; x[r + 1] = efd; x[r + 2] = efd;
        e->Vref = vt + vr / e->KA;
        return 0;
    }
    if (e->type == EXC_DC1) {
        if (!(e->TA > 0 && e->TE > 0 && e->TF > 0 && e->KA > 0)) {
            snprintf(msg, MSG_LEN, "exciter of machine %d: DC1 needs T_A, T_E, T_F, K_A > 0", e->mach + 1);
            return -1;
        }
        e->satA = 0.0; e->satB = 0.0;
        if (e->SE1 > 0 && e->SE2 > 0 && e->E2 != e->E1) {
            e->satB = log(e->SE2 / e->SE1) / (e->E2 - e->E1);
            e->satA = e->SE1 / exp(e->satB * e->E1);
        }
        double vr = (e->KE + sat(e, efd)) * efd;
        if (vr > e->VRmax || vr < e->VRmin) {
            snprintf(msg, MSG_LEN, "exciter of machine %d: initial V_R = %.4g is outside [%g, %g]",
                     e->mach + 1, vr, e->VRmin, e->VRmax);
            return -1;
        }
        x[o] = vr; x[o + 1] = efd; x[o + 2] = e->KF / e->TF * efd;
        e->Vref = vt + vr / e->KA;
    } else {
        if (!(e->KA > 0)) { snprintf(msg, MSG_LEN, "static exciter of machine %d: K_A must be > 0", e->mach + 1); return -1; }
        if (efd > e->VRmax || efd < e->VRmin) {
            snprintf(msg, MSG_LEN, "static exciter of machine %d: initial E_fd = %.4g is outside [%g, %g]",
                     e->mach + 1, efd, e->VRmin, e->VRmax);
            return -1;
        }
        e->Vref = vt + efd / e->KA;
    }
    return 0;
}

static double leadlag(double u, double x, double tn, double td) { return x + tn / td * (u - x); }

/* PSS output before its limits */
double pss_raw(const Pss *p, const double *x, double omega)
{
    double u = p->K * (omega - 1.0);
    double yw = u - x[0];
    double y1 = leadlag(yw, x[1], p->Tn1, p->Td1);
    return leadlag(y1, x[2], p->Tn2, p->Td2);
}

double pss_out(const Pss *p, const double *x, double omega)
{
    return clampd(pss_raw(p, x, omega), p->vmin, p->vmax);
}

/* Static exciter's regulator output before its limits (needs T_R > 0) */
double exc_static_raw(const Exciter *e, const double *x, double vs)
{
    return e->KA * (e->Vref - x[0] + vs);
}

void pss_deriv(const Pss *p, const double *x, double omega, double *dx)
{
    double u = p->K * (omega - 1.0);
    double yw = u - x[0];
    double y1 = leadlag(yw, x[1], p->Tn1, p->Td1);
    dx[0] = (u - x[0]) / p->Tw;
    dx[1] = (yw - x[1]) / p->Td1;
    dx[2] = (y1 - x[2]) / p->Td2;
}

void pss_init(const Pss *p, double *x) { (void)p; x[0] = x[1] = x[2] = 0.0; }
