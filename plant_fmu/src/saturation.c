/*
 * Quadratic saturation, the PSS/E convention of GENROU's air-gap saturation
 * and of the IEEEX1 exciter's (as ANDES implements both, andes/models/
 * exciter/saturation.py ExcQuadSat: the convention is what this project
 * follows so that ANDES serves as its oracle):
 *
 *   S(v) = B (v - A)^2 / v   for v > A,   0 otherwise,
 *
 * through the two points S(E1) = SE1 and S(E2) = SE2:
 *   a = sqrt(SE1 E1 / (SE2 E2)),  A = E2 - (E1 - E2)/(a - 1),
 *   B = SE2 E2 (a - 1)^2 / (E1 - E2)^2.
 * SE2 = 0 means no saturation (ANDES adds 2 to E2 and SE2 and then gets
 * a = 0 when SE1 = 0; with SE1 > 0 and SE2 = 0 it fits a curve through
 * (E2 + 2, 2): kept, so that the data mean the same here); SE1 = 0 gives
 * B = 0 likewise.  The exponential form of the 68-bus DC1 exciters is
 * exciter.c's.
 */
#include <math.h>
#include "model.h"

/* A and B of the curve through (E1, SE1), (E2, SE2); -1 when the two points
 * do not define one (a = 1: SE1 E1 = SE2 E2, or E1 = E2). */
int quadsat_coeffs(double E1, double SE1, double E2, double SE2, double *A, double *B)
{
    *A = 0.0;
    *B = 0.0;
    if (SE2 == 0.0) { E2 += 2.0; SE2 += 2.0; }
    if (SE1 == 0.0) return 0;
    if (E1 == E2 || SE1 * E1 / (SE2 * E2) < 0.0) return -1;
    double a = sqrt(SE1 * E1 / (SE2 * E2));
    if (fabs(a - 1.0) < 1e-12) return -1;
    *A = E2 - (E1 - E2) / (a - 1.0);
    *B = SE2 * E2 * (a - 1.0) * (a - 1.0) / ((E1 - E2) * (E1 - E2));
    return 0;
}

double quadsat(double A, double B, double v)
{
    if (B == 0.0 || !(v > A) || v <= 0.0) return 0.0;
    return B * (v - A) * (v - A) / v;
}
