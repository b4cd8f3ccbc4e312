/*
 * Small dense LU factorizations with partial pivoting (row major), complex
 * and real.  Used on the network matrices at topology changes and on the
 * load-iteration Jacobian.  A pivot below PIVOT_TOL times the largest entry
 * of the matrix is reported as singular (return -1) rather than divided by.
 */
#include <math.h>
#include "model.h"

#define PIVOT_TOL 1e-13

/* |re| + |im|: a norm as good as the modulus for pivoting, without hypot */
static double cabs1(cplx z) { return fabs(creal(z)) + fabs(cimag(z)); }

int clu_factor(int n, cplx *A, int *piv)
{
    double amax = 0.0;
    for (int i = 0; i < n * n; i++) {
        double a = cabs1(A[i]);
        if (!(a == a)) return -1;          /* NaN */
        if (a > amax) amax = a;
    }
    if (amax == 0.0) return -1;
    for (int k = 0; k < n; k++) {
        int p = k; double best = cabs1(A[k * n + k]);
        for (int i = k + 1; i < n; i++) {
            double a = cabs1(A[i * n + k]);
            if (a > best) { best = a; p = i; }
        }
        if (best < PIVOT_TOL * amax) return -1;
        piv[k] = p;
        if (p != k)
            for (int j = 0; j < n; j++) { cplx t = A[k * n + j]; A[k * n + j] = A[p * n + j]; A[p * n + j] = t; }
        cplx inv = 1.0 / A[k * n + k];
        for (int i = k + 1; i < n; i++) {
            cplx l = A[i * n + k] * inv;
            A[i * n + k] = l;
            if (l != 0.0)
                for (int j = k + 1; j < n; j++) A[i * n + j] -= l * A[k * n + j];
        }
    }
    return 0;
}

void clu_solve(int n, const cplx *LU, const int *piv, cplx *b)
{
    for (int k = 0; k < n; k++) {
        if (piv[k] != k) { cplx t = b[k]; b[k] = b[piv[k]]; b[piv[k]] = t; }
        for (int i = k + 1; i < n; i++) b[i] -= LU[i * n + k] * b[k];
    }
    for (int i = n - 1; i >= 0; i--) {
        cplx s = b[i];
        for (int j = i + 1; j < n; j++) s -= LU[i * n + j] * b[j];
        b[i] = s / LU[i * n + i];
    }
}

int rlu_factor(int n, double *A, int *piv)
{
    double amax = 0.0;
    for (int i = 0; i < n * n; i++) {
        double a = fabs(A[i]);
        if (!(a == a)) return -1;
        if (a > amax) amax = a;
    }
    if (amax == 0.0) return -1;
    for (int k = 0; k < n; k++) {
        int p = k; double best = fabs(A[k * n + k]);
        for (int i = k + 1; i < n; i++) {
            double a = fabs(A[i * n + k]);
            if (a > best) { best = a; p = i; }
        }
        if (best < PIVOT_TOL * amax) return -1;
        piv[k] = p;
        if (p != k)
            for (int j = 0; j < n; j++) { double t = A[k * n + j]; A[k * n + j] = A[p * n + j]; A[p * n + j] = t; }
        double inv = 1.0 / A[k * n + k];
        for (int i = k + 1; i < n; i++) {
            double l = A[i * n + k] * inv;
            A[i * n + k] = l;
            if (l != 0.0)
                for (int j = k + 1; j < n; j++) A[i * n + j] -= l * A[k * n + j];
        }
    }
    return 0;
}

void rlu_solve(int n, const double *LU, const int *piv, double *b)
{
    for (int k = 0; k < n; k++) {
        if (piv[k] != k) { double t = b[k]; b[k] = b[piv[k]]; b[piv[k]] = t; }
        for (int i = k + 1; i < n; i++) b[i] -= LU[i * n + k] * b[k];
    }
    for (int i = n - 1; i >= 0; i--) {
        double s = b[i];
        for (int j = i + 1; j < n; j++) s -= LU[i * n + j] * b[j];
        b[i] = s / LU[i * n + i];
    }
}
