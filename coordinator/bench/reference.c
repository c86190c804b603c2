/*
 * reference.c - ridega's own independent C reference kernel for `ridega bench eval`.
 *
 * It is embedded in the ridega binary and compiled at run time with
 *     cc -O3 -march=native -o EXE reference.c -lm
 * It is a single self-contained C99 file (no warnings under -Wall -Wextra; also -std=c99 -pedantic).
 * It was written from the team's design reference, /work/shared/DESIGN.md, not from the Rust code
 * and not from ../shared/bench/limit.c; only limit.c's command-line contract, output line and
 * design sequence are reproduced, so that `ridega bench eval` can run either file the same way.
 *
 * What it computes
 *   Model: DESIGN.md section 1, "The tyre-suspension-seat model (3 DoF, quarter car)", damper mode
 *   `passive`, with every non-linear effect off (the linear model x' = A x + B u, u = (q, q')):
 *       mu z1'' = Ft - Fs,   ms z2'' = Fs - Fse,   mp z3'' = Fse
 *       Ft  = kt (q - z1) + ct (q' - z1')
 *       Fs  = ksp (z1 - z2) + csp (z1' - z2')
 *       Fse = kse (z2 - z3) + cse (z2' - z3')
 *   with the seed values of Table I: mu 25 kg, ms 250 kg, mp 80 kg, kt 100 kN/m, ct 800 Ns/m.
 *   A and B are not typed in by hand: they are the columns of the force equations above applied to
 *   unit states and unit inputs (the equations are linear), so both schemes use one definition.
 *
 *   Road: DESIGN.md section 2, "Road inputs", `bump` (seed eq. 9, the crossbar test):
 *       q(t) = h/2 (1 - cos w t) for 0 <= t <= 2 pi / w, else 0;  w = 2 pi V / (c l),
 *       h = 0.05 m, l = 0.05 m, c = 2.5; q' and q'' are its analytic derivatives (q'' jumps at both
 *       ends of the bump; the closed interval is used, as in the equation).
 *
 *   Objective: DESIGN.md section 3, "Metrics and the objective", `accel_ratio` (seed eq. 5):
 *       J_s = integral |z3''| dt / integral |q''| dt   on the grid t_k = k dt, k = 0 .. N-1,
 *       N = round(T / dt), with z3'' = Fse / mp at (t_k, x_k). The integrals are taken with the
 *       rectangle rule sum_{k<N} |.|, the convention of the bench comparison (limit.c and the Rust
 *       test `paper_bumps_match_the_c_reference_kernel`); DESIGN.md section 3 names the trapezoid,
 *       which differs from this only by half of the end samples (about 0.5% here, because q''(0) =
 *       h/2 w^2 != 0), and dt cancels in the ratio.
 *   One evaluation = one design on both paper scenarios, the bump at V = 27 km/h and at 40 km/h
 *   (window [0, T], bodies at rest at t = 0), J = J_27 + J_40 (the scenario sum of section 3, unit
 *   weights, no exposure weight, no constraint penalty). The model is discretised and the road is
 *   evaluated anew for every scenario of every evaluation (no caching across designs).
 *
 * Schemes
 *   exact: exact discretisation of the linear ODE with a first-order-hold (piecewise linear) input:
 *       x_{k+1} = Phi x_k + G0 u_k + G1 u_{k+1},
 *     from the exponential of the augmented 10x10 matrix
 *       M = [ A dt  B dt  0 ]        expm(M) = [ Phi  Gam  Gam1 ]
 *           [ 0     0     I ]                  [ 0    I    I    ]
 *           [ 0     0     0 ]                  [ 0    0    I    ]
 *     where Gam = int_0^dt e^{A s} ds B and Gam1 = (1/dt) int_0^dt e^{A (dt-s)} s ds B, so that
 *     G0 = Gam - Gam1 and G1 = Gam1. The matrix exponential is our own scaling-and-squaring with
 *     the diagonal [13/13] Pade approximant (Higham 2005, "The scaling and squaring method for the
 *     matrix exponential revisited"): s = max(0, ceil(log2(|M|_1 / theta13))), theta13 = 5.37,
 *     R = (V - U)^-1 (V + U) for M / 2^s, solved by Gaussian elimination with partial pivoting,
 *     then squared s times. (At dt = 1e-4, |M|_1 = 1, the identity block, so s = 0.)
 *   rk4: classic fourth-order Runge-Kutta on the 6-state ODE with the analytic road at t, t + dt/2
 *     and t + dt.
 *
 * Command line (identical to limit.c's contract):
 *     reference SCHEME N_EVALS [dt] [T]
 *   SCHEME `exact` or `rk4` (default rk4), N_EVALS default 1000, dt default 1e-4 s, T default 1 s.
 *   Design i (i = 0 .. N_EVALS-1): ksp = 10e3 + 30e3 (i%97)/97, csp = 1800 + 700 (i%89)/89,
 *   kse = 3e3 + 3.5e3 (i%83)/83, cse = 1000 + 2000 (i%79)/79; the last one is fixed at
 *   (ksp, csp, kse, cse) = (34e3, 2100, 3e3, 1000). The evaluations are timed together with
 *   clock_gettime(CLOCK_MONOTONIC) and one line is printed:
 *     SCHEME evals=N dt=DT T=T  X evals/s  (Y us/eval)  J_last=J
 *   J_last (the last design's J, %.9g) is the last item on the line.
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define NX 6            /* state: z1, z2, z3, z1', z2', z3' */
#define NU 2            /* input: q, q' */
#define NM (NX + 2 * NU) /* augmented matrix for the first-order hold */

static const double PI = 3.14159265358979323846;

/* DESIGN.md section 1, Table I (fixed parameters) */
static const double MU = 25.0, MS = 250.0, MP = 80.0, KT = 100e3, CT = 800.0;
/* DESIGN.md section 2, bump */
static const double BUMP_H = 0.05, BUMP_L = 0.05, BUMP_C = 2.5;

typedef struct { double ksp, csp, kse, cse; } Design;

typedef struct { double w, tend; } Bump;

static Bump bump_at(double v_kmh) {
  Bump b;
  double v = v_kmh / 3.6;
  b.w = 2.0 * PI * v / (BUMP_C * BUMP_L);
  b.tend = 2.0 * PI / b.w;
  return b;
}

/* q, q', q'' of the half-cosine bump at time t */
static void bump_eval(const Bump *b, double t, double *q, double *qd, double *qdd) {
  if (t < 0.0 || t > b->tend) { *q = 0.0; *qd = 0.0; *qdd = 0.0; return; }
  double c = cos(b->w * t), s = sin(b->w * t), a = 0.5 * BUMP_H;
  *q = a * (1.0 - c);
  *qd = a * b->w * s;
  *qdd = a * b->w * b->w * c;
}

/* The force equations of DESIGN.md section 1 (passive): dx = f(x, q, q'). */
static void rhs(const Design *d, const double *x, double q, double qd, double *dx) {
  double ft = KT * (q - x[0]) + CT * (qd - x[3]);
  double fs = d->ksp * (x[0] - x[1]) + d->csp * (x[3] - x[4]);
  double fse = d->kse * (x[1] - x[2]) + d->cse * (x[4] - x[5]);
  dx[0] = x[3];
  dx[1] = x[4];
  dx[2] = x[5];
  dx[3] = (ft - fs) / MU;
  dx[4] = (fs - fse) / MS;
  dx[5] = fse / MP;
}

/* seat acceleration z3'' = Fse / mp */
static double seat_acc(const Design *d, const double *x) {
  return (d->kse * (x[1] - x[2]) + d->cse * (x[4] - x[5])) / MP;
}

/* ---------- dense helpers for the matrix exponential (n x n, row-major, n <= NM) ---------- */

static void mat_mul(int n, const double *a, const double *b, double *c) {
  for (int i = 0; i < n; i++)
    for (int j = 0; j < n; j++) {
      double s = 0.0;
      for (int k = 0; k < n; k++) s += a[i * n + k] * b[k * n + j];
      c[i * n + j] = s;
    }
}

static double norm1(int n, const double *a) {
  double best = 0.0;
  for (int j = 0; j < n; j++) {
    double s = 0.0;
    for (int i = 0; i < n; i++) s += fabs(a[i * n + j]);
    if (s > best) best = s;
  }
  return best;
}

/* Solve P X = Q for X (n x n right-hand sides), Gaussian elimination with partial pivoting.
 * P and Q are overwritten; X is returned in Q. */
static void solve(int n, double *p, double *q) {
  for (int c = 0; c < n; c++) {
    int piv = c;
    for (int r = c + 1; r < n; r++)
      if (fabs(p[r * n + c]) > fabs(p[piv * n + c])) piv = r;
    if (piv != c)
      for (int j = 0; j < n; j++) {
        double t = p[c * n + j]; p[c * n + j] = p[piv * n + j]; p[piv * n + j] = t;
        t = q[c * n + j]; q[c * n + j] = q[piv * n + j]; q[piv * n + j] = t;
      }
    for (int r = c + 1; r < n; r++) {
      double f = p[r * n + c] / p[c * n + c];
      if (f == 0.0) continue;
      for (int j = c; j < n; j++) p[r * n + j] -= f * p[c * n + j];
      for (int j = 0; j < n; j++) q[r * n + j] -= f * q[c * n + j];
    }
  }
  for (int c = n - 1; c >= 0; c--)
    for (int j = 0; j < n; j++) {
      double s = q[c * n + j];
      for (int k = c + 1; k < n; k++) s -= p[c * n + k] * q[k * n + j];
      q[c * n + j] = s / p[c * n + c];
    }
}

/* E = exp(A): scaling and squaring with the [13/13] Pade approximant (Higham 2005). */
static void expm(int n, const double *a_in, double *e) {
  static const double b[14] = {
      64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
      129060195264000.0,   10559470521600.0,    670442572800.0,     33522128640.0,
      1323241920.0,        40840800.0,          960960.0,           16380.0,
      182.0,               1.0};
  const double theta13 = 5.371920351148152;
  double a[NM * NM], a2[NM * NM], a4[NM * NM], a6[NM * NM], t1[NM * NM], t2[NM * NM];
  double u[NM * NM], v[NM * NM];
  int nn = n * n;

  int s = 0;
  double nrm = norm1(n, a_in);
  if (nrm > theta13) s = (int)ceil(log2(nrm / theta13));
  double scale = ldexp(1.0, -s);
  for (int i = 0; i < nn; i++) a[i] = a_in[i] * scale;

  mat_mul(n, a, a, a2);
  mat_mul(n, a2, a2, a4);
  mat_mul(n, a4, a2, a6);

  /* U = A [ A6 (b13 A6 + b11 A4 + b9 A2) + b7 A6 + b5 A4 + b3 A2 + b1 I ] */
  for (int i = 0; i < nn; i++) t1[i] = b[13] * a6[i] + b[11] * a4[i] + b[9] * a2[i];
  mat_mul(n, a6, t1, t2);
  for (int i = 0; i < nn; i++) t2[i] += b[7] * a6[i] + b[5] * a4[i] + b[3] * a2[i];
  for (int i = 0; i < n; i++) t2[i * n + i] += b[1];
  mat_mul(n, a, t2, u);
  /* V = A6 (b12 A6 + b10 A4 + b8 A2) + b6 A6 + b4 A4 + b2 A2 + b0 I */
  for (int i = 0; i < nn; i++) t1[i] = b[12] * a6[i] + b[10] * a4[i] + b[8] * a2[i];
  mat_mul(n, a6, t1, v);
  for (int i = 0; i < nn; i++) v[i] += b[6] * a6[i] + b[4] * a4[i] + b[2] * a2[i];
  for (int i = 0; i < n; i++) v[i * n + i] += b[0];

  /* R = (V - U)^-1 (V + U) */
  for (int i = 0; i < nn; i++) { t1[i] = v[i] - u[i]; e[i] = v[i] + u[i]; }
  solve(n, t1, e);

  for (int k = 0; k < s; k++) {
    mat_mul(n, e, e, t1);
    memcpy(e, t1, sizeof(double) * (size_t)nn);
  }
}

/* ---------- schemes ---------- */

static long steps(double dt, double T) { return (long)(T / dt + 0.5); }

/* exact (first-order hold) discretisation: J_s of one scenario */
static double run_exact(const Design *d, const Bump *bp, double dt, double T) {
  /* continuous A, B from the force equations applied to unit vectors */
  double A[NX][NX], B[NX][NU], x[NX], dx[NX];
  for (int j = 0; j < NX; j++) {
    memset(x, 0, sizeof x);
    x[j] = 1.0;
    rhs(d, x, 0.0, 0.0, dx);
    for (int i = 0; i < NX; i++) A[i][j] = dx[i];
  }
  memset(x, 0, sizeof x);
  rhs(d, x, 1.0, 0.0, dx);
  for (int i = 0; i < NX; i++) B[i][0] = dx[i];
  rhs(d, x, 0.0, 1.0, dx);
  for (int i = 0; i < NX; i++) B[i][1] = dx[i];

  double m[NM * NM], e[NM * NM];
  memset(m, 0, sizeof m);
  for (int i = 0; i < NX; i++) {
    for (int j = 0; j < NX; j++) m[i * NM + j] = A[i][j] * dt;
    for (int j = 0; j < NU; j++) m[i * NM + NX + j] = B[i][j] * dt;
  }
  for (int j = 0; j < NU; j++) m[(NX + j) * NM + NX + NU + j] = 1.0;
  expm(NM, m, e);

  double phi[NX][NX], g0[NX][NU], g1[NX][NU];
  for (int i = 0; i < NX; i++) {
    for (int j = 0; j < NX; j++) phi[i][j] = e[i * NM + j];
    for (int j = 0; j < NU; j++) {
      double gam = e[i * NM + NX + j], gam1 = e[i * NM + NX + NU + j];
      g0[i][j] = gam - gam1;
      g1[i][j] = gam1;
    }
  }

  long n = steps(dt, T);
  double sa = 0.0, sq = 0.0, q0, qd0, qdd0, q1, qd1, qdd1;
  memset(x, 0, sizeof x);
  bump_eval(bp, 0.0, &q0, &qd0, &qdd0);
  for (long k = 0; k < n; k++) {
    sa += fabs(seat_acc(d, x));
    sq += fabs(qdd0);
    bump_eval(bp, (double)(k + 1) * dt, &q1, &qd1, &qdd1);
    double xn[NX];
    for (int i = 0; i < NX; i++) {
      double s = g0[i][0] * q0 + g0[i][1] * qd0 + g1[i][0] * q1 + g1[i][1] * qd1;
      for (int j = 0; j < NX; j++) s += phi[i][j] * x[j];
      xn[i] = s;
    }
    memcpy(x, xn, sizeof x);
    q0 = q1; qd0 = qd1; qdd0 = qdd1;
  }
  return sa / sq;
}

/* classic RK4: J_s of one scenario */
static double run_rk4(const Design *d, const Bump *bp, double dt, double T) {
  long n = steps(dt, T);
  double x[NX] = {0}, xs[NX], f1[NX], f2[NX], f3[NX], f4[NX];
  double sa = 0.0, sq = 0.0, q0, qd0, qdd0, qm, qdm, qddm, q1, qd1, qdd1;
  bump_eval(bp, 0.0, &q0, &qd0, &qdd0);
  for (long k = 0; k < n; k++) {
    double t = (double)k * dt;
    bump_eval(bp, t + 0.5 * dt, &qm, &qdm, &qddm);
    bump_eval(bp, (double)(k + 1) * dt, &q1, &qd1, &qdd1);
    rhs(d, x, q0, qd0, f1);
    sa += fabs(f1[5]);  /* z3'' at (t_k, x_k) */
    sq += fabs(qdd0);
    for (int i = 0; i < NX; i++) xs[i] = x[i] + 0.5 * dt * f1[i];
    rhs(d, xs, qm, qdm, f2);
    for (int i = 0; i < NX; i++) xs[i] = x[i] + 0.5 * dt * f2[i];
    rhs(d, xs, qm, qdm, f3);
    for (int i = 0; i < NX; i++) xs[i] = x[i] + dt * f3[i];
    rhs(d, xs, q1, qd1, f4);
    for (int i = 0; i < NX; i++) x[i] += dt / 6.0 * (f1[i] + 2.0 * f2[i] + 2.0 * f3[i] + f4[i]);
    q0 = q1; qd0 = qd1; qdd0 = qdd1;
  }
  return sa / sq;
}

static Design design_at(long i, long n) {
  Design d;
  if (i == n - 1) {
    d.ksp = 34e3; d.csp = 2100.0; d.kse = 3e3; d.cse = 1000.0;
  } else {
    d.ksp = 10e3 + 30e3 * (double)(i % 97) / 97.0;
    d.csp = 1800.0 + 700.0 * (double)(i % 89) / 89.0;
    d.kse = 3e3 + 3.5e3 * (double)(i % 83) / 83.0;
    d.cse = 1000.0 + 2000.0 * (double)(i % 79) / 79.0;
  }
  return d;
}

int main(int argc, char **argv) {
  const char *scheme = argc > 1 ? argv[1] : "rk4";
  long n = argc > 2 ? atol(argv[2]) : 1000;
  double dt = argc > 3 ? atof(argv[3]) : 1e-4;
  double T = argc > 4 ? atof(argv[4]) : 1.0;
  int exact = strcmp(scheme, "exact") == 0;
  if ((!exact && strcmp(scheme, "rk4") != 0) || n < 1 || !(dt > 0.0) || !(T > 0.0)) {
    fprintf(stderr, "usage: %s SCHEME N_EVALS [dt] [T]   (SCHEME exact or rk4)\n", argv[0]);
    return 2;
  }
  static const double speeds_kmh[2] = {27.0, 40.0};

  struct timespec t0, t1;
  clock_gettime(CLOCK_MONOTONIC, &t0);
  double J = 0.0;
  for (long i = 0; i < n; i++) {
    Design d = design_at(i, n);
    J = 0.0;
    for (int s = 0; s < 2; s++) {
      Bump b = bump_at(speeds_kmh[s]);
      J += exact ? run_exact(&d, &b, dt, T) : run_rk4(&d, &b, dt, T);
    }
  }
  clock_gettime(CLOCK_MONOTONIC, &t1);
  double sec = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
  printf("%s evals=%ld dt=%g T=%g  %.1f evals/s  (%.1f us/eval)  J_last=%.9g\n", scheme, n, dt, T,
         (double)n / sec, 1e6 * sec / (double)n, J);
  return 0;
}
