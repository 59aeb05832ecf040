/* The small cascade of hqp.methods.small_cascade in C, on DAQP's C API (daqp_quadprog).
 *
 * The same steps as the Python module, in the same order, for a hierarchy of dense levels
 * over up to hqp.methods.compiled_cascade.COMPILED_UP_TO inputs, with hard rows too: level k
 * over x = (z, w), z the step in the null space Z of the levels above, w the slacks of the
 * level's own inequality rows,
 *
 *     min 1/2 |A_k (u + Z z) - b_k|^2 + 1/2 sum_i wg_i w_i^2 + 1/2 eps |x|^2
 *     s.t. G_k (u + Z z) - w <= h_k,  g_j^T (u + Z z) <= h_j (held and hard),  lb <= u + Z z <= ub,
 *
 * the bounds DAQP's simple bounds while Z = I and two-sided rows after. A level's point is
 * accepted only when DAQP found it (exit flag 1 or 4), it holds the QP's sides within EXACT
 * and the certificate's bound (hqp.methods.certificate) is within the preset's gap;
 * anything else (a miss, a NaN, a point to polish) declines, and the Python caller then
 * solves the hierarchy with the general cascade, which recovers and records. The module
 * docstring of hqp/methods/small_cascade.py states the math; the functions below are named
 * after its functions.
 *
 * Python interface (hqp.methods.compiled_cascade calls it):
 *   settings(dict) -> capsule            DAQP's settings, made once per back-end
 *   solve(out, lb, ub, G, h, levels, scales, setup)
 *       -> (used, solve_time, iterations, retried), or a str: why it declined
 *   solve_levels(levels, lb, ub, G, h, ...): the same, reading hqp.Level objects in place (py_solve_levels)
 *   out: float64[n], written with u; lb, ub: float64[n] or None; G (r, n), h (r,): the hard rows G u <= h
 *   held under every level, or None; levels: a tuple of
 *   (A, b, wa, G, h, wg) with A (m, n), G (p, n) C-contiguous float64, wa, wg float64 or None; scales: a
 *   factor a level its rows are read multiplied by (hqp.problem.row_scale), or None; setup: a
 *   compiled_cascade.Setup (settings, retry, tolerance, gap, epsilon, rcond), settings and retry capsules from
 *   settings(), retry the settings a level's QP is asked again with when DAQP misses it (None: no retry);
 *   used: one code a level: 0 not reached (no freedom left), 1 met where it starts, 2 DAQP;
 *   retried: [(level, DAQP's first exit flag)] for the levels the retry answered, None for none.
 *
 * Beyond hqp.methods.small_cascade: a level DAQP calls infeasible or cycling is asked again with the retry
 * settings (DAQP's proximal iterations), the first step of hqp.methods.attempts' recovery, and the caller
 * records it (Solution.recovered) as that recovery does.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
/* numpy's C API (NPY_NO_DEPRECATED_API is setup.py's, the import PyInit's): an array's type, flags, shape and
   data read from the array itself, a few instructions where the buffer protocol took ~600 an array */
#include <numpy/arrayobject.h>

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "api.h"

/* This file's arithmetic in the order it is written: DAQP's sources are built with its wheel's -fassociative-math
   (setup.py), which would let the compiler reorder a sum here too; the blocked products below (project_rows, gram)
   then give each entry the bits of its row-by-row sum. */
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("no-associative-math")
#endif

/* hqp.methods.attempts.EXACT, hqp.methods.cascade.PRUNE and VIOLATED, the certificate's _FAR:
   hqp.methods.compiled_cascade compares them with its own (constants()) at import */
#define EXACT 1e-12
#define PRUNE 1e-10
#define VIOLATED 10.0
#define FAR 1e150
#define DAQP_EXIT_INEXACT 4
/* a level's first miss, where its retry settings answered: DAQP found a point the certificate did not accept (none
   of DAQP's exit flags; hqp.methods.compiled_cascade reads it from constants()) */
#define NOT_CERTIFIED 100

enum { NOT_REACHED = 0, MET_AT_START = 1, SOLVED = 2 };

static double dot(const double *a, const double *b, int n) {
    double s = 0.0;
    for (int i = 0; i < n; i++) s += a[i] * b[i];
    return s;
}

/* out[r] = rows_r . x for `count` rows (stride ld) of n entries: four rows' sums side by side, each in the order of
   dot (its bits): a sum's additions wait on each other, four sums do not. */
static void row_dots(const double *rows, size_t ld, int count, const double *x, int n, double *out) {
    int r = 0;
    for (; r + 4 <= count; r += 4) {
        const double *a0 = rows + r * ld, *a1 = a0 + ld, *a2 = a1 + ld, *a3 = a2 + ld;
        double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
        for (int i = 0; i < n; i++) {
            double t = x[i];
            s0 += a0[i] * t, s1 += a1[i] * t, s2 += a2[i] * t, s3 += a3[i] * t;
        }
        out[r] = s0, out[r + 1] = s1, out[r + 2] = s2, out[r + 3] = s3;
    }
    for (; r < count; r++) out[r] = dot(rows + r * ld, x, n);
}

/* Python's max(a, b) for floats: b only when b > a (a NaN b is ignored, a NaN a kept). */
static double py_max(double a, double b) { return b > a ? b : a; }
/* Python's min(a, b): b only when b < a. */
static double py_min(double a, double b) { return b < a ? b : a; }

/* project for R <= 4 rows (stride ldr) into out (stride ldo): R rows times four columns held in registers over the
   sum, Z read once for the R rows. Each entry sums its products over the inputs in order (the bits of a row
   projected alone). */
static inline void project_block(const double *rows, size_t ldr, int R, const double *Z, int n, int nz, double *out,
                                 size_t ldo) {
    int j = 0;
    for (; j + 4 <= nz; j += 4) {
        double acc[4][4] = {{0.0}};
        const double *z = Z + j;
        for (int i = 0; i < n; i++, z += nz)
            for (int a = 0; a < R; a++) {
                double b = rows[a * ldr + i];
                for (int c = 0; c < 4; c++) acc[a][c] += b * z[c];
            }
        for (int a = 0; a < R; a++)
            for (int c = 0; c < 4; c++) out[a * ldo + j + c] = acc[a][c];
    }
    for (; j < nz; j++) {
        double acc[4] = {0.0};
        for (int i = 0; i < n; i++) {
            double z = Z[(size_t)i * nz + j];
            for (int a = 0; a < R; a++) acc[a] += rows[a * ldr + i] * z;
        }
        for (int a = 0; a < R; a++) out[a * ldo + j] = acc[a];
    }
}

/* project for `count` rows (stride ldr) into out (stride ldo; a row's first nz entries), four rows at a time: the
   last four overlap the block before them where count is not a multiple of four (a row made twice, the same bits). */
static void project_rows(const double *rows, int count, size_t ldr, const double *Z, int n, int nz, double *out,
                         size_t ldo) {
    if (!Z) {
        for (int r = 0; r < count; r++) memcpy(out + r * ldo, rows + r * ldr, sizeof(double) * n);
        return;
    }
    if (count < 4) {
        if (count < 1) return;
        if (count >= 2) project_block(rows, ldr, 2, Z, n, nz, out, ldo);
        if (count != 2) project_block(rows + (count - 1) * ldr, ldr, 1, Z, n, nz, out + (count - 1) * ldo, ldo);
        return;
    }
    for (int r = 0;; r += 4) {
        if (r + 4 > count) r = count - 4;
        project_block(rows + r * ldr, ldr, 4, Z, n, nz, out + r * ldo, ldo);
        if (r + 4 == count) break;
    }
}

/* The upper triangle of P (stride ldp) += M^T M, M count x nz (stride ldm): entry (i, k) adds M[j][i] M[j][k] in
   the order of j, as the rank-one updates row by row did (the same bits), four columns held in registers. */
static void gram(const double *M, int count, size_t ldm, int nz, double *P, size_t ldp) {
    for (int i = 0; i < nz; i++) {
        double *Pi = P + i * ldp;
        int k = i;
        for (; k + 4 <= nz; k += 4) {
            double s0 = Pi[k], s1 = Pi[k + 1], s2 = Pi[k + 2], s3 = Pi[k + 3];
            const double *m = M;
            for (int j = 0; j < count; j++, m += ldm) {
                double a = m[i];
                s0 += a * m[k], s1 += a * m[k + 1], s2 += a * m[k + 2], s3 += a * m[k + 3];
            }
            Pi[k] = s0, Pi[k + 1] = s1, Pi[k + 2] = s2, Pi[k + 3] = s3;
        }
        for (; k < nz; k++) {
            double s0 = Pi[k];
            const double *m = M;
            for (int j = 0; j < count; j++, m += ldm) s0 += m[i] * m[k];
            Pi[k] = s0;
        }
    }
}

/* y_a -= (2 v.y_a / vv) v over the entries [j, c) of R <= 4 vectors y_a (stride ldy): a Householder reflection
   I - 2 v v^T / vv of each. The vectors' sums run side by side, each over l in order (the bits of one vector
   reflected alone): a sum's additions wait on each other, four sums do not. */
static inline void reflect(const double *v, double vv, int j, int c, double *y, size_t ldy, int R) {
    double f = 2.0 / vv;
    if (R == 4) {
        double *y0 = y, *y1 = y + ldy, *y2 = y + 2 * ldy, *y3 = y + 3 * ldy;
        double d0 = 0.0, d1 = 0.0, d2 = 0.0, d3 = 0.0;
        for (int l = j; l < c; l++) {
            double t = v[l];
            d0 += t * y0[l], d1 += t * y1[l], d2 += t * y2[l], d3 += t * y3[l];
        }
        d0 *= f, d1 *= f, d2 *= f, d3 *= f;
        for (int l = j; l < c; l++) {
            double t = v[l];
            y0[l] -= d0 * t, y1[l] -= d1 * t, y2[l] -= d2 * t, y3[l] -= d3 * t;
        }
        return;
    }
    for (int a = 0; a < R; a++) {
        double *ya = y + a * ldy, d = 0.0;
        for (int l = j; l < c; l++) d += v[l] * ya[l];
        d *= f;
        for (int l = j; l < c; l++) ya[l] -= d * v[l];
    }
}

/* One level's QP in DAQP's layout: the box (ms = nx simple bounds, or none) first in bu/bl,
   then the rows of R (rows x nx). */
typedef struct {
    int nz, nx, ms, rows;
    double c;           /* the constant 1/2 |r|^2 of the cost */
    double *P, *q;      /* nx x nx, nx */
    double *R;          /* rows x nx */
    double *bu, *bl;    /* ms + rows */
    double *x, *lam;    /* nx, ms + rows */
    int *sense;         /* ms + rows */
    /* DAQP's copies: what it is given may be scaled or factored in place; the certificate reads the originals */
    double *H_d, *f_d, *A_d, *bu_d, *bl_d;
} LevelQP;

/* The buffers of one solve, sized from the hierarchy: one block (work_block's, kept between solves). */
typedef struct {
    int n, held_count, hard_count;
    double *u, *Z, *Znew, *Gu, *held_g, *held_h, *hard_g, *hard_h, *fixed, *rows_F, *qr_V, *qr_vv, *null_basis, *rho, *scratch;
    double *eq_rows, *eq_proj, *eq_r; /* a level's weighted equality rows, their projection on Z, their residuals */
    LevelQP qp;
    void *block;
    int spare; /* the block is SPARE's (returned by work_free), else its own */
} Work;

/* One block kept between solves (a control loop solves the same sizes every step: no allocation a solve), used
   by one solve at a time; a solve that finds it in use (a finalizer solving during an allocation), or that needs
   more than SPARE_MAX, allocates its own. Not zeroed: every buffer but u is written before it is read (work_alloc
   zeroes u). Checked by filling the block with NaN before each solve: the answers to hqp bench's random, feasible,
   missions and team-missions hierarchies were the same bits. */
#define SPARE_MAX ((size_t)1 << 20)
static struct {
    void *block;
    size_t bytes;
    int busy;
} SPARE;

static void *work_block(Work *w, size_t bytes) {
    w->spare = 0;
    if (SPARE.busy || bytes > SPARE_MAX) return malloc(bytes);
    if (SPARE.bytes < bytes) {
        void *grown = malloc(bytes);
        if (!grown) return NULL;
        free(SPARE.block);
        SPARE.block = grown;
        SPARE.bytes = bytes;
    }
    SPARE.busy = w->spare = 1;
    return SPARE.block;
}

static void work_free(Work *w) {
    if (w->spare)
        SPARE.busy = 0;
    else
        free(w->block);
    w->block = NULL;
}

static int work_alloc(Work *w, int n, int m_max, int p_max, int p_total, int hard) {
    int nx = n + p_max;
    int rows = p_max + p_total + hard + n;
    int fixed_rows = m_max + p_max;
    size_t doubles = (size_t)n                      /* u */
                     + 2 * (size_t)n * n            /* Z, Znew */
                     + p_max                        /* Gu */
                     + (size_t)(p_total + 1) * n + p_total + 1 /* held */
                     + (size_t)(hard + 1) * n + hard + 1     /* hard */
                     + (size_t)fixed_rows * n       /* fixed */
                     + (size_t)fixed_rows * n + (size_t)n * n + n /* the rows F, the reflections V, vv */
                     + (size_t)n * n                /* null basis */
                     + nx + 4 * (size_t)n           /* rho, scratch */
                     + 2 * (size_t)m_max * n + m_max /* eq_rows, eq_proj, eq_r */
                     + (size_t)nx * nx + nx         /* P, q */
                     + (size_t)rows * nx            /* R */
                     + 2 * (size_t)(nx + rows)      /* bu, bl */
                     + nx + (nx + rows)             /* x, lam */
                     + (size_t)nx * nx + nx + (size_t)rows * nx + 2 * (size_t)(nx + rows); /* DAQP's copies */
    size_t ints = (size_t)(nx + rows);
    w->block = work_block(w, doubles * sizeof(double) + ints * sizeof(int));
    if (!w->block) return -1;
    double *d = (double *)w->block;
#define TAKE(ptr, count) (ptr) = d; d += (count)
    TAKE(w->u, n);
    TAKE(w->Z, (size_t)n * n);
    TAKE(w->Znew, (size_t)n * n);
    TAKE(w->Gu, p_max);
    TAKE(w->held_g, (size_t)(p_total + 1) * n);
    TAKE(w->held_h, p_total + 1);
    TAKE(w->hard_g, (size_t)(hard + 1) * n);
    TAKE(w->hard_h, hard + 1);
    TAKE(w->fixed, (size_t)fixed_rows * n);
    TAKE(w->rows_F, (size_t)fixed_rows * n);
    TAKE(w->qr_V, (size_t)n * n);
    TAKE(w->qr_vv, n);
    TAKE(w->null_basis, (size_t)n * n);
    TAKE(w->rho, nx);
    TAKE(w->scratch, 4 * (size_t)n);
    TAKE(w->eq_rows, (size_t)m_max * n);
    TAKE(w->eq_proj, (size_t)m_max * n);
    TAKE(w->eq_r, m_max);
    TAKE(w->qp.P, (size_t)nx * nx);
    TAKE(w->qp.q, nx);
    TAKE(w->qp.R, (size_t)rows * nx);
    TAKE(w->qp.bu, nx + rows);
    TAKE(w->qp.bl, nx + rows);
    TAKE(w->qp.x, nx);
    TAKE(w->qp.lam, nx + rows);
    TAKE(w->qp.H_d, (size_t)nx * nx);
    TAKE(w->qp.f_d, nx);
    TAKE(w->qp.A_d, (size_t)rows * nx);
    TAKE(w->qp.bu_d, nx + rows);
    TAKE(w->qp.bl_d, nx + rows);
#undef TAKE
    w->qp.sense = (int *)d;
    memset(w->u, 0, sizeof(double) * n); /* the cascade starts at u = 0 */
    w->n = n;
    w->held_count = 0;
    w->hard_count = hard;
    return 0;
}

/* One level as the caller gave it (borrowed from its buffers). */
typedef struct {
    int m, p;
    double scale; /* the level's row scale (hqp.problem.row_scale): its A, b, G, h are read multiplied by it */
    const double *A, *b, *wa, *G, *h, *wg;
} LevelData;

/* Hierarchy.well_scaled in place of the caller's arrays: each level of scale s != 1 reads s A, s b, s G, s h from
   one new buffer of `total` values (*out; the caller frees it). A power of two: the same bits as numpy's products. */
static int scale_rows(LevelData *data, Py_ssize_t count, int n, size_t total, double **out) {
    double *d = PyMem_Malloc(total * sizeof(double));
    if (!d) return -1;
    *out = d;
    for (Py_ssize_t k = 0; k < count; k++) {
        LevelData *L = &data[k];
        double s = L->scale;
        if (s == 1.0) continue;
        const double *src[4] = {L->A, L->b, L->G, L->h};
        const double **dst[4] = {&L->A, &L->b, &L->G, &L->h};
        size_t len[4] = {(size_t)L->m * n, (size_t)L->m, (size_t)L->p * n, (size_t)L->p};
        for (int a = 0; a < 4; a++) {
            for (size_t i = 0; i < len[a]; i++) d[i] = src[a][i] * s;
            *dst[a] = d;
            d += len[a];
        }
    }
    return 0;
}

/* Unit rows g_j^T (u + Z z) <= h_j appended to the level's QP from row `rows` on; the new count returned. Below the
   first level the sides are moved onto u where u meets them only within the tolerance (z = 0 feasible); at the first
   (u = 0: only hard rows, nothing is held yet) they are as given. A row whose projection on Z vanished cannot move
   any more and is left out (a hard one is read by the final check). */
static int unit_rows(Work *w, const double *G, const double *h, int count, const double *Z, int nz, int ms, int rows,
                     int first) {
    LevelQP *qp = &w->qp;
    int n = w->n, nx = qp->nx;
    double *R = qp->R;
    project_rows(G, count, n, Z, n, nz, R + (size_t)rows * nx, nx); /* all projected, the vanished left out below */
    for (int j = 0, from = rows; j < count; j++) {
        const double *g = G + (size_t)j * n;
        double *row = R + (size_t)(from + j) * nx;
        if (Z && dot(row, row, nz) <= PRUNE * PRUNE) continue;
        double *kept = R + (size_t)rows * nx;
        if (kept != row) memmove(kept, row, sizeof(double) * nz);
        memset(kept + nz, 0, sizeof(double) * (nx - nz));
        double side = h[j] - dot(g, w->u, n);
        qp->bu[ms + rows] = first ? side : (side > 0.0 ? side : 0.0);
        qp->bl[ms + rows] = -INFINITY;
        rows++;
    }
    return rows;
}

/* _LevelQP.__init__ of the Python module: P, q, c, the rows and the box. */
static void build_qp(Work *w, const LevelData *L, const double *Z, int nz, int bounded, const double *lb,
                     const double *ub, double epsilon, int first) {
    int n = w->n, p = L->p;
    LevelQP *qp = &w->qp;
    int nx = nz + p;
    qp->nz = nz;
    qp->nx = nx;
    double *P = qp->P, *q = qp->q, *r = w->eq_r;
    memset(P, 0, sizeof(double) * nx * nx);
    memset(q, 0, sizeof(double) * nx);
    qp->c = 0.0;
    /* the equality rows weighted by sqrt(wa) (hqp.linalg.weighted_equality_rows), r = b - A u */
    int m = L->m;
    const double *rows_A = L->A;
    if (L->wa) {
        for (int j = 0; j < m; j++) {
            double s = sqrt(L->wa[j]);
            for (int i = 0; i < n; i++) w->eq_rows[(size_t)j * n + i] = L->A[(size_t)j * n + i] * s;
        }
        rows_A = w->eq_rows;
    }
    row_dots(rows_A, n, m, w->u, n, r);
    for (int j = 0; j < m; j++) {
        r[j] = (L->wa ? L->b[j] * sqrt(L->wa[j]) : L->b[j]) - r[j];
        qp->c += 0.5 * r[j] * r[j];
    }
    /* their projection M = A Z (A where Z is the identity): P = M^T M (the upper triangle, mirrored below), q = -M^T r */
    const double *M = rows_A;
    size_t ldm = n;
    if (Z) {
        project_rows(rows_A, m, n, Z, n, nz, w->eq_proj, nz);
        M = w->eq_proj;
        ldm = nz;
    }
    gram(M, m, ldm, nz, P, nx);
    for (int i = 0; i < nz; i++) {
        double qi = q[i];
        for (int j = 0; j < m; j++) qi -= M[j * ldm + i] * r[j];
        q[i] = qi;
    }
    for (int i = 0; i < nz; i++)
        for (int k = i + 1; k < nz; k++) P[k * nx + i] = P[i * nx + k];
    for (int i = 0; i < p; i++) P[(nz + i) * nx + nz + i] = L->wg ? L->wg[i] : 1.0;
    for (int i = 0; i < nx; i++) P[i * nx + i] += epsilon;

    int box = bounded && !Z;
    qp->ms = box ? nx : 0;
    int ms = qp->ms, rows = 0;
    double *bu = qp->bu, *bl = qp->bl;
    /* the level's own rows over (z, w): G_k (u + Z z) - w <= h_k */
    project_rows(L->G, p, n, Z, n, nz, qp->R, nx);
    for (int i = 0; i < p; i++) {
        double *row = qp->R + (size_t)rows * nx;
        memset(row + nz, 0, sizeof(double) * p);
        row[nz + i] = -1.0;
        bu[ms + rows] = L->h[i] - w->Gu[i];
        bl[ms + rows] = -INFINITY;
        rows++;
    }
    /* held rows, met at u within the tolerance above, then the hard rows G u <= h (unit rows both) */
    rows = unit_rows(w, w->held_g, w->held_h, w->held_count, Z, nz, ms, rows, first);
    rows = unit_rows(w, w->hard_g, w->hard_h, w->hard_count, Z, nz, ms, rows, first);
    if (box) { /* DAQP's simple bounds on z, the slacks free */
        for (int i = 0; i < n; i++) {
            double v = w->u[i];
            bl[i] = first ? lb[i] : (lb[i] < v ? lb[i] - v : 0.0);
            bu[i] = first ? ub[i] : (ub[i] > v ? ub[i] - v : 0.0);
        }
        for (int i = n; i < nx; i++) {
            bl[i] = -INFINITY;
            bu[i] = INFINITY;
        }
    } else if (bounded) { /* two-sided rows lb - u <= Z z <= ub - u */
        for (int i = 0; i < n; i++) {
            const double *zrow = Z + (size_t)i * nz;
            if (dot(zrow, zrow, nz) > PRUNE * PRUNE) {
                double *row = qp->R + (size_t)rows * nx;
                memset(row, 0, sizeof(double) * nx);
                memcpy(row, zrow, sizeof(double) * nz);
                double v = w->u[i];
                bu[ms + rows] = ub[i] > v ? ub[i] - v : 0.0;
                bl[ms + rows] = lb[i] < v ? lb[i] - v : 0.0;
                rows++;
            }
        }
    }
    qp->rows = rows;
    memset(qp->sense, 0, sizeof(int) * (ms + rows));
}

/* _LevelQP.certified: the certificate's cheap bound holds and every side is met within EXACT. */
static int certified(Work *w, double mu, double gap) {
    LevelQP *qp = &w->qp;
    int nx = qp->nx;
    const double *x = qp->x, *lam = qp->lam;
    double *rho = w->rho;
    double value = qp->c;
    row_dots(qp->P, nx, nx, x, nx, rho); /* P x, then rho = q + P x */
    for (int i = 0; i < nx; i++) {
        double Px = rho[i];
        rho[i] = qp->q[i] + Px;
        value += (0.5 * Px + qp->q[i]) * x[i];
    }
    double violation = 0.0, complementarity = 0.0;
    if (qp->ms) {
        for (int i = 0; i < nx; i++) {
            double v = x[i], z = lam[i], lo = qp->bl[i], hi = qp->bu[i];
            violation = py_max(py_max(violation, v - hi), lo - v);
            if (z != 0.0) {
                rho[i] += z;
                complementarity += z > 0.0 ? z * py_min(hi - v, FAR) : -z * py_min(v - lo, FAR);
            }
        }
        lam += nx;
    }
    double size = 1.0;
    for (int r = 0; r < qp->rows; r++) {
        const double *row = qp->R + (size_t)r * nx;
        double hi = qp->bu[qp->ms + r], lo = qp->bl[qp->ms + r], z = lam[r];
        double v = dot(row, x, nx);
        violation = py_max(py_max(violation, v - hi), lo - v);
        size = py_max(py_max(size, 1.0 + (hi < INFINITY ? fabs(hi) : 0.0)), 1.0 + (lo > -INFINITY ? fabs(lo) : 0.0));
        if (z < 0.0 && lo == -INFINITY) z = 0.0; /* a one-sided row: a negative multiplier only loosens the bound */
        if (z != 0.0) {
            for (int j = 0; j < nx; j++) rho[j] += z * row[j];
            complementarity += z > 0.0 ? z * py_min(hi - v, FAR) : -z * py_min(v - lo, FAR);
        }
    }
    if (!(violation <= EXACT * size)) return 0; /* NaN too */
    double bound = complementarity + dot(rho, rho, nx) / (2.0 * mu);
    return bound <= gap * (1.0 + fabs(value));
}

/* The null space of F (r x c, row-major; overwritten) by Householder QR with column pivoting of F^T (LAPACK's
   dgeqp3, by hand at this size): the columns of F^T are F's rows, each contiguous. At step j the row of largest
   trailing norm is pivoted in, and a reflection H_j = I - 2 v_j v_j^T / |v_j|^2 maps its trailing part onto e_j;
   the rank is the number of pivots above rcond * max(1, the first pivot) (the rows are unit rows projected on an
   orthonormal Z: their norms are at most 1, the scale of hqp.linalg.null_space's rank test). F^T = Q R with
   Q = H_0 ... H_{rank-1}, so Q's last c - rank columns are an orthonormal basis of N(F). V (rank x c) gets the
   reflections' vectors, vv their squared norms; the rank is returned. O(c r^2) work. */
static int householder_qrcp(double *F, int r, int c, double rcond, double *V, double *vv) {
    int rank = 0;
    double ref = 1.0;
    for (int j = 0; j < r && j < c; j++) {
        int best = j;
        double top = -1.0;
        for (int i = j; i < r; i++) { /* the pivot: the largest trailing norm */
            const double *f = F + (size_t)i * c;
            double norm = 0.0;
            for (int l = j; l < c; l++) norm += f[l] * f[l];
            if (norm > top) {
                top = norm;
                best = i;
            }
        }
        if (best != j)
            for (int l = 0; l < c; l++) {
                double t = F[(size_t)j * c + l];
                F[(size_t)j * c + l] = F[(size_t)best * c + l];
                F[(size_t)best * c + l] = t;
            }
        double normx = sqrt(top);
        if (j == 0) ref = py_max(1.0, normx);
        if (!(normx > rcond * ref)) break; /* the rest is round-off: rank j */
        double *f = F + (size_t)j * c, *v = V + (size_t)j * c;
        double alpha = f[j] >= 0.0 ? -normx : normx;
        for (int l = 0; l < j; l++) v[l] = 0.0;
        for (int l = j; l < c; l++) v[l] = f[l];
        v[j] -= alpha;
        double squared = 0.0;
        for (int l = j; l < c; l++) squared += v[l] * v[l];
        vv[j] = squared;
        for (int i = j + 1; i < r; i += 4) /* the other rows' trailing parts reflected, four at a time */
            reflect(v, squared, j, c, F + (size_t)i * c, c, r - i < 4 ? r - i : 4);
        rank = j + 1;
    }
    return rank;
}

/* Znew = Z Q[:, rank:] (n x k, k = c - rank; Z n x c, or the identity): each row of Z reflected by H_0, ...,
   H_{rank-1} in turn and its first rank entries dropped, four rows at a time. O(n c rank), not the O(n c k) of
   forming the basis and multiplying (k is most of c: a level fixes few directions). y: 4 c values of room. */
static void reflect_rows(const double *Z, int n, int c, int rank, const double *V, const double *vv, double *Znew,
                         double *y) {
    int k = c - rank;
    for (int i = 0; i < n; i += 4) {
        int R = n - i < 4 ? n - i : 4;
        for (int a = 0; a < R; a++) {
            double *ya = y + (size_t)a * c;
            if (Z) {
                memcpy(ya, Z + (size_t)(i + a) * c, sizeof(double) * c);
            } else {
                for (int l = 0; l < c; l++) ya[l] = l == i + a ? 1.0 : 0.0;
            }
        }
        for (int j = 0; j < rank; j++) reflect(V + (size_t)j * c, vv[j], j, c, y, c, R);
        for (int a = 0; a < R; a++) memcpy(Znew + (size_t)(i + a) * k, y + (size_t)a * c + rank, sizeof(double) * k);
    }
}

/* _fixed: Z times the null space of the unit rows (count x n) projected on Z (hqp.linalg.null_space with
   scale 1). Writes w->Z (and *nz); *identity cleared when Z is made. Returns -1 on a NaN. */
static int fix_rows(Work *w, int count, int *identity, int *nz, double rcond) {
    int n = w->n, c = *identity ? n : *nz;
    double *F = w->rows_F;
    int r = 0;
    for (int j = 0; j < count; j++) { /* the rows made unit rows in place, those of norm 0 left out */
        const double *row = w->fixed + (size_t)j * n;
        double norm = sqrt(dot(row, row, n));
        if (norm == 0.0) continue; /* a row of norm 0 (weight 0) fixes nothing; NaN kept */
        double *unit = w->fixed + (size_t)r * n;
        for (int i = 0; i < n; i++) unit[i] = row[i] / norm;
        r++;
    }
    if (!r) return 0;
    project_rows(w->fixed, r, n, *identity ? NULL : w->Z, n, c, F, c);
    for (int i = 0; i < r * c; i++)
        if (!isfinite(F[i])) return -1;
    int k; /* the null space's dimension */
    if (r == 1 && c == 2) { /* the plane: the perpendicular, N = (-f1, f0) / |f| */
        double norm = sqrt(dot(F, F, c));
        if (!(norm > rcond * py_max(norm, 1.0))) return 0; /* rank 0: Z unchanged */
        double *N = w->null_basis;
        N[0] = -F[1] / norm;
        N[1] = F[0] / norm;
        k = 1;
        if (*identity) {
            memcpy(w->Z, N, sizeof(double) * n);
        } else {
            for (int i = 0; i < n; i++) w->Znew[i] = w->Z[i * c] * N[0] + w->Z[i * c + 1] * N[1];
            memcpy(w->Z, w->Znew, sizeof(double) * n);
        }
    } else {
        int rank = householder_qrcp(F, r, c, rcond, w->qr_V, w->qr_vv);
        if (!rank) return 0; /* nothing fixed above round-off: Z unchanged */
        k = c - rank;
        reflect_rows(*identity ? NULL : w->Z, n, c, rank, w->qr_V, w->qr_vv, w->Znew, w->scratch);
        memcpy(w->Z, w->Znew, sizeof(double) * n * k);
    }
    *identity = 0;
    *nz = k;
    return 0;
}

/* _hold: what the level fixes for the levels below (a smaller Z) and the rows it met (held as unit rows). */
static int hold(Work *w, const LevelData *L, int *identity, int *nz, double tolerance, double rcond) {
    int n = w->n, count = 0;
    for (int j = 0; j < L->m; j++) { /* the weighted equality rows */
        double s = L->wa ? sqrt(L->wa[j]) : 1.0;
        for (int i = 0; i < n; i++) w->fixed[(size_t)count * n + i] = L->A[(size_t)j * n + i] * s;
        count++;
    }
    for (int j = 0; j < L->p; j++) {
        if (L->wg && !(L->wg[j] > 0.0)) continue; /* weight 0: the row is off */
        const double *g = L->G + (size_t)j * n;
        double v = dot(g, w->u, n) - L->h[j];
        if (v > VIOLATED * tolerance * (1.0 + fabs(L->h[j]))) { /* violated: fixed, as an equality */
            memcpy(w->fixed + (size_t)count * n, g, sizeof(double) * n);
            count++;
        } else {
            double norm = sqrt(dot(g, g, n));
            if (norm == 0.0) norm = 1.0;
            double *unit = w->held_g + (size_t)w->held_count * n;
            for (int i = 0; i < n; i++) unit[i] = g[i] / norm;
            w->held_h[w->held_count] = (L->h[j] + (v > 0.0 ? v : 0.0)) / norm;
            w->held_count++;
        }
    }
    return count ? fix_rows(w, count, identity, nz, rcond) : 0;
}

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* ---- the Python interface ---- */

static const char *CAPSULE = "hqp._small_cascade.settings";

static void free_settings(PyObject *capsule) { free(PyCapsule_GetPointer(capsule, CAPSULE)); }

#define DOUBLE_SETTING(name) {#name, offsetof(DAQPSettings, name), 1}
#define INT_SETTING(name) {#name, offsetof(DAQPSettings, name), 0}
static const struct {
    const char *name;
    size_t offset;
    int is_double;
} SETTINGS[] = {
    DOUBLE_SETTING(primal_tol), DOUBLE_SETTING(dual_tol),     DOUBLE_SETTING(zero_tol),
    DOUBLE_SETTING(pivot_tol),  DOUBLE_SETTING(progress_tol), INT_SETTING(cycle_tol),
    INT_SETTING(iter_limit),    DOUBLE_SETTING(fval_bound),   DOUBLE_SETTING(eps_prox),
    DOUBLE_SETTING(eta_prox),   DOUBLE_SETTING(rho_soft),     DOUBLE_SETTING(rel_subopt),
    DOUBLE_SETTING(abs_subopt), DOUBLE_SETTING(sing_tol),     DOUBLE_SETTING(refactor_tol),
    DOUBLE_SETTING(time_limit), DOUBLE_SETTING(w_soft),       INT_SETTING(eq_reduction),
    INT_SETTING(presolve),
};

/* settings(dict) -> capsule: DAQP's defaults (daqp_default_settings, as daqp.solve's) with the dict's keys. */
static PyObject *py_settings(PyObject *self, PyObject *arg) {
    if (!PyDict_Check(arg)) {
        PyErr_SetString(PyExc_TypeError, "settings: a dict of DAQP settings");
        return NULL;
    }
    DAQPSettings *s = malloc(sizeof(DAQPSettings));
    if (!s) return PyErr_NoMemory();
    daqp_default_settings(s);
    PyObject *key, *value;
    Py_ssize_t pos = 0;
    while (PyDict_Next(arg, &pos, &key, &value)) {
        const char *name = PyUnicode_Check(key) ? PyUnicode_AsUTF8(key) : NULL;
        size_t i = 0, count = sizeof(SETTINGS) / sizeof(SETTINGS[0]);
        while (name && i < count && strcmp(SETTINGS[i].name, name)) i++;
        if (!name || i == count) {
            free(s);
            PyErr_Format(PyExc_KeyError, "not a DAQP setting the compiled cascade knows: %R", key);
            return NULL;
        }
        char *field = (char *)s + SETTINGS[i].offset;
        if (SETTINGS[i].is_double) {
            double v = PyFloat_AsDouble(value);
            if (v == -1.0 && PyErr_Occurred()) goto bad;
            *(double *)field = v;
        } else {
            long v = PyLong_AsLong(value);
            if (v == -1 && PyErr_Occurred()) goto bad;
            *(int *)field = (int)v;
        }
    }
    return PyCapsule_New(s, CAPSULE, free_settings);
bad:
    free(s);
    return NULL;
}

/* An ndarray of `count` float64 values (count < 0: any), C-contiguous, aligned, in native byte order, writable
   when asked: its data; else NULL with a ValueError (solve_compiled_cascade then reads the levels another way). */
static double *take(PyObject *obj, Py_ssize_t count, int writable, const char *what) {
    PyArrayObject *a = (PyArrayObject *)obj;
    if (!PyArray_Check(obj) || PyArray_TYPE(a) != NPY_DOUBLE || !PyArray_ISCARRAY_RO(a) ||
        (writable && !PyArray_ISWRITEABLE(a)) || (count >= 0 && PyArray_SIZE(a) != count)) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd float64 values, C-contiguous", what, count);
        return NULL;
    }
    return PyArray_DATA(a);
}

#define MAX_INPUTS 4096 /* a bound on what one call allocates (the Python caller takes far fewer: COMPILED_UP_TO) */

/* A hierarchy as the cascade reads it, borrowed from the caller's buffers. */
typedef struct {
    int n, bounded, hard;
    Py_ssize_t count;
    const double *lb, *ub, *G0, *h0; /* the box (or none), the hard rows G0 u <= h0 (hard of them) */
    LevelData *data;                 /* count levels */
} Hier;

/* One level's QP (w->qp as built) given to DAQP with `settings`, on copies (DAQP may scale or factor what it is
   given in place; the certificate reads the originals); res->x, res->lam are the QP's. The seconds it took. */
static double daqp_level(LevelQP *qp, const DAQPSettings *settings, DAQPResult *res) {
    int m_all = qp->ms + qp->rows;
    memcpy(qp->H_d, qp->P, sizeof(double) * qp->nx * qp->nx);
    memcpy(qp->f_d, qp->q, sizeof(double) * qp->nx);
    memcpy(qp->A_d, qp->R, sizeof(double) * qp->rows * qp->nx);
    memcpy(qp->bu_d, qp->bu, sizeof(double) * m_all);
    memcpy(qp->bl_d, qp->bl, sizeof(double) * m_all);
    memset(qp->sense, 0, sizeof(int) * m_all);
    DAQPProblem problem = {0};
    problem.n = qp->nx;
    problem.m = m_all;
    problem.ms = qp->ms;
    problem.H = qp->H_d;
    problem.f = qp->f_d;
    problem.A = qp->rows ? qp->A_d : NULL;
    problem.bupper = m_all ? qp->bu_d : NULL;
    problem.blower = m_all ? qp->bl_d : NULL;
    problem.sense = m_all ? qp->sense : NULL;
    memset(res, 0, sizeof(*res));
    res->x = qp->x;
    res->lam = m_all ? qp->lam : NULL;
    double t0 = now();
    daqp_quadprog(res, &problem, (DAQPSettings *)settings);
    return now() - t0;
}

/* What is wrong with a level's answer as DAQP gave it (res, on w->qp): 0 nothing, DAQP's exit flag where it did
   not find the point (not 1, 4), else NOT_CERTIFIED (the certificate's bound above the gap, or a side not met). */
static int level_miss(Work *w, const DAQPResult *res, double epsilon, double gap) {
    if (res->exitflag != 1 && res->exitflag != DAQP_EXIT_INEXACT) return res->exitflag;
    return certified(w, epsilon, gap) ? 0 : NOT_CERTIFIED;
}

/* A level_miss in words. */
static void describe(int miss, char *out, size_t size) {
    if (miss == NOT_CERTIFIED)
        snprintf(out, size, "its point not certified");
    else
        snprintf(out, size, "DAQP's exit flag %d", miss);
}

/* Why level k was declined (a new str): its miss as DAQP gave it, and again (its miss with the retry settings;
   0: not asked). */
static PyObject *miss_reason(Py_ssize_t k, int miss, int again) {
    char first[48], second[48];
    describe(miss, first, sizeof(first));
    if (!again)
        return PyUnicode_FromFormat(miss == NOT_CERTIFIED ? "level %zd: %s as DAQP gave it" : "level %zd: %s", k, first);
    describe(again, second, sizeof(second));
    return PyUnicode_FromFormat("level %zd: %s, and %s with its retry settings", k, first, second);
}

/* The cascade over H: u written to out, a code a level to used. 0: solved; 1: declined, *reason says why (a new
   str); -1: a Python error (memory). */
static int cascade(const Hier *H, const DAQPSettings *settings, const DAQPSettings *retry, double tolerance,
                   double gap, double epsilon, double rcond, double *out, unsigned char *used,
                   signed char *first_flags, double *solve_time_out, int *iterations_out, PyObject **reason) {
    int n = H->n, bounded = H->bounded, hard = H->hard;
    Py_ssize_t count = H->count;
    const double *lb = H->lb, *ub = H->ub;
    int m_max = 0, p_max = 0, p_total = 0;
    for (Py_ssize_t k = 0; k < count; k++) {
        m_max = H->data[k].m > m_max ? H->data[k].m : m_max;
        p_max = H->data[k].p > p_max ? H->data[k].p : p_max;
        p_total += H->data[k].p;
    }
    Work w = {0};
    if (work_alloc(&w, n, m_max, p_max, p_total, hard) < 0) {
        PyErr_NoMemory();
        return -1;
    }
    for (int j = 0; j < hard; j++) { /* unit rows (hqp.methods.cascade._unit_rows: a zero row kept as it is) */
        const double *g = H->G0 + (size_t)j * n;
        double norm = sqrt(dot(g, g, n));
        if (norm == 0.0) norm = 1.0;
        for (int i = 0; i < n; i++) w.hard_g[(size_t)j * n + i] = g[i] / norm;
        w.hard_h[j] = H->h0[j] / norm;
    }

    int identity = 1, nz = n, declined = 0, iterations = 0;
    double solve_time = 0.0;
    memset(used, 0, (size_t)count);
    memset(first_flags, 0, (size_t)count);
    for (Py_ssize_t k = 0; k < count && !declined; k++) {
        const LevelData *L = &H->data[k];
        if (!identity && nz == 0) break; /* no freedom left: the levels below cannot move u */
        int met = !L->m && L->p;
        row_dots(L->G, n, L->p, w.u, n, w.Gu);
        for (int i = 0; i < L->p; i++) {
            int on = !L->wg || L->wg[i] > 0.0;
            if (on && !(w.Gu[i] <= L->h[i])) met = 0;
        }
        if (met && k == 0) { /* u = 0 must meet the bounds and the hard rows too */
            for (int i = 0; bounded && i < n; i++)
                if (!(lb[i] <= 0.0 && 0.0 <= ub[i])) met = 0;
            for (int j = 0; j < hard; j++)
                if (!(w.hard_h[j] >= 0.0)) met = 0;
        }
        if (met) { /* every row met where the level starts: its QP's optimum is x = 0 */
            used[k] = MET_AT_START;
        } else {
            const double *Z = identity ? NULL : w.Z;
            build_qp(&w, L, Z, nz, bounded, lb, ub, epsilon, k == 0);
            LevelQP *qp = &w.qp;
            DAQPResult res = {0};
            solve_time += daqp_level(qp, settings, &res);
            iterations += res.iter;
            int miss = level_miss(&w, &res, epsilon, gap);
            if (miss && retry) {
                /* hqp.methods.attempts' next attempt: the same QP with DAQP's retry settings (its proximal
                   iterations, for the nearly singular Hessians it calls infeasible or answers inexactly), recorded */
                first_flags[k] = (signed char)miss;
                solve_time += daqp_level(qp, retry, &res);
                iterations += res.iter;
                int again = level_miss(&w, &res, epsilon, gap);
                if (again) {
                    *reason = miss_reason(k, miss, again);
                    declined = 1;
                    break;
                }
            } else if (miss) {
                *reason = miss_reason(k, miss, 0);
                declined = 1;
                break;
            }
            if (Z) {
                row_dots(Z, nz, n, qp->x, nz, w.scratch);
                for (int i = 0; i < n; i++) w.u[i] += w.scratch[i];
            } else {
                for (int i = 0; i < n; i++) w.u[i] += qp->x[i];
            }
            used[k] = SOLVED;
        }
        if (k < count - 1 && hold(&w, L, &identity, &nz, tolerance, rcond) < 0) {
            *reason = PyUnicode_FromFormat("level %zd: the null space of its rows not found (a NaN)", k);
            declined = 1;
        }
    }
    if (!declined) {
        double total = 0.0, worst = 0.0;
        for (int i = 0; i < n; i++) total += w.u[i];
        if (!isfinite(total)) {
            *reason = PyUnicode_FromString("u not finite");
            declined = 1;
        }
        for (int i = 0; bounded && i < n; i++) worst = py_max(worst, py_max(lb[i] - w.u[i], w.u[i] - ub[i]));
        for (int j = 0; j < hard; j++) worst = py_max(worst, dot(w.hard_g + (size_t)j * n, w.u, n) - w.hard_h[j]);
        /* the bounds and hard rows at the end: the general cascade's check (hqp.methods.cascade._check_hard) names it */
        if (!declined && !(worst <= tolerance)) {
            *reason = PyUnicode_FromString("the bounds or hard rows not met at the end");
            declined = 1;
        }
    }
    if (!declined) memcpy(out, w.u, sizeof(double) * n);
    work_free(&w);
    *solve_time_out = solve_time;
    *iterations_out = iterations;
    if (declined) return *reason ? 1 : -1;
    return 0;
}

/* The per-call state of both entries: the levels, their codes, and the arrays solve_levels read (references held
   to the end of the call: no finalizer an allocation runs can free one). Up to INLINE levels in the struct itself
   (on the stack: nothing allocated a call), more in one block. */
#define INLINE 16
typedef struct {
    LevelData *data;
    unsigned char *used;
    signed char *flags; /* DAQP's first exit flag a level, where its retry settings were asked (else 0) */
    PyObject **held;
    int taken;
    double *scaled; /* the rows of the levels whose scale is not 1, multiplied by it */
    void *block;    /* data, held, used: where INLINE levels are too few */
    LevelData data_in[INLINE + 1];
    PyObject *held_in[5 * INLINE];
    unsigned char used_in[2 * (INLINE + 1)];
} Call;

/* The state of a call over `count` levels that holds up to `held` arrays. */
static int call_open(Call *c, Py_ssize_t count, Py_ssize_t held) {
    c->taken = 0;
    c->scaled = NULL;
    c->block = NULL;
    size_t levels = (size_t)count + 1;
    if (count <= INLINE && held <= 5 * INLINE) {
        c->data = c->data_in;
        c->held = c->held_in;
        c->used = c->used_in;
    } else {
        c->block = PyMem_Malloc(levels * sizeof(LevelData) + (size_t)held * sizeof(PyObject *) + 2 * levels);
        if (!c->block) {
            PyErr_NoMemory();
            return -1;
        }
        c->data = c->block;
        c->held = (PyObject **)(c->data + levels);
        c->used = (unsigned char *)(c->held + held);
    }
    memset(c->data, 0, levels * sizeof(LevelData));
    memset(c->used, 0, 2 * levels); /* the codes, then the flags */
    c->flags = (signed char *)c->used + levels;
    return 0;
}

static void call_close(Call *c) {
    for (int i = 0; i < c->taken; i++) Py_DECREF(c->held[i]);
    PyMem_Free(c->block);
    PyMem_Free(c->scaled);
}

/* The scaled copies of the levels whose scale is not 1 (scale_rows), sized from their rows. */
static int scale_levels(Call *c, Py_ssize_t count, int n) {
    size_t total = 0;
    for (Py_ssize_t k = 0; k < count; k++)
        if (c->data[k].scale != 1.0) total += (size_t)(c->data[k].m + c->data[k].p) * (n + 1);
    if (total && scale_rows(c->data, count, n, total, &c->scaled) < 0) {
        PyErr_NoMemory();
        return -1;
    }
    return 0;
}

/* A solver's setup (hqp.methods.compiled_cascade.Setup: settings, retry, tolerance, gap, epsilon, rcond), read. */
typedef struct {
    const DAQPSettings *settings, *retry; /* retry NULL: a level DAQP misses declines at once (recover=False) */
    double tolerance, gap, epsilon, rcond;
    PyObject *reply; /* compiled_cascade.Reply (borrowed from the setup), or NULL: the answer tuple */
} Setup;

static int read_setup(PyObject *obj, Setup *s) {
    /* item by item, not PyArg_ParseTuple (a format string parsed every solve); compiled_setup makes the floats */
    if (!PyTuple_Check(obj) || PyTuple_GET_SIZE(obj) != 7) {
        PyErr_SetString(PyExc_TypeError, "setup: a compiled_cascade.Setup");
        return -1;
    }
    double *values[4] = {&s->tolerance, &s->gap, &s->epsilon, &s->rcond};
    for (int i = 0; i < 4; i++) {
        PyObject *item = PyTuple_GET_ITEM(obj, 2 + i);
        if (!PyFloat_CheckExact(item)) {
            PyErr_SetString(PyExc_TypeError, "setup: tolerance, gap, epsilon and rcond floats");
            return -1;
        }
        *values[i] = PyFloat_AS_DOUBLE(item);
    }
    PyObject *retry = PyTuple_GET_ITEM(obj, 1);
    if (!(s->settings = PyCapsule_GetPointer(PyTuple_GET_ITEM(obj, 0), CAPSULE))) return -1;
    s->retry = NULL;
    if (retry != Py_None && !(s->retry = PyCapsule_GetPointer(retry, CAPSULE))) return -1;
    PyObject *reply = PyTuple_GET_ITEM(obj, 6);
    s->reply = NULL;
    if (reply != Py_None) {
        if (!PyTuple_Check(reply) || PyTuple_GET_SIZE(reply) != 4 || !PyType_Check(PyTuple_GET_ITEM(reply, 0)) ||
            !PyDict_Check(PyTuple_GET_ITEM(reply, 1)) || !PyTuple_Check(PyTuple_GET_ITEM(reply, 2)) ||
            PyTuple_GET_SIZE(PyTuple_GET_ITEM(reply, 2)) <= SOLVED || !PyCallable_Check(PyTuple_GET_ITEM(reply, 3))) {
            PyErr_SetString(PyExc_TypeError, "setup: reply a compiled_cascade.Reply (type, dict, labels, callable)");
            return -1;
        }
        s->reply = reply;
    }
    return 0;
}

static PyObject *FIELDS[7]; /* "u", "inputs", "optimised", "level_solvers", "iterations", "solve_time", "recovered" */

/* compiled_cascade.Reply's Solution (a new reference, or NULL with an error): made as the Python path makes one
   (a new object of the type, no __init__), its __dict__ the reply's fields with this answer's values. */
static PyObject *solution(PyObject *reply, PyObject *u, PyObject *levels, const unsigned char *used, Py_ssize_t count,
                          double solve_time, int iterations, PyObject *retried) {
    PyTypeObject *type = (PyTypeObject *)PyTuple_GET_ITEM(reply, 0);
    PyObject *labels = PyTuple_GET_ITEM(reply, 2);
    PyObject *sol = PyType_GenericNew(type, NULL, NULL);
    /* a copy of the reply's fields, which hold every key set here but "recovered" (a value replaced, no key added:
       the copy is made at its size) */
    PyObject *fields = sol ? PyDict_Copy(PyTuple_GET_ITEM(reply, 1)) : NULL;
    PyObject *names = PyTuple_New(count), *optimised = PyList_New(count);
    PyObject *seconds = PyFloat_FromDouble(solve_time), *total = PyLong_FromLong(iterations);
    int ok = fields && names && optimised && seconds && total;
    for (Py_ssize_t k = 0; ok && k < count; k++) {
        PyObject *name = PyTuple_GET_ITEM(labels, used[k]); /* a code is at most SOLVED: read_setup checked the size */
        PyTuple_SET_ITEM(names, k, Py_NewRef(name));
        PyList_SET_ITEM(optimised, k, PyBool_FromLong(name != Py_None));
    }
    PyObject *values[6] = {u, levels, optimised, names, total, seconds};
    for (int i = 0; ok && i < 6; i++) ok = PyDict_SetItem(fields, FIELDS[i], values[i]) == 0;
    if (ok && retried != Py_None) {
        PyObject *records = PyObject_CallFunctionObjArgs(PyTuple_GET_ITEM(reply, 3), retried, levels, NULL);
        ok = records && PyDict_SetItem(fields, FIELDS[6], records) == 0;
        Py_XDECREF(records);
    }
    ok = ok && PyObject_GenericSetDict(sol, fields, NULL) == 0;
    Py_XDECREF(fields);
    Py_XDECREF(names);
    Py_XDECREF(optimised);
    Py_XDECREF(seconds);
    Py_XDECREF(total);
    if (!ok) Py_CLEAR(sol);
    return sol;
}

/* The cascade's answer as the entries return it: (codes, solve_time, iterations, retried), retried the (level,
   DAQP's first exit flag) of each level its retry settings answered (None: none), with u first where u is given
   (out its data); where u is given and the setup has a reply, the Solution (solution()); or the reason it
   declined. */
static PyObject *answer(const Hier *H, const Setup *s, double *out, Call *c, PyObject *u, PyObject *levels) {
    PyObject *reason = NULL;
    double solve_time = 0.0;
    int iterations = 0;
    int status = cascade(H, s->settings, s->retry, s->tolerance, s->gap, s->epsilon, s->rcond, out, c->used, c->flags,
                         &solve_time, &iterations, &reason);
    if (status < 0) return NULL;
    if (status > 0) return reason;
    PyObject *retried = Py_NewRef(Py_None); /* a list only where a level was retried (rare: no list a solve) */
    for (Py_ssize_t k = 0; retried && k < H->count; k++) {
        if (!c->flags[k]) continue;
        if (retried == Py_None) {
            Py_DECREF(retried);
            if (!(retried = PyList_New(0))) break;
        }
        PyObject *pair = Py_BuildValue("(ni)", k, (int)c->flags[k]);
        if (!pair || PyList_Append(retried, pair) < 0) Py_CLEAR(retried);
        Py_XDECREF(pair);
    }
    if (retried && u && s->reply) {
        PyObject *sol = solution(s->reply, u, levels, c->used, H->count, solve_time, iterations, retried);
        Py_DECREF(retried);
        return sol;
    }
    PyObject *codes = PyBytes_FromStringAndSize((const char *)c->used, H->count);
    PyObject *seconds = PyFloat_FromDouble(solve_time), *count = PyLong_FromLong(iterations);
    PyObject *said = codes && seconds && count && retried ? PyTuple_New(u ? 5 : 4) : NULL;
    if (!said) {
        Py_XDECREF(codes);
        Py_XDECREF(seconds);
        Py_XDECREF(count);
        Py_XDECREF(retried);
        return NULL;
    }
    int i = 0; /* the tuple takes the references */
    if (u) PyTuple_SET_ITEM(said, i++, Py_NewRef(u));
    PyTuple_SET_ITEM(said, i++, codes);
    PyTuple_SET_ITEM(said, i++, seconds);
    PyTuple_SET_ITEM(said, i++, count);
    PyTuple_SET_ITEM(said, i, retried);
    return said;
}

/* solve(out, lb, ub, G, h, levels, scales, setup): the hierarchy as solve_compiled_cascade's view gives it (the
   header's comment); (codes, solve_time, iterations, retried), or the reason it declined. */
static PyObject *py_solve(PyObject *self, PyObject *args) {
    PyObject *out_obj, *lb_obj, *ub_obj, *G0_obj, *h0_obj, *levels, *scales, *setup_obj;
    Setup setup;
    if (!PyArg_ParseTuple(args, "OOOOOO!OO", &out_obj, &lb_obj, &ub_obj, &G0_obj, &h0_obj, &PyTuple_Type, &levels,
                          &scales, &setup_obj) ||
        read_setup(setup_obj, &setup) < 0)
        return NULL;
    Py_ssize_t count = PyTuple_GET_SIZE(levels);
    Call c;
    PyObject *result = NULL;
    Hier H = {0};
    if (call_open(&c, count, 0) < 0) goto done;
    if (scales != Py_None && (!PyTuple_Check(scales) || PyTuple_GET_SIZE(scales) != count)) {
        PyErr_SetString(PyExc_TypeError, "scales: None or a float a level");
        goto done;
    }
    double *out = take(out_obj, -1, 1, "out");
    if (!out) goto done;
    int n = (int)PyArray_SIZE((PyArrayObject *)out_obj);
    if (n < 1 || n > MAX_INPUTS) {
        PyErr_Format(PyExc_ValueError, "out: 1 to %d inputs, got %d", MAX_INPUTS, n);
        goto done;
    }
    H.n = n;
    H.count = count;
    H.data = c.data;
    H.bounded = lb_obj != Py_None;
    if (H.bounded) {
        if (!(H.lb = take(lb_obj, n, 0, "lb")) || !(H.ub = take(ub_obj, n, 0, "ub"))) goto done;
    }
    if (G0_obj != Py_None) {
        if (!(H.h0 = take(h0_obj, -1, 0, "h"))) goto done;
        H.hard = (int)PyArray_SIZE((PyArrayObject *)h0_obj);
        if (!(H.G0 = take(G0_obj, (Py_ssize_t)H.hard * n, 0, "G"))) goto done;
        if (H.hard > MAX_INPUTS) {
            PyErr_Format(PyExc_ValueError, "G: at most %d hard rows", MAX_INPUTS);
            goto done;
        }
    }
    for (Py_ssize_t k = 0; k < count; k++) {
        PyObject *level = PyTuple_GET_ITEM(levels, k);
        if (!PyTuple_Check(level) || PyTuple_GET_SIZE(level) != 6) {
            PyErr_SetString(PyExc_TypeError, "levels: tuples (A, b, wa, G, h, wg)");
            goto done;
        }
        LevelData *L = &c.data[k];
        const double **slot[6] = {&L->A, &L->b, &L->wa, &L->G, &L->h, &L->wg};
        static const char *names[6] = {"A", "b", "wa", "G", "h", "wg"};
        Py_ssize_t len[6] = {0};
        for (int i = 0; i < 6; i++) {
            PyObject *item = PyTuple_GET_ITEM(level, i);
            if (item == Py_None && (i == 2 || i == 5)) continue;
            if (!(*slot[i] = take(item, -1, 0, names[i]))) goto done;
            len[i] = PyArray_SIZE((PyArrayObject *)item);
        }
        L->m = (int)(len[0] / n);
        L->p = (int)(len[3] / n);
        /* every array its level's size (a level made by Level.from_arrays is its caller's promise): read no further */
        if (len[0] != (Py_ssize_t)L->m * n || len[1] != L->m || (L->wa && len[2] != L->m) ||
            len[3] != (Py_ssize_t)L->p * n || len[4] != L->p || (L->wg && len[5] != L->p)) {
            PyErr_Format(PyExc_ValueError, "level %zd: its arrays' sizes do not match (m = %d, p = %d, n = %d)", k,
                         L->m, L->p, n);
            goto done;
        }
        if (L->m > MAX_INPUTS || L->p > MAX_INPUTS) {
            PyErr_Format(PyExc_ValueError, "level %zd: at most %d rows of each kind", k, MAX_INPUTS);
            goto done;
        }
        L->scale = 1.0;
        if (scales != Py_None) {
            L->scale = PyFloat_AsDouble(PyTuple_GET_ITEM(scales, k));
            if (L->scale == -1.0 && PyErr_Occurred()) goto done;
            if (!(L->scale > 0.0) || !isfinite(L->scale)) {
                PyErr_Format(PyExc_ValueError, "level %zd: its scale must be finite and > 0", k);
                goto done;
            }
        }
    }
    if (scale_levels(&c, count, n) < 0) goto done;
    result = answer(&H, &setup, out, &c, NULL, NULL);
done:
    call_close(&c);
    return result;
}

/* solve_levels's reading of its arguments: 1 read, 0 not one it takes (the Python path then checks and solves the
   hierarchy, and says what is wrong with it), -1 a Python error. */
#define NOT_MINE 0

static PyObject *NAMES[5]; /* "A", "b", "G", "h", "row_weights", interned at import */

/* An array the entry reads in place: a numpy.ndarray (no subclass: a masked array's data is without its mask),
   float64 in native byte order, C-contiguous and aligned, of `ndim` dimensions: its shape and data; else NOT_MINE. */
static int borrow(PyObject *obj, int ndim, npy_intp *shape, const double **data) {
    if (!PyArray_CheckExact(obj)) return NOT_MINE;
    PyArrayObject *a = (PyArrayObject *)obj;
    if (PyArray_NDIM(a) != ndim || PyArray_TYPE(a) != NPY_DOUBLE || !PyArray_ISCARRAY_RO(a)) return NOT_MINE;
    for (int i = 0; i < ndim; i++) shape[i] = PyArray_DIM(a, i);
    *data = PyArray_DATA(a);
    return 1;
}

/* Whether every one of `count` values is finite. */
static int all_finite(const double *x, Py_ssize_t count) {
    for (Py_ssize_t i = 0; i < count; i++)
        if (!isfinite(x[i])) return 0;
    return 1;
}

/* A level's row scale (hqp.problem.row_scale) from its largest |entry|, each equality row's times the square root
   of its weight (Level.row_size; the entries finite): 2^-e, 2^e about that entry, where it is outside [0.25, 4];
   else 1. */
static double level_scale(const LevelData *L, int n) {
    double top = 0.0;
    for (int j = 0; j < L->m; j++) {
        double big = 0.0;
        for (int i = 0; i < n; i++) big = py_max(big, fabs(L->A[(size_t)j * n + i]));
        top = py_max(top, L->wa ? big * sqrt(L->wa[j]) : big);
    }
    for (size_t i = 0; i < (size_t)L->p * n; i++) top = py_max(top, fabs(L->G[i]));
    if (top == 0.0 || (0.25 <= top && top <= 4.0)) return 1.0;
    int e;
    frexp(top, &e);
    return ldexp(1.0, -e);
}

/* One level (a Level of exactly level_type) read in place into L; its rows' count checked against at_most. Its
   arrays are held in c (call_close lets them go). */
static int read_level(PyObject *level, PyObject *level_type, Call *c, LevelData *L, int *n, int at_most) {
    if ((PyObject *)Py_TYPE(level) != level_type) return NOT_MINE;
    /* its fields from its __dict__ (a dataclass's, which its __init__ fills): a fifth of what PyObject_GetAttr
       costs, which looks for a descriptor on the type first */
    PyObject *fields = PyObject_GenericGetDict(level, NULL);
    if (!fields) return -1;
    PyObject **values = c->held + c->taken;
    for (int i = 0; i < 5; i++) {
        values[i] = PyDict_GetItemWithError(fields, NAMES[i]);
        if (!values[i]) {
            Py_DECREF(fields);
            return PyErr_Occurred() ? -1 : NOT_MINE;
        }
        Py_INCREF(values[i]);
        c->taken++;
    }
    Py_DECREF(fields);
    npy_intp A[2], b[1], G[2], h[1], w[1];
    if (borrow(values[0], 2, A, &L->A) != 1 || borrow(values[1], 1, b, &L->b) != 1 ||
        borrow(values[2], 2, G, &L->G) != 1 || borrow(values[3], 1, h, &L->h) != 1)
        return NOT_MINE;
    if (*n < 0) *n = A[1] <= at_most ? (int)A[1] : at_most + 1; /* too wide: refused at the first level */
    if (A[1] != *n || G[1] != *n || b[0] != A[0] || h[0] != G[0] || A[0] > at_most || G[0] > at_most) return NOT_MINE;
    L->m = (int)A[0];
    L->p = (int)G[0];
    if (values[4] != Py_None) {
        const double *wa;
        if (borrow(values[4], 1, w, &wa) != 1 || w[0] != L->m + L->p || !all_finite(wa, w[0])) return NOT_MINE;
        for (npy_intp i = 0; i < w[0]; i++)
            if (!(wa[i] >= 0.0)) return NOT_MINE;
        L->wa = wa;
        L->wg = wa + L->m;
    }
    if (!(all_finite(L->A, (Py_ssize_t)L->m * *n) && all_finite(L->b, L->m) && all_finite(L->G, (Py_ssize_t)L->p * *n) &&
          all_finite(L->h, L->p)))
        return NOT_MINE;
    L->scale = level_scale(L, *n);
    return 1;
}

/* The bounds and hard rows as the entry takes them: both sides or none, each float64[n], lb <= ub, no NaN, an
   infinity only of a side's own sign (lb -inf, ub +inf: that input unbounded there, as hqp.problem.check_bounds
   takes it; both sides infinite everywhere: no box, as it makes them); G (r, n) and h (r,) finite, or neither.
   What build_hierarchy would refuse (or make of another kind: a list, a scalar) is NOT_MINE, and the Python path
   checks it and says why. */
static int read_hard(PyObject *lb, PyObject *ub, PyObject *G, PyObject *h, Hier *H, int at_most) {
    int n = H->n;
    npy_intp shape[2];
    if ((lb == Py_None) != (ub == Py_None) || (G == Py_None) != (h == Py_None)) return NOT_MINE;
    if (lb != Py_None) {
        if (borrow(lb, 1, shape, &H->lb) != 1 || shape[0] != n || borrow(ub, 1, shape, &H->ub) != 1 || shape[0] != n)
            return NOT_MINE;
        int sided = 0; /* a finite entry on either side */
        for (int i = 0; i < n; i++) {
            double l = H->lb[i], u = H->ub[i];
            if (!(l < INFINITY) || !(u > -INFINITY) || l > u) return NOT_MINE; /* NaN, the wrong infinity, crossed */
            sided |= l > -INFINITY || u < INFINITY;
        }
        H->bounded = sided;
    }
    if (G != Py_None) {
        if (borrow(G, 2, shape, &H->G0) != 1 || shape[1] != n || shape[0] > at_most) return NOT_MINE;
        H->hard = (int)shape[0];
        if (borrow(h, 1, shape, &H->h0) != 1 || shape[0] != H->hard) return NOT_MINE;
        if (!all_finite(H->G0, (Py_ssize_t)H->hard * n) || !all_finite(H->h0, H->hard)) return NOT_MINE;
    }
    return 1;
}

/* solve_levels(levels, lb, ub, G, h, level_type, at_most, setup):
   HierarchySolver.solve's hierarchy read where it lies, when it is one the compiled cascade takes as
   hqp.problem.build_hierarchy would check it: a list or tuple of Level (exactly level_type), at most `at_most`
   inputs and rows of each kind, dense float64 rows, finite, the bounds and hard rows as read_hard takes them. Returns
   None where it is not (the Python path then solves it, or says what is wrong), the reason where the cascade declined
   it, else (u, codes, solve_time, iterations, retried), u a new float64[n], or the Solution where the setup has a
   reply (answer()). The rows are read scaled (level_scale). */
static PyObject *py_solve_levels(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    Setup setup;
    if (nargs != 8) {
        PyErr_Format(PyExc_TypeError, "solve_levels: 8 arguments, got %zd", nargs);
        return NULL;
    }
    PyObject *levels = args[0], *lb = args[1], *ub = args[2], *G = args[3], *h = args[4], *level_type = args[5];
    long at_most = PyLong_AsLong(args[6]);
    if ((at_most == -1 && PyErr_Occurred()) || read_setup(args[7], &setup) < 0) return NULL;
    if (at_most < 1 || at_most > MAX_INPUTS) {
        PyErr_Format(PyExc_ValueError, "solve_levels: at_most 1 to %d, got %ld", MAX_INPUTS, at_most);
        return NULL;
    }
    if (!PyList_CheckExact(levels) && !PyTuple_CheckExact(levels)) Py_RETURN_NONE;
    /* a list read as a tuple of its items: an allocation below may run a finalizer that changes the list */
    PyObject *items = PyList_CheckExact(levels) ? PyList_AsTuple(levels) : Py_NewRef(levels);
    if (!items) return NULL;
    Py_ssize_t count = PyTuple_GET_SIZE(items);
    Call c;
    PyObject *result = NULL, *u = NULL;
    if (count < 1) {
        Py_DECREF(items);
        Py_RETURN_NONE;
    }
    Hier H = {0};
    int status = 1, n = -1;
    if (call_open(&c, count, 5 * count) < 0) {
        Py_DECREF(items);
        return NULL;
    }
    for (Py_ssize_t k = 0; k < count && status == 1; k++)
        status = read_level(PyTuple_GET_ITEM(items, k), level_type, &c, &c.data[k], &n, at_most);
    if (status == 1 && (n < 1 || n > at_most)) status = NOT_MINE;
    H.n = n;
    H.count = count;
    H.data = c.data;
    if (status == 1) status = read_hard(lb, ub, G, h, &H, at_most);
    if (status < 0) goto done;
    if (status == NOT_MINE) {
        result = Py_NewRef(Py_None);
        goto done;
    }
    if (scale_levels(&c, count, n) < 0) goto done;
    npy_intp size = n;
    if (!(u = PyArray_SimpleNew(1, &size, NPY_DOUBLE))) goto done;
    result = answer(&H, &setup, PyArray_DATA((PyArrayObject *)u), &c, u, items); /* or why it declined, or NULL */
done:
    Py_XDECREF(u);
    call_close(&c);
    Py_DECREF(items);
    return result;
}

/* The constants the Python modules hold, checked against this file's at import. */
static PyObject *py_constants(PyObject *self, PyObject *unused) {
    return Py_BuildValue("{sdsdsdsdsi}", "EXACT", EXACT, "PRUNE", PRUNE, "VIOLATED", VIOLATED, "FAR", FAR,
                         "NOT_CERTIFIED", NOT_CERTIFIED);
}

static PyMethodDef METHODS[] = {
    {"settings", py_settings, METH_O, "DAQP's settings (a dict) as the capsule solve() takes."},
    {"solve", py_solve, METH_VARARGS, "The small cascade (hqp.methods.compiled_cascade.solve_compiled_cascade)."},
    {"solve_levels", (PyCFunction)(void (*)(void))py_solve_levels, METH_FASTCALL,
     "HierarchySolver.solve's levels read in place (solve_levels)."},
    {"constants", py_constants, METH_NOARGS, "The tolerances compiled in (EXACT, PRUNE, VIOLATED, FAR)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef MODULE = {
    PyModuleDef_HEAD_INIT, "_small_cascade",
    "hqp.methods.small_cascade's cascade in C on DAQP's C API (see hqp.methods.compiled_cascade).", -1, METHODS,
};

PyMODINIT_FUNC PyInit__small_cascade(void) {
    import_array();
    static const char *names[5] = {"A", "b", "G", "h", "row_weights"};
    for (int i = 0; i < 5; i++)
        if (!NAMES[i] && !(NAMES[i] = PyUnicode_InternFromString(names[i]))) return NULL;
    static const char *fields[7] = {"u", "inputs", "optimised", "level_solvers", "iterations", "solve_time", "recovered"};
    for (int i = 0; i < 7; i++)
        if (!FIELDS[i] && !(FIELDS[i] = PyUnicode_InternFromString(fields[i]))) return NULL;
    return PyModule_Create(&MODULE);
}
