/*
 * Reader of the operating point that the builder writes into the FMU's
 * resources (resources/operating_point.txt): one record a line, numbers
 * printed with 17 significant digits so that they read back exactly.  The
 * format is documented in plant_fmu/opfile.py, which writes it.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include "model.h"

/* Version 2: the states are listed by name ("state i name"; version 1 gave
 * only their number).  Version 3: machine models (and each machine's P, Q),
 * IEEEX1's T_B, T_C, governors, optional FACTS devices. */
#define OP_FORMAT_VERSION 3

#define NEED(cond, ...) do { if (!(cond)) { snprintf(msg, MSG_LEN, __VA_ARGS__); fclose(fp); return -1; } } while (0)

int op_read(Case *c, const char *path, char *msg)
{
    FILE *fp = fopen(path, "r");
    if (!fp) { snprintf(msg, MSG_LEN, "cannot open the operating point %s", path); return -1; }
    memset(c, 0, sizeof *c);
    c->csc.br = c->cps.br = c->svc.bus = -1;
    char line[1024], key[32];
    int lineno = 0, ended = 0, counts = 0, version = 0;
    while (fgets(line, sizeof line, fp)) {
        lineno++;
        if (line[0] == '#' || line[0] == '\n') continue;
        if (sscanf(line, "%31s", key) != 1) continue;
        int n = 0, i = 0;
        if (!strcmp(key, "interarea-operating-point")) {
            NEED(sscanf(line, "%*s %d", &version) == 1 && version == OP_FORMAT_VERSION,
                 "%s:%d: unsupported format version (this binary reads version %d)", path, lineno, OP_FORMAT_VERSION);
        } else if (!strcmp(key, "base_mva")) {
            NEED(sscanf(line, "%*s %lf", &c->base_mva) == 1, "%s:%d: bad base_mva", path, lineno);
        } else if (!strcmp(key, "frequency_hz")) {
            NEED(sscanf(line, "%*s %lf", &c->fb) == 1 && c->fb > 0, "%s:%d: bad frequency", path, lineno);
            c->wb = 2.0 * M_PI * c->fb;
        } else if (!strcmp(key, "guid")) {
            NEED(sscanf(line, "%*s %63s", c->guid) == 1, "%s:%d: bad guid", path, lineno);
        } else if (!strcmp(key, "step_size")) {
            NEED(sscanf(line, "%*s %lf", &c->h_default) == 1 && c->h_default > 0, "%s:%d: bad step_size", path, lineno);
        } else if (!strcmp(key, "state")) {
            /* the modelDescription's states in order, checked against the layout by model_setup */
            NEED(c->nx_named < MAX_X, "%s:%d: more than this build's %d states", path, lineno, MAX_X);
            NEED(sscanf(line, "%*s %d %47s", &i, c->x_name[c->nx_named]) == 2 && i == c->nx_named,
                 "%s:%d: bad state record (expected state %d <name>)", path, lineno, c->nx_named);
            c->nx_named++;
        } else if (!strcmp(key, "counts")) {
            NEED(sscanf(line, "%*s %d %d %d %d %d %d", &c->nbus, &c->nbr, &c->nmach, &c->nexc, &c->npss,
                        &c->ngov) == 6, "%s:%d: bad counts", path, lineno);
            NEED(c->nbus > 0 && c->nbus <= MAX_BUS && c->nbr > 0 && c->nbr <= MAX_BR && c->nmach > 0 &&
                 c->nmach <= MAX_MACH && c->nexc >= 0 && c->nexc <= MAX_MACH && c->npss >= 0 && c->npss <= MAX_MACH &&
                 c->ngov >= 0 && c->ngov <= MAX_MACH,
                 "%s:%d: sizes beyond this build's limits (%d buses, %d branches, %d machines; the builder "
                 "sizes a build from the case: was this binary built for another?)", path, lineno,
                 MAX_BUS, MAX_BR, MAX_MACH);
            counts = 1;
        } else if (!strcmp(key, "ref_machine")) {
            NEED(sscanf(line, "%*s %d", &c->ref_mach) == 1, "%s:%d: bad ref_machine", path, lineno);
        } else if (!strcmp(key, "bus")) {
            NEED(counts && sscanf(line, "%*s %d", &i) == 1 && i >= 0 && i < c->nbus, "%s:%d: bad bus index", path, lineno);
            Bus *b = &c->bus[i];
            double vr, vi;
            n = sscanf(line, "%*s %*d %d %d %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf", &b->number, &b->area,
                       &vr, &vi, &b->gsh, &b->bsh, &b->pl, &b->ql, &b->mixp[0], &b->mixp[1], &b->mixp[2],
                       &b->mixq[0], &b->mixq[1], &b->mixq[2]);
            NEED(n == 14, "%s:%d: bus record needs 15 fields", path, lineno);
            b->v0 = vr + I * vi;
        } else if (!strcmp(key, "branch")) {
            NEED(counts && sscanf(line, "%*s %d", &i) == 1 && i >= 0 && i < c->nbr, "%s:%d: bad branch index", path, lineno);
            Branch *br = &c->br[i];
            n = sscanf(line, "%*s %*d %d %d %d %lf %lf %lf %lf %lf %d %47s", &br->f, &br->t, &br->circuit, &br->r,
                       &br->x, &br->b, &br->tap, &br->shift, &br->in_service0, br->name);
            NEED(n == 10 && br->f >= 0 && br->f < c->nbus && br->t >= 0 && br->t < c->nbus && br->tap > 0,
                 "%s:%d: bad branch record", path, lineno);
        } else if (!strcmp(key, "machine")) {
            NEED(counts && sscanf(line, "%*s %d", &i) == 1 && i >= 0 && i < c->nmach, "%s:%d: bad machine index", path, lineno);
            Machine *g = &c->mach[i];
            char kind[16];
            n = sscanf(line, "%*s %*d %d %d %15s %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf",
                       &g->number, &g->bus, kind, &g->xl, &g->ra, &g->xd, &g->xdp, &g->xdpp, &g->Td0p, &g->Td0pp,
                       &g->xq, &g->xqp, &g->xqpp, &g->Tq0p, &g->Tq0pp, &g->H, &g->D, &g->S10, &g->S12, &g->Pg, &g->Qg);
            NEED(n == 21 && g->bus >= 0 && g->bus < c->nbus, "%s:%d: bad machine record", path, lineno);
            g->kind = !strcmp(kind, "subtransient") ? MACH_SUB : !strcmp(kind, "genrou") ? MACH_GENROU
                      : !strcmp(kind, "gencls") ? MACH_GENCLS : -1;
            NEED(g->kind >= 0, "%s:%d: machine model %s is not subtransient, genrou or gencls", path, lineno, kind);
            NEED(g->H > 0 && (g->kind == MACH_GENCLS || (g->Td0p > 0 && g->Td0pp > 0 && g->Tq0p > 0 && g->Tq0pp > 0)),
                 "%s:%d: machine G%d needs positive H and time constants", path, lineno, g->number);
            g->exc = g->pss = g->gov = -1;
        } else if (!strcmp(key, "exciter")) {
            NEED(counts && sscanf(line, "%*s %d", &i) == 1 && i >= 0 && i < c->nexc, "%s:%d: bad exciter index", path, lineno);
            Exciter *e = &c->exc[i];
            char type[16];
            n = sscanf(line, "%*s %*d %d %15s %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf", &e->mach,
                       type, &e->TR, &e->KA, &e->TA, &e->VRmax, &e->VRmin, &e->KE, &e->TE, &e->E1, &e->SE1, &e->E2,
                       &e->SE2, &e->KF, &e->TF, &e->TB, &e->TC);
            NEED(n == 17 && e->mach >= 0 && e->mach < c->nmach, "%s:%d: bad exciter record", path, lineno);
            e->type = !strcmp(type, "dc1") ? EXC_DC1 : !strcmp(type, "static") ? EXC_STATIC
                      : !strcmp(type, "ieeex1") ? EXC_IEEEX1 : 0;
            NEED(e->type, "%s:%d: exciter type %s is not dc1, static or ieeex1", path, lineno, type);
            NEED(e->VRmin <= e->VRmax, "%s:%d: exciter limits in the wrong order", path, lineno);
        } else if (!strcmp(key, "pss")) {
            NEED(counts && sscanf(line, "%*s %d", &i) == 1 && i >= 0 && i < c->npss, "%s:%d: bad pss index", path, lineno);
            Pss *p = &c->pss[i];
            n = sscanf(line, "%*s %*d %d %lf %lf %lf %lf %lf %lf %lf %lf", &p->mach, &p->K, &p->Tw, &p->Tn1, &p->Td1,
                       &p->Tn2, &p->Td2, &p->vmax, &p->vmin);
            NEED(n == 9 && p->mach >= 0 && p->mach < c->nmach && p->Tw > 0 && p->Td1 > 0 && p->Td2 > 0 &&
                 p->vmin <= p->vmax, "%s:%d: bad pss record", path, lineno);
        } else if (!strcmp(key, "governor")) {
            NEED(counts && sscanf(line, "%*s %d", &i) == 1 && i >= 0 && i < c->ngov, "%s:%d: bad governor index", path, lineno);
            Gov *t = &c->gov[i];
            char type[16];
            n = sscanf(line, "%*s %*d %d %15s %lf %lf %lf %lf %lf %lf %lf", &t->mach, type, &t->R, &t->T1, &t->Vmax,
                       &t->Vmin, &t->T2, &t->T3, &t->Dt);
            NEED(n == 9 && t->mach >= 0 && t->mach < c->nmach, "%s:%d: bad governor record", path, lineno);
            NEED(!strcmp(type, "tgov1"), "%s:%d: governor type %s is not tgov1", path, lineno, type);
            NEED(t->Vmin <= t->Vmax, "%s:%d: governor limits in the wrong order", path, lineno);
        } else if (!strcmp(key, "csc")) {
            Csc *d = &c->csc;
            n = sscanf(line, "%*s %d %lf %lf %lf %lf", &d->br, &d->kc0, &d->T, &d->kmin, &d->kmax);
            NEED(n == 5 && d->br >= 0 && d->br < c->nbr && d->T > 0 && d->kmin <= d->kmax && d->kmax < 1.0,
                 "%s:%d: bad csc record", path, lineno);
        } else if (!strcmp(key, "svc")) {
            Svc *d = &c->svc;
            n = sscanf(line, "%*s %d %lf %lf %lf %lf %lf %lf %lf %lf", &d->bus, &d->B0, &d->Tm, &d->Kr, &d->Tv1,
                       &d->Tv2, &d->Tsvc, &d->Bmin, &d->Bmax);
            NEED(n == 9 && d->bus >= 0 && d->bus < c->nbus && d->Tm > 0 && d->Kr > 0 && d->Tv2 > 0 && d->Tsvc > 0 &&
                 d->Bmin <= d->Bmax, "%s:%d: bad svc record", path, lineno);
        } else if (!strcmp(key, "cps")) {
            Cps *d = &c->cps;
            n = sscanf(line, "%*s %d %lf %lf %lf %lf %lf", &d->br, &d->phi0, &d->T, &d->pmin, &d->pmax, &d->sign);
            NEED(n == 6 && d->br >= 0 && d->br < c->nbr && d->T > 0 && d->pmin <= d->pmax,
                 "%s:%d: bad cps record", path, lineno);
        } else if (!strcmp(key, "motor")) {
            Motor *mo = &c->motor;
            n = sscanf(line, "%*s %d %d %lf %lf %lf %lf %lf %lf %lf %lf", &mo->enabled, &mo->bus, &mo->pfrac,
                       &mo->loading, &mo->rs, &mo->xs, &mo->xm, &mo->rr, &mo->xr, &mo->H);
            NEED(n == 10 && mo->bus >= 0 && mo->bus < c->nbus, "%s:%d: bad motor record", path, lineno);
        } else if (!strcmp(key, "end")) {
            ended = 1;
            break;
        } else {
            NEED(0, "%s:%d: unknown record '%s'", path, lineno, key);
        }
    }
    fclose(fp);
    if (!ended || !counts || version != OP_FORMAT_VERSION || c->wb <= 0) {
        snprintf(msg, MSG_LEN, "operating point %s is incomplete", path);
        return -1;
    }
    return 0;
}
