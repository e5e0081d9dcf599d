/* The two sweeps of a solve with the block LU factors of a collocation Newton matrix.
 *
 * cable_robot.solvers.blocklu.BlockLU factors the staircase matrix block by block with
 * LAPACK; a solve then does O(n^2) work per block, which a Python loop of LAPACK calls
 * spends on call overhead. These loops do it in one call each. The arrays are NumPy's
 * C-contiguous (row-major) arrays; BlockLU.solve_lapack does the same by LAPACK calls and
 * is the reference the tests hold these to.
 *
 * lu:  (k, rows, n) dgetrf factors of each (rows = na + n) x n pivot block: unit lower
 *      L1 = lu[i, :n, :n] below the diagonal, upper U = lu[i, :n, :n] on and above it,
 *      L2 = lu[i, n:, :].
 * piv: (k, n) 0-based row interchanges of each block, in the order LAPACK applies them.
 * F:   (k, n, n) coupling of y_i to y_{i+1}.
 */

/* Forward sweep: per block, swap rows, forward-substitute L1, carry e.
 *   e: (na) rows carried into block 0 on entry; the rows carried out of the last on exit.
 *   r: (k, n) right-hand sides of the interval rows; g: (k, n) output; w: (rows) workspace.
 */
void blocklu_forward(long k, long rows, long n, const double *lu, const int *piv, double *e,
                     const double *r, double *g, double *w)
{
    long na = rows - n;
    for (long i = 0; i < k; ++i) {
        const double *L = lu + i * rows * n;
        const int *p = piv + i * n;
        for (long j = 0; j < na; ++j) w[j] = e[j];
        for (long j = 0; j < n; ++j) w[na + j] = r[i * n + j];
        for (long j = 0; j < n; ++j) {  /* LAPACK's row interchanges, in order */
            long q = p[j];
            if (q != j) { double t = w[j]; w[j] = w[q]; w[q] = t; }
        }
        for (long j = 0; j < n; ++j) {  /* unit lower triangle L1 */
            double acc = w[j];
            const double *row = L + j * n;
            for (long c = 0; c < j; ++c) acc -= row[c] * w[c];
            w[j] = acc;
        }
        for (long j = 0; j < na; ++j) {  /* the carried rows: w[n:] - L2 w[:n] */
            double acc = w[n + j];
            const double *row = L + (n + j) * n;
            for (long c = 0; c < n; ++c) acc -= row[c] * w[c];
            e[j] = acc;
        }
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
        const double *U = lu + i * rows * n;
        const double *Fi = F + i * n * n;
        const double *next = y + (i + 1) * n;
        for (long j = 0; j < n; ++j) {
            double acc = g[i * n + j];
            const double *row = Fi + j * n;
            for (long c = 0; c < n; ++c) acc -= row[c] * next[c];
            v[j] = acc;
        }
        for (long j = n - 1; j >= 0; --j) {  /* upper triangle U */
            double acc = v[j];
            const double *row = U + j * n;
            for (long c = j + 1; c < n; ++c) acc -= row[c] * v[c];
            v[j] = acc / row[j];
        }
        for (long j = 0; j < n; ++j) y[i * n + j] = v[j];
    }
}
