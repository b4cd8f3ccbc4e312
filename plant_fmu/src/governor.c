/*
 * PSS/E TGOV1 steam turbine governor, two states (the block diagram of the
 * PSS/E model library; ANDES' andes/models/governor/tgov1.py has the same):
 *
 *   x[0] valve position  T1 dx0/dt = (P_ref - (omega - 1)) / R - x0,
 *                        non-windup in [V_min, V_max]
 *   x[1] reheater lag    T3 dx1/dt = x0 - x1
 *   P_m = x1 + (T2/T3)(x0 - x1) - D_t (omega - 1)
 *
 * The machine takes P_m as its mechanical torque (speed taken as 1 pu, as
 * its stator does).  R, V_min, V_max and D_t are on the system base (the
 * builder converts them from the machine's: R * S_sys/S_mach, the others
 * * S_mach/S_sys).  P_ref = R P_m0: steady state at the operating point.
 */
#include <math.h>
#include <stdio.h>
#include "model.h"

double gov_pm(const Gov *t, const double *x, double omega)
{
    double valve = clampd(x[0], t->Vmin, t->Vmax);
    return x[1] + t->T2 / t->T3 * (valve - x[1]) - t->Dt * (omega - 1.0);
}

void gov_deriv(const Gov *t, const double *x, double omega, double *dx)
{
    double valve = clampd(x[0], t->Vmin, t->Vmax);
    dx[0] = nonwindup(((t->Pref - (omega - 1.0)) / t->R - x[0]) / t->T1, x[0], t->Vmin, t->Vmax);
    dx[1] = (valve - x[1]) / t->T3;
}

int gov_init(Gov *t, double pm, double *x, char *msg)
{
    if (!(t->R > 0 && t->T1 > 0 && t->T3 > 0)) {
        snprintf(msg, MSG_LEN, "governor of machine %d: TGOV1 needs R, T1, T3 > 0", t->mach + 1);
        return -1;
    }
    if (pm > t->Vmax || pm < t->Vmin) {
        snprintf(msg, MSG_LEN, "governor of machine %d: initial valve position %.4g pu is outside [%g, %g]",
                 t->mach + 1, pm, t->Vmin, t->Vmax);
        return -1;
    }
    x[0] = pm;
    x[1] = pm;
    t->Pref = pm * t->R;
    return 0;
}
