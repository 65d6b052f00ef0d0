/*
 * Compiled block stepper of the coupled rigid-elastic model (see stepper.py, rigid.py,
 * zoh.py). Plain C99, no Python headers: loaded through ctypes by fast.py.
 *
 * hydro_block_step advances n steps of dt with one held wrench, in place on
 * p[3], q[4] = [x, y, z, w], nu[6], eta[k], eta_dot[k]. Per step, exactly as
 * Stepper.step:
 *
 *   1. rigid.rk4_step with tau = Stepper.body_wrench(wrench): classical RK4 of
 *      [p, q, nu] with rigid._kin / rigid._nu_dot transcribed expression by expression
 *      (C evaluates + - * left to right like Python, so with floating-point contraction
 *      off the rigid part is bit-identical to the Python floats), then q /= |q|;
 *   2. gen = psi_thrust @ wrench (+ psi_gravity @ the mean of g_body at the start and the
 *      end attitude of the step, when gravity > 0), g_body = row 2 of rotation_matrix(q)
 *      times (-g);
 *   3. ModalZOH.step in its increment form
 *        eta+     = ((d11 eta + p12 eta_dot) + g1 gen) + eta
 *        eta_dot+ = ((p21 eta + d22 eta_dot) + g2 gen) + eta_dot.
 *
 * Only the two modal dot products differ from numpy in summation order (numpy uses BLAS
 * gemv); they are summed here left to right in a fixed order, so results are
 * deterministic. Build without -ffast-math and with -ffp-contract=off.
 *
 * Coefficient vector coef (doubles), offsets below; k = number of retained modes:
 *   [0] dt  [1] g (modal gravity, m/s^2)  [2] W = m g  [3] B = rho V g  [4..6] r_b
 *   [7] thrust point x  [8..43] M (6x6 row-major)  [44..79] M^-1  [80..115] D_l
 *   [116..121] quadratic damping d  [122..] psi_thrust (k x 6), psi_gravity (k x 3),
 *   d11, p12, g1, p21, d22, g2 (k each).
 * flags: bit 0 linear damping present, bit 1 quadratic damping present, bit 2 rigid
 * restoring (W != 0 or B != 0), bit 3 modal gravity (g > 0).
 *
 * Returns the number of steps completed: n, or the index of the first step whose
 * start-of-step quaternion has a squared norm that is not > 0 (zero or NaN), where
 * rk4_step raises; the state is then left as it was at the start of that step.
 */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

#include <math.h>

#define C_DT 0
#define C_G 1
#define C_W 2
#define C_B 3
#define C_RB 4
#define C_XT 7
#define C_M 8
#define C_MI 44
#define C_DL 80
#define C_DQ 116
#define C_MODAL 122

#define F_DL 1
#define F_DQ 2
#define F_RESTORE 4
#define F_MODAL_GRAVITY 8

#if defined(_WIN32)
#define HYDRO_EXPORT __declspec(dllexport)
#else
#define HYDRO_EXPORT __attribute__((visibility("default")))
#endif

/* ABI version of hydro_block_step and of the coefficient layout. */
HYDRO_EXPORT int hydro_blockstep_abi(void) { return 1; }

/* rates of s = [p(3), q(4), nu(6)]: rigid._kin and rigid._nu_dot */
static void rates(const double *c, int flags, const double *s, const double *t, double *k)
{
    const double qx = s[3], qy = s[4], qz = s[5], qw = s[6];
    const double u = s[7], v = s[8], w = s[9], p = s[10], q = s[11], r = s[12];
    const double *M = c + C_M, *Mi = c + C_MI;
    double f0, f1, f2, f3, f4, f5;
    double h0, h1, h2, h3, h4, h5;
    /* _kin */
    {
        const double sc = 2.0 / (qx * qx + qy * qy + qz * qz + qw * qw);
        const double xx = qx * qx, yy = qy * qy, zz = qz * qz;
        const double xy = qx * qy, xz = qx * qz, yz = qy * qz;
        const double xw = qx * qw, yw = qy * qw, zw = qz * qw;
        k[0] = (1.0 - sc * (yy + zz)) * u + sc * (xy - zw) * v + sc * (xz + yw) * w;
        k[1] = sc * (xy + zw) * u + (1.0 - sc * (xx + zz)) * v + sc * (yz - xw) * w;
        k[2] = sc * (xz - yw) * u + sc * (yz + xw) * v + (1.0 - sc * (xx + yy)) * w;
        k[3] = 0.5 * (qw * p + qy * r - qz * q);
        k[4] = 0.5 * (qw * q + qz * p - qx * r);
        k[5] = 0.5 * (qw * r + qx * q - qy * p);
        k[6] = -0.5 * (qx * p + qy * q + qz * r);
    }
    /* _nu_dot */
    h0 = M[0] * u + M[1] * v + M[2] * w + M[3] * p + M[4] * q + M[5] * r;
    h1 = M[6] * u + M[7] * v + M[8] * w + M[9] * p + M[10] * q + M[11] * r;
    h2 = M[12] * u + M[13] * v + M[14] * w + M[15] * p + M[16] * q + M[17] * r;
    h3 = M[18] * u + M[19] * v + M[20] * w + M[21] * p + M[22] * q + M[23] * r;
    h4 = M[24] * u + M[25] * v + M[26] * w + M[27] * p + M[28] * q + M[29] * r;
    h5 = M[30] * u + M[31] * v + M[32] * w + M[33] * p + M[34] * q + M[35] * r;
    f0 = t[0] - (q * h2 - r * h1);
    f1 = t[1] - (r * h0 - p * h2);
    f2 = t[2] - (p * h1 - q * h0);
    f3 = t[3] - (v * h2 - w * h1 + q * h5 - r * h4);
    f4 = t[4] - (w * h0 - u * h2 + r * h3 - p * h5);
    f5 = t[5] - (u * h1 - v * h0 + p * h4 - q * h3);
    if (flags & F_DL) {
        const double *Dl = c + C_DL;
        f0 -= Dl[0] * u + Dl[1] * v + Dl[2] * w + Dl[3] * p + Dl[4] * q + Dl[5] * r;
        f1 -= Dl[6] * u + Dl[7] * v + Dl[8] * w + Dl[9] * p + Dl[10] * q + Dl[11] * r;
        f2 -= Dl[12] * u + Dl[13] * v + Dl[14] * w + Dl[15] * p + Dl[16] * q + Dl[17] * r;
        f3 -= Dl[18] * u + Dl[19] * v + Dl[20] * w + Dl[21] * p + Dl[22] * q + Dl[23] * r;
        f4 -= Dl[24] * u + Dl[25] * v + Dl[26] * w + Dl[27] * p + Dl[28] * q + Dl[29] * r;
        f5 -= Dl[30] * u + Dl[31] * v + Dl[32] * w + Dl[33] * p + Dl[34] * q + Dl[35] * r;
    }
    if (flags & F_DQ) {
        const double *dq = c + C_DQ;
        f0 -= dq[0] * fabs(u) * u;
        f1 -= dq[1] * fabs(v) * v;
        f2 -= dq[2] * fabs(w) * w;
        f3 -= dq[3] * fabs(p) * p;
        f4 -= dq[4] * fabs(q) * q;
        f5 -= dq[5] * fabs(r) * r;
    }
    if (flags & F_RESTORE) {
        const double W = c[C_W], B = c[C_B];
        const double *rb = c + C_RB;
        const double sc = 2.0 / (qx * qx + qy * qy + qz * qz + qw * qw);
        const double kx = sc * (qx * qz - qy * qw);
        const double ky = sc * (qy * qz + qx * qw);
        const double kz = 1.0 - sc * (qx * qx + qy * qy);
        const double net = B - W;
        f0 += net * kx;
        f1 += net * ky;
        f2 += net * kz;
        f3 += B * (rb[1] * kz - rb[2] * ky);
        f4 += B * (rb[2] * kx - rb[0] * kz);
        f5 += B * (rb[0] * ky - rb[1] * kx);
    }
    k[7] = Mi[0] * f0 + Mi[1] * f1 + Mi[2] * f2 + Mi[3] * f3 + Mi[4] * f4 + Mi[5] * f5;
    k[8] = Mi[6] * f0 + Mi[7] * f1 + Mi[8] * f2 + Mi[9] * f3 + Mi[10] * f4 + Mi[11] * f5;
    k[9] = Mi[12] * f0 + Mi[13] * f1 + Mi[14] * f2 + Mi[15] * f3 + Mi[16] * f4
           + Mi[17] * f5;
    k[10] = Mi[18] * f0 + Mi[19] * f1 + Mi[20] * f2 + Mi[21] * f3 + Mi[22] * f4
            + Mi[23] * f5;
    k[11] = Mi[24] * f0 + Mi[25] * f1 + Mi[26] * f2 + Mi[27] * f3 + Mi[28] * f4
            + Mi[29] * f5;
    k[12] = Mi[30] * f0 + Mi[31] * f1 + Mi[32] * f2 + Mi[33] * f3 + Mi[34] * f4
            + Mi[35] * f5;
}

HYDRO_EXPORT long long hydro_block_step(long long n, int k, int flags, const double *coef,
                                        const double *wrench, double *p, double *q,
                                        double *nu, double *eta, double *eta_dot)
{
    const double dt = coef[C_DT];
    const double h2 = 0.5 * dt;
    const double h6 = dt / 6.0;
    const double ming = -coef[C_G];
    const double *pt = coef + C_MODAL;          /* psi_thrust (k x 6) */
    const double *pg = pt + 6 * (long)k;        /* psi_gravity (k x 3) */
    const double *d11 = pg + 3 * (long)k;
    const double *p12 = d11 + k;
    const double *g1 = p12 + k;
    const double *p21 = g1 + k;
    const double *d22 = p21 + k;
    const double *g2 = d22 + k;
    double tau[6];
    long long step;
    int i, j;

    /* Stepper.body_wrench: [F, M + r_t x F] with r_t = (x_t, 0, 0), as np.cross */
    {
        const double xt = coef[C_XT], zero = 0.0;
        const double F0 = wrench[0], F1 = wrench[1], F2 = wrench[2];
        tau[0] = F0;
        tau[1] = F1;
        tau[2] = F2;
        tau[3] = wrench[3] + (zero * F2 - zero * F1);
        tau[4] = wrench[4] + (zero * F0 - xt * F2);
        tau[5] = wrench[5] + (xt * F1 - zero * F0);
    }

    for (step = 0; step < n; ++step) {
        double y[13], ys[13], k1[13], k2[13], k3[13], k4[13];
        double n2, inv;
        n2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3];
        if (!(n2 > 0.0))
            return step;            /* rk4_step raises: non-zero finite quaternion */

        /* 1. rigid body: RK4 of [p, q, nu] with tau held */
        double gs0 = 0.0, gs1 = 0.0, gs2 = 0.0;
        const int grav = (flags & F_MODAL_GRAVITY) != 0;
        if (grav) {
            const double x = q[0], yq = q[1], z = q[2], w = q[3];
            gs0 = 2.0 * (x * z - yq * w) * ming;
            gs1 = 2.0 * (yq * z + x * w) * ming;
            gs2 = (1.0 - 2.0 * (x * x + yq * yq)) * ming;
        }
        for (i = 0; i < 3; ++i) y[i] = p[i];
        for (i = 0; i < 4; ++i) y[3 + i] = q[i];
        for (i = 0; i < 6; ++i) y[7 + i] = nu[i];
        rates(coef, flags, y, tau, k1);
        for (i = 0; i < 13; ++i) ys[i] = y[i] + h2 * k1[i];
        rates(coef, flags, ys, tau, k2);
        for (i = 0; i < 13; ++i) ys[i] = y[i] + h2 * k2[i];
        rates(coef, flags, ys, tau, k3);
        for (i = 0; i < 13; ++i) ys[i] = y[i] + dt * k3[i];
        rates(coef, flags, ys, tau, k4);
        for (i = 0; i < 13; ++i)
            y[i] = y[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        inv = 1.0 / sqrt(y[3] * y[3] + y[4] * y[4] + y[5] * y[5] + y[6] * y[6]);
        for (i = 0; i < 3; ++i) p[i] = y[i];
        for (i = 0; i < 4; ++i) q[i] = y[3 + i] * inv;
        for (i = 0; i < 6; ++i) nu[i] = y[7 + i];

        /* 2. modal loads (gravity at the mean of start and end attitude) and the ZOH */
        {
            double gb0 = 0.0, gb1 = 0.0, gb2 = 0.0;
            if (grav) {
                const double x = q[0], yq = q[1], z = q[2], w = q[3];
                gb0 = 0.5 * (gs0 + 2.0 * (x * z - yq * w) * ming);
                gb1 = 0.5 * (gs1 + 2.0 * (yq * z + x * w) * ming);
                gb2 = 0.5 * (gs2 + (1.0 - 2.0 * (x * x + yq * yq)) * ming);
            }
            for (i = 0; i < k; ++i) {
                const double *a = pt + 6 * (long)i;
                const double e = eta[i], ed = eta_dot[i];
                double gen = a[0] * wrench[0];
                for (j = 1; j < 6; ++j)
                    gen += a[j] * wrench[j];
                if (grav) {
                    const double *b = pg + 3 * (long)i;
                    gen = gen + (b[0] * gb0 + b[1] * gb1 + b[2] * gb2);
                }
                eta[i] = d11[i] * e + p12[i] * ed + g1[i] * gen + e;
                eta_dot[i] = p21[i] * e + d22[i] * ed + g2[i] * gen + ed;
            }
        }
    }
    return n;
}

/*
 * Compact entry point for ctypes (two arguments: each ctypes argument costs ~0.15 us,
 * about what 0.5 step of C costs). The block holds the pointers of hydro_block_step.
 */
typedef struct {
    long long k;
    long long flags;
    const double *coef;
    const double *wrench;
    double *p, *q, *nu, *eta, *eta_dot;
} hydro_block;

HYDRO_EXPORT long long hydro_block_run(const hydro_block *b, long long n)
{
    return hydro_block_step(n, (int)b->k, (int)b->flags, b->coef, b->wrench, b->p, b->q,
                            b->nu, b->eta, b->eta_dot);
}

/*
 * hydro_block_record: hydro_block_run for a->n steps, recording the state before step j, for
 * j = a->first, a->first + a->stride, ... < a->n, into a->rec (one row of 13 + 2k doubles per
 * record: p[3], q[4], nu[6], eta[k], eta_dot[k]), so that a replay stretch with one held
 * wrench is one call (two pointer arguments, as hydro_block_run). The steps are taken in
 * sub-blocks of hydro_block_step, which gives the same numbers as any other split. Returns
 * the number of steps completed (n, or the step at which a quaternion became invalid; the
 * rows recorded up to there are valid).
 */
typedef struct {
    long long n, first, stride;
    double *rec;
} hydro_record_args;

HYDRO_EXPORT long long hydro_block_record(const hydro_block *b, const hydro_record_args *a)
{
    const long long k = b->k, n = a->n;
    const long long width = 13 + 2 * k;
    const long long stride = a->stride < 1 ? 1 : a->stride;
    long long j = 0, next = a->first < 0 ? 0 : a->first, i;
    double *rec = a->rec;
    while (j < n) {
        long long to, done;
        if (j == next) {
            double *row = rec;
            for (i = 0; i < 3; ++i) row[i] = b->p[i];
            for (i = 0; i < 4; ++i) row[3 + i] = b->q[i];
            for (i = 0; i < 6; ++i) row[7 + i] = b->nu[i];
            for (i = 0; i < k; ++i) row[13 + i] = b->eta[i];
            for (i = 0; i < k; ++i) row[13 + k + i] = b->eta_dot[i];
            rec += width;
            next += stride;
        }
        to = next < n ? next : n;
        done = hydro_block_step(to - j, (int)b->k, (int)b->flags, b->coef, b->wrench, b->p,
                                b->q, b->nu, b->eta, b->eta_dot);
        if (done != to - j)
            return j + done;
        j = to;
    }
    return n;
}
