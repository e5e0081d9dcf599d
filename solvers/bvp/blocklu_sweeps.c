/* Block LU of a collocation Newton matrix: the factorisation and the two sweeps of a solve.
 *
 * cable_robot.solvers.bvp.blocklu.BlockLU factors the staircase matrix block by block. Step i
 * stacks the na rows carried from step i - 1 on the n rows of interval i, factors that
 * (rows = na + n) x n block with LAPACK dgetrf (rows pivoted), applies the same row
 * interchanges to [0; C_i], solves its top with the unit lower factor L1 (dtrsm) for the
 * coupling F_i, and carries E = bottom - L2 F_i (dgemm) to step i + 1. The LAPACK and BLAS
 * routines are scipy's (scipy.linalg.cython_lapack / cython_blas), passed in as function
 * pointers, so this is the same arithmetic as a Python loop of LAPACK calls without the
 * loop's call and copy overhead, which was two thirds of its time on 48 x 48 blocks.
 *
 * Storage is column-major per block (what LAPACK writes), in NumPy C-contiguous arrays:
 * lu:  (k, n, rows): lu[i, c, r] is row r, column c of block i's dgetrf factors: unit
 *      lower L1 = rows 0..n-1 below the diagonal, upper U on and above it, L2 = rows n..;
 * piv: (k, n) 0-based row interchanges of each block, in the order LAPACK applies them;
 * F:   (k, n, n): F[i, c, r] is row r, column c of the coupling of y_i to y_{i+1}.
 * The sweeps run down columns, so their inner loops are contiguous (axpy) loops.
 */

typedef void (*dgetrf_t)(int *m, int *n, double *a, int *lda, int *ipiv, int *info);
typedef void (*dtrsm_t)(char *side, char *uplo, char *transa, char *diag, int *m, int *n, double *alpha,
                        double *a, int *lda, double *b, int *ldb);
typedef void (*dgemm_t)(char *transa, char *transb, int *m, int *n, int *k, double *alpha, double *a, int *lda,
                        double *b, int *ldb, double *beta, double *c, int *ldc);

/* The elimination of step i: M (rows x n, column-major, leading dimension rows) holds the
 * carried rows E over the interval's block A_i, Z the same rows of [0; C_i]. M is factored
 * in place by dgetrf, the same interchanges are applied to Z, then Z_top = L1^-1 Z_top is the
 * coupling F_i and Z_bot - L2 Z_top the rows E carried to step i + 1. Returns 0, or 1 for a
 * zero pivot. */
static long eliminate(long i, long n, long na, double *M, double *Z, int *piv, double *F, double *E, int *ipiv,
                      dgetrf_t dgetrf, dtrsm_t dtrsm, dgemm_t dgemm)
{
    long rows = na + n;
    int m_ = (int)rows, n_ = (int)n, na_ = (int)na, lda = (int)rows, info = 0;
    double one = 1.0, minus_one = -1.0;
    char L = 'L', N = 'N', U = 'U';
    dgetrf(&m_, &n_, M, &lda, ipiv, &info);
    if (info > 0) return 1;
    for (long j = 0; j < n; ++j) {  /* LAPACK's interchanges on Z, in order */
        long q = ipiv[j] - 1;
        piv[i * n + j] = (int)q;
        if (q != j)
            for (long c = 0; c < n; ++c) {
                double t = Z[c * rows + j]; Z[c * rows + j] = Z[c * rows + q]; Z[c * rows + q] = t;
            }
    }
    dtrsm(&L, &L, &N, &U, &n_, &n_, &one, M, &lda, Z, &lda);            /* Z_top = L1^-1 Z_top */
    dgemm(&N, &N, &na_, &n_, &n_, &minus_one, M + n, &lda, Z, &lda, &one, Z + n, &lda);  /* Z_bot -= L2 Z_top */
    double *Fi = F + i * n * n;
    for (long c = 0; c < n; ++c) {
        for (long r = 0; r < n; ++r) Fi[c * n + r] = Z[c * rows + r];
        for (long r = 0; r < na; ++r) E[c * na + r] = Z[c * rows + n + r];
    }
    return 0;
}

/* The carried rows E (column-major na x n) on top of M, zeros on top of Z. */
static void carry(long n, long na, const double *E, double *M, double *Z)
{
    long rows = na + n;
    for (long c = 0; c < n; ++c)
        for (long r = 0; r < na; ++r) { M[c * rows + r] = E[c * na + r]; Z[c * rows + r] = 0.0; }
}

/* One step of the factorisation: block i from the carried rows E and the interval's
 * blocks Ai, Ci (row-major n x n), factored in the workspace M and copied to lu. Returns 0,
 * or 1 for a zero pivot. */
static long factor_step(long i, long n, long na, const double *Ai, const double *Ci, double *lu, int *piv,
                        double *F, double *E, double *M, double *Z, int *ipiv, dgetrf_t dgetrf, dtrsm_t dtrsm,
                        dgemm_t dgemm)
{
    long rows = na + n;
    carry(n, na, E, M, Z);
    for (long c = 0; c < n; ++c)
        for (long r = 0; r < n; ++r) { M[c * rows + na + r] = Ai[r * n + c]; Z[c * rows + na + r] = Ci[r * n + c]; }
    if (eliminate(i, n, na, M, Z, piv, F, E, ipiv, dgetrf, dtrsm, dgemm)) return 1;
    double *lui = lu + i * rows * n;
    for (long e = 0; e < rows * n; ++e) lui[e] = M[e];
    return 0;
}

/* The rows carried into block 0: Ba (na x n, row-major) into E (column-major). */
static void carry_in(long n, long na, const double *Ba, double *E)
{
    for (long c = 0; c < n; ++c)
        for (long r = 0; r < na; ++r) E[c * na + r] = Ba[r * n + c];
}

/* Factor blocks 0..k-1.
 *   Ba: (na, n) row-major conditions at a; A, C: (k, n, n) row-major interval blocks.
 *   lu, piv, F: outputs as above; E: (n, na) out, column-major na x n rows carried out of
 *   the last block; M, Z: (rows * n) workspaces; ipiv: (n) workspace.
 * Returns 0, or i + 1 if block i has a zero pivot.
 */
long blocklu_factor(long k, long n, long na, const double *Ba, const double *A, const double *C,
                    double *lu, int *piv, double *F, double *E, double *M, double *Z, int *ipiv,
                    void *dgetrf_p, void *dtrsm_p, void *dgemm_p)
{
    carry_in(n, na, Ba, E);
    for (long i = 0; i < k; ++i)
        if (factor_step(i, n, na, A + i * n * n, C + i * n * n, lu, piv, F, E, M, Z, ipiv, (dgetrf_t)dgetrf_p,
                        (dtrsm_t)dtrsm_p, (dgemm_t)dgemm_p))
            return i + 1;
    return 0;
}

void collocation_block(long n, const double *L, const double *R, const double *M, double h, const long *ptr,
                       const long *cols, double *a, double *c, long rs, long cs);  /* collocation_blocks.c */

/* blocklu_factor of a collocation Newton matrix given by its Jacobians: the blocks of each
 * interval are formed (collocation_block) just before their step, straight into the rows of
 * the block's factors (lu, factored there in place) and of the workspace Z, so neither the
 * blocks of all intervals (at 20,000 nodes of n = 48 they took 0.74 GB) nor a copy of one are
 * ever made. The same numbers as blocklu_factor of the same blocks (tests/test_kernels.py).
 *   J: (k + 1, n, n) node Jacobians, Jm: (k, n, n) midpoint Jacobians, h: (k) lengths,
 *   ptr, cols: their common CSR pattern; the rest as blocklu_factor (M unused).
 */
long blocklu_factor_jacobians(long k, long n, long na, const double *Ba, const double *J, const double *Jm,
                              const double *h, const long *ptr, const long *cols, double *lu, int *piv, double *F,
                              double *E, double *M, double *Z, int *ipiv, void *dgetrf_p, void *dtrsm_p, void *dgemm_p)
{
    long nn = n * n, rows = na + n;
    (void)M;
    carry_in(n, na, Ba, E);
    for (long i = 0; i < k; ++i) {
        double *Mi = lu + i * rows * n;
        carry(n, na, E, Mi, Z);
        collocation_block(n, J + i * nn, J + (i + 1) * nn, Jm + i * nn, h[i], ptr, cols, Mi + na, Z + na, 1, rows);
        if (eliminate(i, n, na, Mi, Z, piv, F, E, ipiv, (dgetrf_t)dgetrf_p, (dtrsm_t)dtrsm_p, (dgemm_t)dgemm_p))
            return i + 1;
    }
    return 0;
}

/* Forward sweep: per block, swap rows, forward-substitute L1, carry e.
 *   e: (na) rows carried into block 0 on entry; the rows carried out of the last on exit.
 *   r: (k, n) right-hand sides of the interval rows; g: (k, n) output; w: (rows) workspace.
 */
void blocklu_forward(long k, long rows, long n, const double *lu, const int *piv, double *e,
                     const double *r, double *g, double *w)
{
    long na = rows - n;
    for (long i = 0; i < k; ++i) {
        const double *Lb = lu + i * rows * n;
        const int *p = piv + i * n;
        for (long j = 0; j < na; ++j) w[j] = e[j];
        for (long j = 0; j < n; ++j) w[na + j] = r[i * n + j];
        for (long j = 0; j < n; ++j) {  /* LAPACK's row interchanges, in order */
            long q = p[j];
            if (q != j) { double t = w[j]; w[j] = w[q]; w[q] = t; }
        }
        for (long c = 0; c < n; ++c) {  /* unit lower L1, then the carried rows w[n:] - L2 w[:n], by columns */
            const double *col = Lb + c * rows;
            double wc = w[c];
            for (long j = c + 1; j < rows; ++j) w[j] -= col[j] * wc;
        }
        for (long j = 0; j < na; ++j) e[j] = w[n + j];
        for (long j = 0; j < n; ++j) g[i * n + j] = w[j];
    }
}

/* Backward sweep: y_i = U_i^{-1} (g_i - F_i y_{i+1}) from the last block down.
 *   y: (k + 1, n); y[k] holds the solution of the last block on entry; v: (n) workspace.
 */
void blocklu_backward(long k, long rows, long n, const double *lu, const double *F, const double *g,
                      double *y, double *v)
{
    for (long i = k - 1; i >= 0; --i) {
        const double *Ub = lu + i * rows * n;
        const double *Fi = F + i * n * n;
        const double *next = y + (i + 1) * n;
        for (long j = 0; j < n; ++j) v[j] = g[i * n + j];
        for (long c = 0; c < n; ++c) {  /* v -= F_i y_{i+1}, by columns */
            const double *col = Fi + c * n;
            double yc = next[c];
            for (long j = 0; j < n; ++j) v[j] -= col[j] * yc;
        }
        for (long c = n - 1; c >= 0; --c) {  /* upper triangle U, by columns */
            const double *col = Ub + c * rows;
            v[c] /= col[c];
            double vc = v[c];
            for (long j = 0; j < c; ++j) v[j] -= col[j] * vc;
        }
        for (long j = 0; j < n; ++j) y[i * n + j] = v[j];
    }
}
