/*
 * interarea plant model: data structures and the interface between the FMI
 * glue (fmi2_glue.c) and the model: its variables by value reference
 * (variables.c), its state layout (states.c), the equations (machine.c,
 * exciter.c, load.c, facts.c, network.c, model.c).
 *
 * Units: per unit on the system base (100 MVA) and 60 Hz; machine and motor
 * data are converted to the system base when the operating point is read.
 * Angles in rad, time in s.  Complex phasors in the network frame, which
 * rotates at synchronous speed.
 */
#ifndef INTERAREA_MODEL_H
#define INTERAREA_MODEL_H

#include <complex.h>

typedef double complex cplx;

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* Capacity of one build.  The defaults hold the 68-bus case and the NPCC
 * 140-bus one; the builder (plant_fmu/builder.py, capacity_defines) passes
 * larger values with -D when a case needs them, so a bigger grid gets a
 * binary sized for it instead of a refusal.  The value references of
 * vrefs.h bound them from above (states < 2000, buses < 1000). */
#ifndef MAX_BUS
#define MAX_BUS 256
#endif
#ifndef MAX_BR
#define MAX_BR 512
#endif
#ifndef MAX_MACH
#define MAX_MACH 64
#endif
#ifndef MAX_X
#define MAX_X 1024
#endif
/* switching functions: two per limited state (CSC, CPS, SVC, exciters,
 * governors) and two per PSS and static exciter */
#define MAX_SW (6 * MAX_MACH + 16)
/* states with non-windup limits: the devices, one per exciter and governor */
#define MAX_LIM (2 * MAX_MACH + 8)
#define MSG_LEN 600
#define NAME_LEN 48

/* Network iteration (only when constant-current / constant-power loads are
 * present): Newton stops when the largest voltage update is below this (pu). */
#define NET_TOL 1e-12
#define NET_MAX_IT 30
/* Below this voltage (pu) constant-current and constant-power loads become
 * constant impedance (continuously: same current at the switch voltage). */
#define LOAD_VLOW 0.7
/* Inputs are clipped to this magnitude before use: far beyond any device
 * limit, it only keeps intermediate products finite. */
#define INPUT_CLIP 1e9

/* Largest internal RK4 step solver.step_size (s).  The one definition:
 * plant_fmu/layout.py reads it from here for modelDescription.xml (the
 * parameter's max) and for the builder's check.
 * Where it comes from: classical RK4 is stable for a mode lambda when
 * |R(h lambda)| <= 1, R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24.  The plant's
 * fastest eigenvalues (Jacobian of the FMU by central differences) are the
 * SVC's, -99.75 +- 20.9j 1/s (its 10 ms measurement and thyristor lags),
 * and G9's static-exciter transducer, -93.4 1/s: RK4's bound is 27.65 ms
 * at the 700 MW base case, the same to 0.1 % for constant current, power
 * or impedance loads, the induction motor and the 1-2 outage, 27.57 ms at
 * the worst of all non-islanding single-branch openings (35-34), 27.65 to
 * 27.85 ms with a fault on at any bus (bolted, or through 0.02 or 0.1 pu)
 * and 27.65 to 27.66 ms along the paper's fault trajectory (Jacobians of
 * the states during the fault, after it, 10 s after).  The maximum
 * keeps at least a factor 2: half the smallest (13.8 ms), rounded down to
 * 10 ms (a factor 2.76), for what the frozen Jacobians cannot see (large
 * transients, limits).  At 10 ms RK4 damps the fastest mode by 0.372 per
 * step against the exact 0.369, and the fault scenario is within 2e-4 deg
 * and 2.5e-5 pu of a 1.25 ms run; at 20 ms (0.28 against 0.14) its SVC
 * susceptance is already 0.17 pu off.  Above the bound RK4 amplifies the
 * fast modes: without the divergence guard every step returned OK, at
 * 30 ms with a tie flow of 10.2 pu against 6.6, at 0.5 s beyond 1e9 pu.
 * The bound holds for this case's data (T_svc = T_m = T_R = 10 ms):
 * faster devices need a new analysis. */
#define STEP_SIZE_MAX 0.01
/* Largest number of internal steps in one communication step: a longer
 * step (H > COMM_MAX_SUBSTEPS * solver.step_size, 50 s at the default
 * 5 ms) is refused instead of blocking the caller for minutes.  Measured
 * CPU per call at the limit: 0.15 s in the base case, 1.2 s with every load
 * constant power, 4 s with that and a fault on (the load iteration). */
#define COMM_MAX_SUBSTEPS 10000

/* Divergence guard, checked after every internal step (the second line of
 * defence behind STEP_SIZE_MAX).  A rotor speed deviation beyond
 * GUARD_OMEGA_DEV (standstill or twice synchronous speed) is meaningless
 * physically (overspeed protection trips near 1.1 pu, rotors are built for
 * about 1.2 pu) and numerically (the slipping rotor turns 377 h rad per
 * internal step, 3.8 rad at 10 ms: the fixed step no longer resolves it);
 * a bolted fault at bus 1 never cleared takes 6 s to drive G11 there.  The
 * other states are voltages, fluxes, susceptances and controller signals of
 * order one: in that never-cleared fault they stay below 11 pu until a
 * speed reaches its bound, and with the speeds bounded the PSS states
 * cannot pass 600 (lags of signals bounded by K |omega - 1| = 100, the
 * washout output by 200, the first lead-lag's output, gain 2, by 600), so
 * GUARD_STATE_MAX only trips on divergence.  Only finite: the absolute
 * angles (they grow with the common frequency drift) and the SVC's x_reg
 * (a lag of K_r times its input, which the importer may set up to
 * INPUT_CLIP). */
#define GUARD_OMEGA_DEV 1.0
#define GUARD_STATE_MAX 1e3

typedef struct {
    int number, area;
    cplx v0;                 /* solved voltage */
    double gsh, bsh;         /* bus shunt */
    double pl, ql;           /* load (pu) */
    double mixp[3], mixq[3]; /* Z, I, P fractions */
    /* derived at setup: */
    cplx yz;                 /* constant-impedance part, admittance */
    cplx ci;                 /* constant current: I = ci * V/|V| (|V| >= VLOW) */
    cplx cp;                 /* constant power:   I = cp * V/|V|^2 */
    int nonlin;              /* has a constant-current or constant-power part */
} Bus;

typedef struct {
    int f, t, circuit;       /* bus indices */
    double r, x, b, tap, shift;  /* shift in rad */
    int in_service0;
    char name[NAME_LEN];     /* FMU name, e.g. line_1_2_1 */
} Branch;

/* Machine models (machine.c): PST's subtransient model (the 68-bus case),
 * PSS/E GENROU (the same equations with quadratic saturation), GENCLS. */
enum { MACH_SUB = 0, MACH_GENROU = 1, MACH_GENCLS = 2 };

typedef struct {
    int number, bus, kind;
    double xl, ra, xd, xdp, xdpp, Td0p, Td0pp, xq, xqp, xqpp, Tq0p, Tq0pp, H, D;
    double S10, S12;         /* GENROU saturation at 1.0 and 1.2 pu air-gap flux */
    double Pg, Qg;           /* its own share of its bus's generation (pu): used when machines share a bus */
    int exc, pss, gov;       /* index into exciters / pss / governors, or -1 */
    cplx ypp;                /* 1/(ra + j x'') (GENCLS: 1/(ra + j x'd)) */
    int ix, nx;              /* first state, number of states (6, GENCLS 2) */
    double Pm, Efd0;         /* set at initialization (GENCLS: Efd0 is its constant E') */
    double satA, satB, gqd;  /* GENROU saturation S(psi) = B (psi - A)^2 / psi; gqd = (xq-xl)/(xd-xl) */
} Machine;

enum { EXC_DC1 = 1, EXC_STATIC = 2, EXC_IEEEX1 = 3 };

typedef struct {
    int mach, type;
    double TR, KA, TA, VRmax, VRmin, KE, TE, E1, SE1, E2, SE2, KF, TF, TB, TC;
    double satA, satB, Vref; /* derived */
    int ix, has_tr, has_ll;  /* first state; transducer state present; IEEEX1 lead-lag state present */
} Exciter;

/* PSS/E TGOV1 steam governor (governor.c), data on the system base */
typedef struct {
    int mach;
    double R, T1, Vmax, Vmin, T2, T3, Dt;
    double Pref;             /* set at initialization */
    int ix;
} Gov;

typedef struct {
    int mach;
    double K, Tw, Tn1, Td1, Tn2, Td2, vmax, vmin;
    int ix;
} Pss;

typedef struct { int br; double kc0, T, kmin, kmax, ref; int ix; } Csc;
typedef struct { int bus; double B0, Tm, Kr, Tv1, Tv2, Tsvc, Bmin, Bmax, Vref; int ix; } Svc;
typedef struct { int br; double phi0, T, pmin, pmax, ref, sign; int ix; } Cps;

typedef struct {
    int enabled, bus;
    double pfrac, loading, rs, xs, xm, rr, xr, H;   /* motor base */
    double S, Rs, Xp, X0, T0p, Hs, TL0, s0;         /* system base / init */
    cplx Zp;                                         /* rs + j X' */
    int ix;
} Motor;

typedef struct {
    int nbus, nbr, nmach, nexc, npss, ngov;
    double base_mva, fb, wb;
    Bus bus[MAX_BUS];
    Branch br[MAX_BR];
    Machine mach[MAX_MACH];
    Exciter exc[MAX_MACH];
    Pss pss[MAX_MACH];
    Gov gov[MAX_MACH];
    /* the FACTS devices are optional: csc.br, cps.br, svc.bus are -1 when absent */
    Csc csc; Svc svc; Cps cps; Motor motor;
    int ref_mach;
    int nx;
    /* the state names the resource file lists (the modelDescription's
     * states, in order): checked against the layout at instantiation */
    int nx_named;
    char x_name[MAX_X][NAME_LEN];
    char guid[64];
    int nlim;                /* states with non-windup limits */
    int lim_ix[MAX_LIM];
    double lim_lo[MAX_LIM], lim_hi[MAX_LIM];
    double h_default;        /* default co-simulation step (s) */
} Case;

/* Everything that defines the instance's evolution: copied whole by
 * fmi2GetFMUstate / fmi2SetFMUstate. */
typedef struct {
    double t;
    double x[MAX_X];
    double u_csc, u_svc, u_cps;
    int fault_active, fault_bus;           /* inputs (fault_bus = bus number) */
    unsigned char in_service[MAX_BR];      /* inputs */
    /* parameters */
    double h, fault_R, fault_X;
    double sf_start, sf_dur;  int sf_bus;  /* scheduled fault */
    double st_time;           int st_br;   /* scheduled opening (branch index or -1) */
    /* schedule progress */
    int sf_on, sf_done, st_done;
} Dyn;

/* Reduced network, valid for one topology (in-service set and fault). */
typedef struct {
    int valid;
    unsigned char key_in[MAX_BR];
    int key_fbus; double key_fR, key_fX;
    int nK, nE, nL, nS;
    int S[MAX_BUS];          /* kept positions that carry source currents */
    double *Zr, *Zi;         /* Z0 split in real and imaginary parts, column-major */
    double *Zsr, *Zsi;       /* Z0[:, S] row-major (nK x nS): the source mat-vec */
    int kpos[MAX_BUS];       /* kept position, or -1 eliminated, -2 grounded */
    int K[MAX_BUS], E[MAX_BUS], L[MAX_BUS];
    int kgnd[MAX_BUS];       /* kept position is grounded (bolted fault) */
    cplx *Z0;                /* nK x nK: inverse of the reduced matrix without devices */
    cplx *M;                 /* nE x nK: V_E = M V_K */
    cplx *Yfull, *work, *work2; int *piv;
    double *J; int *rpiv;    /* load iteration: factored Jacobian, kept across evaluations */
    int J_ok;
    cplx VL[MAX_BUS];        /* warm start of the load iteration */
    int have_VL;
} Net;

typedef struct {
    Case c;
    Dyn d;
    Net net;
    /* results of the last evaluation */
    double dx[MAX_X];
    cplx V[MAX_BUS];         /* all bus voltages (valid when outputs computed) */
    cplx Vk[MAX_BUS];        /* kept-node voltages */
    cplx Ig[MAX_MACH];
    double Pe[MAX_MACH], Qe[MAX_MACH], Efd[MAX_MACH];
    double kc, phi, B;
    int eval_valid, out_valid;
    long epoch;              /* evaluation counter: outputs computed lazily per epoch */
    long vepoch[MAX_BUS], fepoch[MAX_BR];
    double Pf[MAX_BR], Qf[MAX_BR];
    double rk[5][MAX_X];     /* integrator work */
    long n_eval, n_split;    /* statistics: evaluations, located switching points */
    char st_line[NAME_LEN];  /* parameter sched.trip_line: branch to open, "" = none */
    char msg[MSG_LEN];
} Model;

/* opdata.c */
int op_read(Case *c, const char *path, char *msg);

/* states.c: the state layout, its names, and the table the builder reads */
int model_layout(Case *c);              /* assigns every device its states; returns their number */
int model_check_state_names(const Case *c, char *msg); /* the resources' names against the layout */
void model_state_info(const Case *c, int i, char *name, int n, const char **unit, char *what, int nw);
void model_state_name(const Case *c, int i, char *buf, int n); /* modelDescription name of state i */

/* variables.c: the model's variables by value reference (vrefs.h).  The
 * accessors return VAR_OK, or VAR_REFUSED with the reason in m->msg, or
 * VAR_EVAL_FAILED when the model evaluation an output needs failed (its
 * reason in m->msg).  `parameters_open`: the fixed parameters may still be
 * set (before initialization ends). */
enum { VAR_OK = 0, VAR_REFUSED = -1, VAR_EVAL_FAILED = -2 };
void model_set_defaults(Model *m);
int model_check_parameters(Model *m);   /* at the end of initialization; -1 with m->msg */
int model_get_real(Model *m, unsigned vr, double *value);
int model_set_real(Model *m, unsigned vr, double value, int parameters_open);
int model_get_integer(Model *m, unsigned vr, int *value);
int model_set_integer(Model *m, unsigned vr, int value, int parameters_open);
int model_get_boolean(Model *m, unsigned vr, int *value);
int model_set_boolean(Model *m, unsigned vr, int value);
int model_get_string(Model *m, unsigned vr, const char **value);
int model_set_string(Model *m, unsigned vr, const char *value, int parameters_open);

/* model.c */
int model_load(Model *m, const char *oppath); /* (re)build from the operating point, defaults set */
void model_free(Model *m);
int model_setup(Model *m);              /* layout + initial states from the operating point */
int model_eval(Model *m);               /* derivatives and algebraic variables at m->d */
int model_ensure_eval(Model *m);        /* model_eval unless the last one is still valid */
int model_outputs(Model *m);            /* make outputs readable (evaluates if needed) */
cplx model_bus_voltage(Model *m, int i); /* after model_outputs */
void model_branch_flow(Model *m, int k, double *P, double *Q);
int model_apply_schedule(Model *m, double t);
double model_next_event(const Model *m, double t);
double model_substeps(const Model *m, double H); /* internal steps a communication step H needs */
int model_do_step(Model *m, double t0, double H);
int model_check_states(Model *m);      /* divergence guard: -1 with m->msg when a state is off bounds */
int model_check_topology(Model *m, char *msg);
void model_project_limits(Model *m);

/* machine.c */
void machine_dq(const Machine *g, const double *x, double *Edpp, double *Eqpp);
cplx machine_source(const Machine *g, const double *x, cplx *Epp, cplx *rot);
void machine_deriv(const Machine *g, const double *x, cplx Inet, cplx rot, double efd, double pm, double wb,
                   double *dx, double *pe);
int machine_init(Machine *g, cplx V, cplx Inet, double *x, char *msg);

/* exciter.c */
double exc_efd(const Exciter *e, const double *x, double vt, double vs);
void exc_deriv(const Exciter *e, const double *x, double vt, double vs, double *dx);
int exc_nx(const Exciter *e);              /* its number of states (after has_tr, has_ll are set) */
int exc_init(Exciter *e, double efd, double vt, double *x, char *msg);
double pss_out(const Pss *p, const double *x, double omega);
double pss_raw(const Pss *p, const double *x, double omega);
double exc_static_raw(const Exciter *e, const double *x, double vs);
void pss_deriv(const Pss *p, const double *x, double omega, double *dx);
void pss_init(const Pss *p, double *x);
double clampd(double v, double lo, double hi);
double nonwindup(double dxdt, double x, double lo, double hi);

/* saturation.c */
int quadsat_coeffs(double E1, double SE1, double E2, double SE2, double *A, double *B);
double quadsat(double A, double B, double v);

/* governor.c */
double gov_pm(const Gov *t, const double *x, double omega);
void gov_deriv(const Gov *t, const double *x, double omega, double *dx);
int gov_init(Gov *t, double pm, double *x, char *msg);

/* load.c */
cplx load_current(const Bus *b, cplx V, double D[4]);
int motor_init(Motor *mo, cplx V, double wb, double *x, double *q_motor, char *msg);
cplx motor_source(const Motor *mo, const double *x);
void motor_deriv(const Motor *mo, const double *x, cplx V, double wb, double *dx);

/* facts.c */
double csc_kc(const Csc *d, const double *x);
double cps_phi(const Cps *d, const double *x);
double svc_B(const Svc *d, const double *x);
void csc_deriv(const Csc *d, const double *x, double u, double *dx);
void cps_deriv(const Cps *d, const double *x, double u, double *dx);
void svc_deriv(const Svc *d, const double *x, double u, double vmag, double *dx);
void csc_init(Csc *d, double *x);
void cps_init(Cps *d, double *x);
int svc_init(Svc *d, double vmag, double *x, char *msg);
void branch_stamp(const Branch *br, double x_series, double shift, cplx *y, cplx *tt);

/* network.c */
int net_alloc(Net *n, int nbus);
void net_free(Net *n);
int net_prepare(Model *m);              /* re-reduce if the topology changed */
int net_solve(Model *m, const cplx *Isrc, double kc, double phi, double B);
cplx net_bus_voltage(Model *m, int i);
int net_islands(const Case *c, const unsigned char *in_service, char *msg);
void net_branch_flow(Model *m, int k, double *P, double *Q);

/* la.c */
int clu_factor(int n, cplx *A, int *piv);
void clu_solve(int n, const cplx *LU, const int *piv, cplx *b);
int rlu_factor(int n, double *A, int *piv);
void rlu_solve(int n, const double *LU, const int *piv, double *b);

#endif
