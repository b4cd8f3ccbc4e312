/*
 * Small dense LU factorizations with partial pivoting (row major), complex
 * and real, from one template.  Used on the network matrices at topology
 * changes and on the load-iteration Jacobian.  A pivot below PIVOT_TOL times
 * the largest entry of the matrix is reported as singular (return -1)
 * rather than divided by; so is a NaN entry.
 */
#include <math.h>
#include "model.h"

#define PIVOT_TOL 1e-13

/* |re| + |im|: a norm as good as the modulus for pivoting, without hypot */
static double cabs1(cplx z) { return fabs(creal(z)) + fabs(cimag(z)); }

#define LU_FACTOR(NAME, T, ABS)                                                        \
    int NAME(int n, T *A, int *piv)                                                    \
    {                                                                                  \
        double amax = 0.0;                                                             \
        for (int i = 0; i < n * n; i++) {                                              \
            double a = ABS(A[i]);                                                      \
            if (!(a == a)) return -1;                                                  \
            if (a > amax) amax = a;                                                    \
        }                                                                              \
        if (amax == 0.0) return -1;                                                    \
        for (int k = 0; k < n; k++) {                                                  \
            int p = k;                                                                 \
            double best = ABS(A[k * n + k]);                                           \
            for (int i = k + 1; i < n; i++)                                            \
                if (ABS(A[i * n + k]) > best) { best = ABS(A[i * n + k]); p = i; }     \
            if (best < PIVOT_TOL * amax) return -1;                                    \
            piv[k] = p;                                                                \
            if (p != k)                                                                \
                for (int j = 0; j < n; j++) {                                          \
                    T t = A[k * n + j]; A[k * n + j] = A[p * n + j]; A[p * n + j] = t; \
                }                                                                      \
            T inv = 1.0 / A[k * n + k];                                                \
            for (int i = k + 1; i < n; i++) {                                          \
                T l = A[i * n + k] * inv;                                              \
                A[i * n + k] = l;                                                      \
                if (l != 0.0)                                                          \
                    for (int j = k + 1; j < n; j++) A[i * n + j] -= l * A[k * n + j];  \
            }                                                                          \
        }                                                                              \
        return 0;                                                                      \
    }

#define LU_SOLVE(NAME, T)                                                              \
    void NAME(int n, const T *LU, const int *piv, T *b)                                \
    {                                                                                  \
        for (int k = 0; k < n; k++) {                                                  \
            if (piv[k] != k) { T t = b[k]; b[k] = b[piv[k]]; b[piv[k]] = t; }          \
            for (int i = k + 1; i < n; i++) b[i] -= LU[i * n + k] * b[k];              \
        }                                                                              \
        for (int i = n - 1; i >= 0; i--) {                                             \
            T s = b[i];                                                                \
            for (int j = i + 1; j < n; j++) s -= LU[i * n + j] * b[j];                 \
            b[i] = s / LU[i * n + i];                                                  \
        }                                                                              \
    }

LU_FACTOR(clu_factor, cplx, cabs1)
LU_SOLVE(clu_solve, cplx)
LU_FACTOR(rlu_factor, double, fabs)
LU_SOLVE(rlu_solve, double)
