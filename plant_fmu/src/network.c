/*
 * The network: Kron reduction at topology changes, a rank-3 (Woodbury)
 * update for the FACTS devices at every evaluation, and a Newton iteration
 * only where loads are not constant impedance.
 *
 * Why this scheme.  At every derivative evaluation the network must give
 * the terminal voltages for the machines' current sources.  Everything that
 * is constant between events (branches, shunts, constant-impedance loads,
 * the machines' and the motor's Norton admittances, a fault) is put in one
 * matrix and Kron-reduced, once per topology, onto the "kept" buses: the
 * machine terminals, the device terminals (CSC branch ends, CPS branch
 * ends, SVC bus), the motor bus and the buses with constant-current or
 * constant-power load (none in the base case): 19 of 68 buses here.  Its
 * inverse Z0 is stored.  The three devices sit between kept buses, and each
 * is a rank-1 admittance term y a b^T (series branch with complex ratio t:
 * a = (1/conj(t), -1), b = (1/t, -1) on its two ends; SVC: a = b = e_k,
 * y = jB), so with the devices
 *   V = Z0 I - P (I + C Q)^{-1} C B^T Z0 I,   P = Z0 A, Q = B^T Z0 A,
 * a 3x3 solve after one mat-vec: about 1 us per evaluation, and exact (no
 * iteration, no tolerance) when all loads are constant impedance.  The
 * eliminated buses' voltages V_E = M V_K (M stored at the reduction) are
 * only computed when outputs are read.  A bolted fault grounds its bus
 * exactly (V = 0) instead of using a large admittance.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "model.h"

int net_alloc(Net *n, int nb)
{
    memset(n, 0, sizeof *n);
    size_t nn = (size_t)nb * nb;
    n->Z0 = calloc(nn, sizeof(cplx));
    n->Zr = calloc(nn, sizeof(double));
    n->Zi = calloc(nn, sizeof(double));
    n->Zsr = calloc(nn, sizeof(double));
    n->Zsi = calloc(nn, sizeof(double));
    n->M = calloc(nn, sizeof(cplx));
    n->Yfull = calloc(nn, sizeof(cplx));
    n->work = calloc(nn, sizeof(cplx));
    n->work2 = calloc(nn, sizeof(cplx));
    n->piv = calloc((size_t)2 * nb + 2, sizeof(int));
    n->J = calloc(4 * nn, sizeof(double));
    n->rpiv = calloc((size_t)2 * nb + 2, sizeof(int));
    if (!n->Z0 || !n->Zr || !n->Zi || !n->Zsr || !n->Zsi || !n->M || !n->Yfull || !n->work || !n->work2 || !n->piv || !n->J || !n->rpiv) return -1;
    return 0;
}

void net_free(Net *n)
{
    free(n->Z0); free(n->Zr); free(n->Zi); free(n->Zsr); free(n->Zsi); free(n->M); free(n->Yfull); free(n->work); free(n->work2);
    free(n->piv); free(n->J); free(n->rpiv);
}

static int find_root(int *p, int i) { while (p[i] != i) { p[i] = p[p[i]]; i = p[i]; } return i; }

/* Returns 0 if the in-service branches join all buses into one island;
 * otherwise -1 and a message naming the buses (and machines) cut off from
 * the reference machine's bus. */
int net_islands(const Case *c, const unsigned char *in_service, char *msg)
{
    int p[MAX_BUS];
    for (int i = 0; i < c->nbus; i++) p[i] = i;
    for (int k = 0; k < c->nbr; k++) {
        if (!in_service[k]) continue;
        int a = find_root(p, c->br[k].f), b = find_root(p, c->br[k].t);
        if (a != b) p[a] = b;
    }
    int ref = find_root(p, c->mach[c->ref_mach].bus);
    int ncut = 0, len = 0;
    char buses[300] = "", gens[200] = "";
    for (int i = 0; i < c->nbus; i++) {
        if (find_root(p, i) == ref) continue;
        if (ncut < 12) len += snprintf(buses + len, sizeof buses - len > 0 ? sizeof buses - len : 0,
                                       "%s%d", ncut ? ", " : "", c->bus[i].number);
        ncut++;
    }
    if (!ncut) return 0;
    int gl = 0, ng = 0;
    for (int g = 0; g < c->nmach; g++)
        if (find_root(p, c->mach[g].bus) != ref)
            gl += snprintf(gens + gl, sizeof gens - gl > 0 ? sizeof gens - gl : 0, "%sG%d", ng++ ? ", " : "", c->mach[g].number);
    snprintf(msg, MSG_LEN, "the network would split into islands: bus(es) %s%s lose every path to the "
             "reference machine's bus %d%s%s%s", buses, ncut > 12 ? " ..." : "",
             c->bus[c->mach[c->ref_mach].bus].number, ng ? " (isolating " : "", gens, ng ? ")" : "");
    return -1;
}

static int bus_index(const Case *c, int number)
{
    for (int i = 0; i < c->nbus; i++) if (c->bus[i].number == number) return i;
    return -1;
}

/* Effective fault bus (index) or -1: the input fault wins over the scheduled one. */
static int fault_bus(const Model *m)
{
    if (m->d.fault_active) return bus_index(&m->c, m->d.fault_bus);
    if (m->d.sf_on) return bus_index(&m->c, m->d.sf_bus);
    return -1;
}

int net_prepare(Model *m)
{
    Case *c = &m->c;
    Net *n = &m->net;
    int fb = fault_bus(m);
    int nb = c->nbus;
    if (n->valid && fb == n->key_fbus && n->key_fR == m->d.fault_R && n->key_fX == m->d.fault_X &&
        memcmp(n->key_in, m->d.in_service, (size_t)c->nbr) == 0)
        return 0;
    n->valid = 0;
    if (net_islands(c, m->d.in_service, m->msg)) return -1;
    int bolted = (fb >= 0 && m->d.fault_R == 0.0 && m->d.fault_X == 0.0);

    cplx *Y = n->Yfull;
    memset(Y, 0, sizeof(cplx) * (size_t)nb * nb);
    for (int k = 0; k < c->nbr; k++) {
        if (!m->d.in_service[k]) continue;
        const Branch *br = &c->br[k];
        cplx y, t;
        branch_stamp(br, br->x, br->shift, &y, &t);
        cplx bc = I * 0.5 * br->b;
        double t2 = br->tap * br->tap;
        int f = br->f, to = br->t;
        if (k == c->csc.br || k == c->cps.br) {   /* series part is a device term */
            Y[f * nb + f] += bc / t2;
            Y[to * nb + to] += bc;
            continue;
        }
        Y[f * nb + f] += (y + bc) / t2;
        Y[f * nb + to] += -y / conj(t);
        Y[to * nb + f] += -y / t;
        Y[to * nb + to] += y + bc;
    }
    for (int i = 0; i < nb; i++) Y[i * nb + i] += c->bus[i].gsh + I * c->bus[i].bsh + c->bus[i].yz;
    for (int g = 0; g < c->nmach; g++) {
        int b = c->mach[g].bus;
        Y[b * nb + b] += 1.0 / (c->mach[g].ra + I * c->mach[g].xdpp);
    }
    if (c->motor.enabled) Y[c->motor.bus * nb + c->motor.bus] += 1.0 / c->motor.Zp;
    if (fb >= 0 && !bolted) Y[fb * nb + fb] += 1.0 / (m->d.fault_R + I * m->d.fault_X);

    /* kept buses */
    for (int i = 0; i < nb; i++) n->kpos[i] = -1;
    int nK = 0;
#define KEEP(b) do { if (n->kpos[(b)] < 0) { n->kpos[(b)] = nK; n->K[nK++] = (b); } } while (0)
    for (int g = 0; g < c->nmach; g++) KEEP(c->mach[g].bus);
    if (c->csc.br >= 0) { KEEP(c->br[c->csc.br].f); KEEP(c->br[c->csc.br].t); }
    if (c->cps.br >= 0) { KEEP(c->br[c->cps.br].f); KEEP(c->br[c->cps.br].t); }
    if (c->svc.bus >= 0) KEEP(c->svc.bus);
    if (c->motor.enabled) KEEP(c->motor.bus);
    for (int i = 0; i < nb; i++) if (c->bus[i].nonlin) KEEP(i);
#undef KEEP
    for (int k = 0; k < nK; k++) n->kgnd[k] = 0;
    if (bolted) {
        if (n->kpos[fb] >= 0) n->kgnd[n->kpos[fb]] = 1;
        else n->kpos[fb] = -2;
    }
    int nE = 0;
    for (int i = 0; i < nb; i++) if (n->kpos[i] == -1) n->E[nE++] = i;
    n->nK = nK; n->nE = nE;

    /* Y_EE factor, M = -Y_EE^{-1} Y_EK */
    cplx *A = n->work;
    for (int i = 0; i < nE; i++)
        for (int j = 0; j < nE; j++) A[i * nE + j] = Y[n->E[i] * nb + n->E[j]];
    if (nE > 0 && clu_factor(nE, A, n->piv)) {
        snprintf(m->msg, MSG_LEN, "singular network matrix (eliminated part): check the fault and the open circuits");
        return -1;
    }
    cplx col[MAX_BUS];
    for (int k = 0; k < nK; k++) {
        for (int e = 0; e < nE; e++) col[e] = Y[n->E[e] * nb + n->K[k]];
        if (nE > 0) clu_solve(nE, A, n->piv, col);
        for (int e = 0; e < nE; e++) n->M[e * nK + k] = -col[e];
    }
    /* reduced matrix */
    cplx *R = n->work2;
    for (int i = 0; i < nK; i++)
        for (int k = 0; k < nK; k++) {
            cplx s = Y[n->K[i] * nb + n->K[k]];
            for (int e = 0; e < nE; e++) s += Y[n->K[i] * nb + n->E[e]] * n->M[e * nK + k];
            R[i * nK + k] = s;
        }
    for (int g = 0; g < nK; g++)
        if (n->kgnd[g]) {
            for (int j = 0; j < nK; j++) { R[g * nK + j] = 0.0; R[j * nK + g] = 0.0; }
            R[g * nK + g] = 1.0;
        }
    if (clu_factor(nK, R, n->piv)) {
        snprintf(m->msg, MSG_LEN, "singular reduced network matrix: check the fault and the open circuits");
        return -1;
    }
    for (int k = 0; k < nK; k++) {
        for (int i = 0; i < nK; i++) col[i] = (i == k) ? 1.0 : 0.0;
        clu_solve(nK, R, n->piv, col);
        for (int i = 0; i < nK; i++) {
            n->Z0[i * nK + k] = col[i];
            n->Zr[k * nK + i] = creal(col[i]);   /* column k stored contiguously */
            n->Zi[k * nK + i] = cimag(col[i]);
        }
    }
    n->nS = 0;
    for (int k = 0; k < nK; k++) {
        int b = n->K[k], src = 0;
        for (int g = 0; g < c->nmach; g++) if (c->mach[g].bus == b) src = 1;
        if (c->motor.enabled && c->motor.bus == b) src = 1;
        if (src && !n->kgnd[k]) n->S[n->nS++] = k;
    }
    for (int i = 0; i < nK; i++)
        for (int j = 0; j < n->nS; j++) {
            n->Zsr[i * n->nS + j] = n->Zr[n->S[j] * nK + i];
            n->Zsi[i * n->nS + j] = n->Zi[n->S[j] * nK + i];
        }
    n->nL = 0;
    for (int k = 0; k < nK; k++) if (c->bus[n->K[k]].nonlin && !n->kgnd[k]) n->L[n->nL++] = k;
    memcpy(n->key_in, m->d.in_service, (size_t)c->nbr);
    n->key_fbus = fb; n->key_fR = m->d.fault_R; n->key_fX = m->d.fault_X;
    n->have_VL = 0;
    n->J_ok = 0;
    n->valid = 1;
    return 0;
}

typedef struct { int n; int pos[2]; cplx a[2], b[2]; cplx y; } Rank1;

static void series_term(const Model *m, int k, double x_series, double shift, Rank1 *r)
{
    const Net *n = &m->net;
    const Branch *br = &m->c.br[k];
    r->n = 0; r->y = 0.0;
    if (!m->d.in_service[k]) return;
    cplx y, t;
    branch_stamp(br, x_series, shift, &y, &t);
    int pf = n->kpos[br->f], pt = n->kpos[br->t];
    r->y = y;
    /* 1/conj(t) = t/|t|^2 and 1/t = conj(t)/|t|^2 */
    double t2 = creal(t) * creal(t) + cimag(t) * cimag(t);
    if (!n->kgnd[pf]) { r->pos[r->n] = pf; r->a[r->n] = t / t2; r->b[r->n] = conj(t) / t2; r->n++; }
    if (!n->kgnd[pt]) { r->pos[r->n] = pt; r->a[r->n] = -1.0; r->b[r->n] = -1.0; r->n++; }
}

int net_solve(Model *m, const cplx *Isrc, double kc, double phi, double B)
{
    Case *c = &m->c;
    Net *n = &m->net;
    int nK = n->nK;
    const cplx *Z = n->Z0;
    /* w = Z0 Isrc over the source positions only, in real arithmetic (the
     * hot loop of the model: C99 complex products carry NaN checks) */
    cplx w[MAX_BUS];
    double ir[MAX_BUS], ii[MAX_BUS];
    int nS = n->nS;
    for (int j = 0; j < nS; j++) { ir[j] = creal(Isrc[n->S[j]]); ii[j] = cimag(Isrc[n->S[j]]); }
    for (int i = 0; i < nK; i++) {
        const double *zr = n->Zsr + (size_t)i * nS, *zi = n->Zsi + (size_t)i * nS;
        double sr = 0.0, si = 0.0;
        for (int j = 0; j < nS; j++) {
            sr += zr[j] * ir[j] - zi[j] * ii[j];
            si += zr[j] * ii[j] + zi[j] * ir[j];
        }
        w[i] = sr + I * si;
    }
    /* an absent device is a term with no positions: its row of the 3 x 3
     * system below is the identity's, its unknown zero */
    Rank1 d[3];
    d[0].n = d[1].n = d[2].n = 0;
    d[0].y = d[1].y = 0.0;
    if (c->csc.br >= 0) {
        const Branch *bc = &c->br[c->csc.br];
        series_term(m, c->csc.br, bc->x * (1.0 - kc), bc->shift, &d[0]);
    }
    if (c->cps.br >= 0) {
        const Branch *bp = &c->br[c->cps.br];
        series_term(m, c->cps.br, bp->x, bp->shift + c->cps.sign * phi, &d[1]);
    }
    d[2].y = I * B;
    if (c->svc.bus >= 0) {
        int ps = n->kpos[c->svc.bus];
        if (!n->kgnd[ps]) { d[2].n = 1; d[2].pos[0] = ps; d[2].a[0] = 1.0; d[2].b[0] = 1.0; }
    }
    /* P_k = Z0 a_k: combinations of at most two columns of Z0 */
    cplx P[3][MAX_BUS];
    for (int k = 0; k < 3; k++) {
        double pr[MAX_BUS], pi[MAX_BUS];
        for (int i = 0; i < nK; i++) pr[i] = pi[i] = 0.0;
        for (int e = 0; e < d[k].n; e++) {
            const double *zr = n->Zr + (size_t)d[k].pos[e] * nK, *zi = n->Zi + (size_t)d[k].pos[e] * nK;
            double ar = creal(d[k].a[e]), ai = cimag(d[k].a[e]);
            for (int i = 0; i < nK; i++) {
                pr[i] += zr[i] * ar - zi[i] * ai;
                pi[i] += zr[i] * ai + zi[i] * ar;
            }
        }
        for (int i = 0; i < nK; i++) P[k][i] = pr[i] + I * pi[i];
    }
    /* (I + C Q) x = C s */
    cplx S[9], rhs[3];
    for (int k = 0; k < 3; k++) {
        cplx sk = 0.0;
        for (int e = 0; e < d[k].n; e++) sk += d[k].b[e] * w[d[k].pos[e]];
        rhs[k] = d[k].y * sk;
        for (int l = 0; l < 3; l++) {
            cplx q = 0.0;
            for (int e = 0; e < d[k].n; e++) q += d[k].b[e] * P[l][d[k].pos[e]];
            S[k * 3 + l] = (k == l ? 1.0 : 0.0) + d[k].y * q;
        }
    }
    int piv3[3];
    cplx S0[9];
    memcpy(S0, S, sizeof S);
    if (clu_factor(3, S, piv3)) {
        snprintf(m->msg, MSG_LEN, "singular network with the FACTS devices (kc = %g, phi = %g rad, B = %g pu)", kc, phi, B);
        return -1;
    }
    clu_solve(3, S, piv3, rhs);
    {
        double x0r = creal(rhs[0]), x0i = cimag(rhs[0]), x1r = creal(rhs[1]), x1i = cimag(rhs[1]);
        double x2r = creal(rhs[2]), x2i = cimag(rhs[2]);
        for (int i = 0; i < nK; i++) {
            double vr = creal(w[i]), vi = cimag(w[i]);
            double ar = creal(P[0][i]), ai = cimag(P[0][i]), br = creal(P[1][i]), bi = cimag(P[1][i]);
            double cr = creal(P[2][i]), ci = cimag(P[2][i]);
            vr -= ar * x0r - ai * x0i + br * x1r - bi * x1i + cr * x2r - ci * x2i;
            vi -= ar * x0i + ai * x0r + br * x1i + bi * x1r + cr * x2i + ci * x2r;
            m->Vk[i] = vr + I * vi;
        }
    }
    for (int i = 0; i < nK; i++) if (n->kgnd[i]) m->Vk[i] = 0.0;
    if (n->nL == 0) return 0;

    /* Loads that are not constant impedance: Newton on their bus voltages,
     * V = Vsrc - Zfull[:, L] I_L(V_L), Zfull = Z0 - P G R, G = (I + CQ)^{-1} C. */
    int nL = n->nL;
    cplx G[9];
    for (int l = 0; l < 3; l++) {
        cplx e[3] = {0, 0, 0};
        e[l] = d[l].y;
        clu_solve(3, S, piv3, e);
        for (int k = 0; k < 3; k++) G[k * 3 + l] = e[k];
    }
    cplx *ZL = n->work;   /* nK x nL, free after the reduction */
    for (int j = 0; j < nL; j++) {
        int q = n->L[j];
        cplx Rq[3], T[3];
        for (int l = 0; l < 3; l++) {
            cplx s = 0.0;
            for (int e = 0; e < d[l].n; e++) s += d[l].b[e] * Z[(size_t)d[l].pos[e] * nK + q];
            Rq[l] = s;
        }
        for (int k = 0; k < 3; k++) T[k] = G[k * 3] * Rq[0] + G[k * 3 + 1] * Rq[1] + G[k * 3 + 2] * Rq[2];
        for (int i = 0; i < nK; i++)
            ZL[i * nL + j] = Z[(size_t)i * nK + q] - P[0][i] * T[0] - P[1][i] * T[1] - P[2][i] * T[2];
    }
    cplx Vsrc[MAX_BUS], VL[MAX_BUS], IL[MAX_BUS];
    memcpy(Vsrc, m->Vk, sizeof(cplx) * nK);
    for (int j = 0; j < nL; j++) VL[j] = n->have_VL ? n->VL[j] : Vsrc[n->L[j]];
    /* Chord iteration: the factored Jacobian of an earlier evaluation is
     * reused while it contracts fast (ratio < 0.2 per iteration) and rebuilt
     * otherwise; the loop stops on the update size, so the solution is the
     * same to NET_TOL whichever Jacobian was used. */
    double Dj[MAX_BUS][4];
    int N2 = 2 * nL, it, refresh = !n->J_ok;
    double *Jm = n->J, dv[2 * MAX_BUS], prev = INFINITY;
    for (it = 0; it < NET_MAX_IT; it++) {
        for (int j = 0; j < nL; j++) IL[j] = load_current(&c->bus[n->K[n->L[j]]], VL[j], refresh ? Dj[j] : NULL);
        for (int i = 0; i < nL; i++) {
            cplx F = VL[i] - Vsrc[n->L[i]];
            for (int j = 0; j < nL; j++) F += ZL[n->L[i] * nL + j] * IL[j];
            dv[2 * i] = -creal(F); dv[2 * i + 1] = -cimag(F);
        }
        if (refresh) {
            for (int i = 0; i < nL; i++)
                for (int j = 0; j < nL; j++) {
                    cplx z = ZL[n->L[i] * nL + j];
                    double zr = creal(z), zi = cimag(z), *D = Dj[j];
                    double *r0 = Jm + (size_t)(2 * i) * N2 + 2 * j, *r1 = r0 + N2;
                    r0[0] = zr * D[0] - zi * D[2] + (i == j);
                    r0[1] = zr * D[1] - zi * D[3];
                    r1[0] = zi * D[0] + zr * D[2];
                    r1[1] = zi * D[1] + zr * D[3] + (i == j);
                }
            if (rlu_factor(N2, Jm, n->rpiv)) {
                n->J_ok = 0;
                snprintf(m->msg, MSG_LEN, "load-flow iteration of the network: singular Jacobian (voltage collapse?)");
                return -1;
            }
            n->J_ok = 1;
            refresh = 0;
        }
        rlu_solve(N2, Jm, n->rpiv, dv);
        double big = 0.0;
        for (int j = 0; j < nL; j++) {
            VL[j] += dv[2 * j] + I * dv[2 * j + 1];
            double a = fabs(dv[2 * j]) + fabs(dv[2 * j + 1]);
            if (!(a <= big)) big = a;   /* also catches NaN */
        }
        if (!(big == big) || big > 1e6) break;
        if (big < NET_TOL) break;
        if (big > 0.2 * prev) refresh = 1;
        prev = big;
    }
    if (it >= NET_MAX_IT || !isfinite(creal(VL[0]))) {
        snprintf(m->msg, MSG_LEN, "network iteration (non-impedance loads) did not converge to %g pu in %d iterations",
                 NET_TOL, NET_MAX_IT);
        return -1;
    }
    for (int j = 0; j < nL; j++) IL[j] = load_current(&c->bus[n->K[n->L[j]]], VL[j], NULL);
    for (int i = 0; i < nK; i++) {
        cplx s = Vsrc[i];
        for (int j = 0; j < nL; j++) s -= ZL[i * nL + j] * IL[j];
        m->Vk[i] = n->kgnd[i] ? 0.0 : s;
    }
    for (int j = 0; j < nL; j++) n->VL[j] = VL[j];
    n->have_VL = 1;
    return 0;
}

/* Voltage of bus i from the kept-node voltages of the last evaluation:
 * V_E = M V_K for an eliminated bus, computed only when asked for. */
cplx net_bus_voltage(Model *m, int i)
{
    Net *n = &m->net;
    int p = n->kpos[i];
    if (p >= 0) return m->Vk[p];
    if (p == -2) return 0.0;
    int e = 0;
    while (n->E[e] != i) e++;
    double vr = 0.0, vi = 0.0;
    const cplx *Mr = n->M + (size_t)e * n->nK;
    for (int k = 0; k < n->nK; k++) {
        double ar = creal(Mr[k]), ai = cimag(Mr[k]), br = creal(m->Vk[k]), bi = cimag(m->Vk[k]);
        vr += ar * br - ai * bi;
        vi += ar * bi + ai * br;
    }
    return vr + I * vi;
}

/* Complex power into branch k at its from end, with the devices' present kc and phi. */
void net_branch_flow(Model *m, int k, double *P, double *Q)
{
    Case *c = &m->c;
    const Branch *br = &c->br[k];
    if (!m->d.in_service[k]) { *P = *Q = 0.0; return; }
    double xs = br->x, sh = br->shift;
    if (k == c->csc.br) xs = br->x * (1.0 - m->kc);
    if (k == c->cps.br) sh = br->shift + c->cps.sign * m->phi;
    cplx y, t;
    branch_stamp(br, xs, sh, &y, &t);
    cplx Vf = model_bus_voltage(m, br->f), Vt = model_bus_voltage(m, br->t);
    double t2 = creal(t) * creal(t) + cimag(t) * cimag(t);
    cplx If = (y + I * 0.5 * br->b) / (br->tap * br->tap) * Vf - y * t / t2 * Vt;
    cplx S = Vf * conj(If);
    *P = creal(S); *Q = cimag(S);
}
