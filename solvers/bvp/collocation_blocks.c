/* The interval blocks of a collocation Newton matrix from the node and midpoint Jacobians.
 *
 * cable_robot.solvers.bvp.collocation_system builds, for every interval i of length h,
 *   A_i = dR_i/dy_i     = -I - h/6 J_i     - h/3 Jm_i - h^2/12 Jm_i J_i,
 *   C_i = dR_i/dy_{i+1} =  I - h/6 J_{i+1} - h/3 Jm_i + h^2/12 Jm_i J_{i+1},
 * where J_i is df/dy at node i and Jm_i at the midpoint of interval i. The products
 * Jm_i J_i are what costs: as dense n x n products (n = 48 for the flexible system) they
 * took a quarter of a Newton matrix. The Jacobians of a Hamiltonian system are sparse
 * (a quarter of the entries are nonzero on the flexible one), with the same pattern at
 * every node, so the products run over the nonzeros of one pattern shared by all nodes
 * (entries outside it are zero at every node), in CSR form: row r has the columns
 * cols[ptr[r]] ... cols[ptr[r + 1] - 1].
 *
 * Arrays are NumPy's C-contiguous (row-major) arrays. collocation_block forms one
 * interval's blocks; blocklu_factor_jacobians (blocklu_sweeps.c) calls it interval by
 * interval, just before each elimination step.
 */

/* The blocks a, c (n x n) of one interval of length h from its node Jacobians L, R and
 * midpoint Jacobian M, over the CSR pattern (ptr, cols) of their nonzeros. Entry (r, q) of
 * a block goes to a[r * rs + q * cs]: rs = n, cs = 1 writes it row-major, rs = 1, cs = ld
 * column-major with leading dimension ld (into the rows of a LAPACK matrix, as
 * blocklu_factor_jacobians does); each entry's operations are the same either way. */
void collocation_block(long n, const double *L, const double *R, const double *M, double h, const long *ptr,
                       const long *cols, double *a, double *c, long rs, long cs)
{
    double c6 = h / 6.0, c3 = h / 3.0, c12 = h * h / 12.0;
    for (long r = 0; r < n; ++r) {
        const double *Lr = L + r * n, *Rr = R + r * n, *Mr = M + r * n;
        double *ar = a + r * rs, *cr = c + r * rs;
        for (long q = 0; q < n; ++q) {
            ar[q * cs] = -c6 * Lr[q] - c3 * Mr[q];
            cr[q * cs] = -c6 * Rr[q] - c3 * Mr[q];
        }
    }
    for (long d = 0; d < n; ++d) {
        a[d * rs + d * cs] -= 1.0;
        c[d * rs + d * cs] += 1.0;
    }
    for (long r = 0; r < n; ++r) {  /* row r of h^2/12 Jm J: Jm[r, q] times row q of J */
        double *ar = a + r * rs, *cr = c + r * rs;
        for (long p = ptr[r]; p < ptr[r + 1]; ++p) {
            long q = cols[p];
            double v = c12 * M[r * n + q];
            const double *Lq = L + q * n, *Rq = R + q * n;
            for (long s = ptr[q]; s < ptr[q + 1]; ++s) {
                long col = cols[s];
                ar[col * cs] -= v * Lq[col];
                cr[col * cs] += v * Rq[col];
            }
        }
    }
}

/* Jacobians at points inside the intervals of an earlier mesh, interpolated from that
 * mesh's node and midpoint Jacobians: for a point at fraction s of old interval i, the
 * quadratic through J_i (s = 0), Jm_i (s = 1/2) and J_{i+1} (s = 1); linear in J_i and
 * J_{i+1} when Jm is NULL. At s = 0, 1 (and 1/2 with Jm) the old Jacobian is copied as it
 * is, so a point the two meshes share gets exactly the old value.
 *   J: (m, nn) old node Jacobians, Jm: (m - 1, nn) old midpoint Jacobians or NULL,
 *   idx: (k) old interval of each point, s: (k) its fraction, out: (k, nn).
 */
void jacobian_interpolate(long k, long nn, const double *J, const double *Jm, const long *idx, const double *s,
                          double *out)
{
    for (long p = 0; p < k; ++p) {
        long i = idx[p];
        double u = s[p];
        const double *J0 = J + i * nn, *J1 = J + (i + 1) * nn;
        double *o = out + p * nn;
        const double *exact = u == 0.0 ? J0 : u == 1.0 ? J1 : (Jm && u == 0.5) ? Jm + i * nn : 0;
        if (exact) {
            for (long e = 0; e < nn; ++e) o[e] = exact[e];
        } else if (Jm) {
            const double *M = Jm + i * nn;
            double w0 = 2.0 * (u - 0.5) * (u - 1.0), wm = -4.0 * u * (u - 1.0), w1 = 2.0 * u * (u - 0.5);
            for (long e = 0; e < nn; ++e) o[e] = w0 * J0[e] + wm * M[e] + w1 * J1[e];
        } else {
            for (long e = 0; e < nn; ++e) o[e] = (1.0 - u) * J0[e] + u * J1[e];
        }
    }
}
