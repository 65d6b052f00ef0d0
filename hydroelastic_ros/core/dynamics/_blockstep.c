/*
 * Compiled block stepper of the coupled rigid-elastic model (see stepper.py, rigid.py,
 * zoh.py). Plain C99, no Python headers: loaded through ctypes by fast.py.
 *
 * block_step advances n steps of dt with one held wrench, in place on
 * p[3], q[4] = [x, y, z, w], nu[6], eta[k], eta_dot[k]. Per step, exactly as
 * Stepper.step:
 *
 *   1. rigid.rkmk4_step with tau = Stepper.body_wrench(wrench): the 4th-order
 *      Runge-Kutta-Munthe-Kaas scheme of rigid._rkmk4, the attitude moved by exact
 *      exponentials q0 (x) exp(u/2), p and nu by the classical RK4 stages, the rates of
 *      rigid._pos_rate / rigid._nu_dot transcribed expression by expression (C evaluates
 *      + - * left to right like Python, sin/cos/sqrt are the same libm calls, so with
 *      floating-point contraction off the rigid part is bit-identical to the Python
 *      floats). It never fails: a zero or non-finite attitude, or a rate that overflows,
 *      gives NaN, as in Python;
 *   2. gen = psi_thrust @ wrench (+ psi_gravity @ the mean of g_body at the start and the
 *      end attitude of the step, when gravity > 0), g_body = row 2 of rotation_matrix(q)
 *      times (-g);
 *   3. ModalZOH.step in its increment form
 *        eta+     = ((d11 eta + p12 eta_dot) + g1 gen) + eta
 *        eta_dot+ = ((p21 eta + d22 eta_dot) + g2 gen) + eta_dot.
 *
 * With F_HYDRO (vehicle_loads.py): the elastic velocity of the load points at the step start,
 * the loads at every RKMK4 stage added to tau (hydro_loads), and the generalized force of the
 * first stage's forces added to gen; that path sums everything left to right, as the Python
 * loads path does, so it is bit-identical to it.
 *
 * Without F_HYDRO only the two modal dot products differ from numpy in summation order (numpy uses BLAS
 * gemv); they are summed here left to right in a fixed order, so results are
 * deterministic. Build without -ffast-math and with -ffp-contract=off.
 *
 * hydro_outputs gives the outputs of states (Stepper.output_loads: generalized force and tip
 * deflection, every sum left to right), for the replay's windows and the live node alike;
 * hydro_block_tick steps and gives the outputs of the state reached in one call, and tells
 * whether that state is finite and within the runner's divergence bounds (the live node's
 * native stepping thread, ros/_native_loop.c, calls it through a function pointer).
 *
 * The coefficient offsets, flag bits and argument structs are declared once, in
 * block_layout.py, and come from the header generated from it; hydro_layout() exports the
 * values this library was compiled with, and fast.py refuses to load it if they differ.
 */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

#include <float.h>
#include <math.h>

#include "_blockstep_layout.h"

#if defined(_WIN32)
#define HYDRO_EXPORT __declspec(dllexport)
#else
#define HYDRO_EXPORT __attribute__((visibility("default")))
#endif

/* The layout this library was compiled with (block_layout.layout_values order): writes at
 * most n values to out and returns how many there are. */
HYDRO_EXPORT long long hydro_layout(long long *out, long long n)
{
    static const long long v[HYDRO_LAYOUT_COUNT] = HYDRO_LAYOUT_VALUES;
    long long i;
    for (i = 0; i < n && i < HYDRO_LAYOUT_COUNT; ++i)
        out[i] = v[i];
    return HYDRO_LAYOUT_COUNT;
}

/* rigid._qmul_exp: q (x) exp(th/2), renormalised; NaN for a non-finite th */
static void qmul_exp(const double *q, double tx, double ty, double tz, double *out)
{
    const double qx = q[0], qy = q[1], qz = q[2], qw = q[3];
    double ex, ey, ez, ew, x, y, z, w, n2, inv;
    const double a = sqrt(tx * tx + ty * ty + tz * tz);
    if (a == 0.0) {
        ex = 0.0; ey = 0.0; ez = 0.0; ew = 1.0;
    } else if (!(a <= DBL_MAX)) {
        ex = NAN; ey = NAN; ez = NAN; ew = NAN;
    } else {
        const double half = 0.5 * a;
        const double s = sin(half) / a;
        ex = s * tx; ey = s * ty; ez = s * tz; ew = cos(half);
    }
    x = qw * ex + qx * ew + qy * ez - qz * ey;
    y = qw * ey - qx * ez + qy * ew + qz * ex;
    z = qw * ez + qx * ey - qy * ex + qz * ew;
    w = qw * ew - qx * ex - qy * ey - qz * ez;
    n2 = x * x + y * y + z * z + w * w;
    inv = n2 > 0.0 ? 1.0 / sqrt(n2) : NAN;
    out[0] = x * inv;
    out[1] = y * inv;
    out[2] = z * inv;
    out[3] = w * inv;
}

/* vehicle loads of one step: tables of the coefficient vector, the current, the elastic
 * velocity e of the load points (held over the step) and, filled by the first stage, the
 * load-point forces f (vehicle_loads.VehicleLoads) */
typedef struct {
    long long m, nf;
    const double *sx, *kc, *ka, *fins;
    double za, xh, kh;
    const double *vc;
    const double *e;
    double *f;
    double *scratch;      /* 3m doubles: the strip forces of the stages that do not store */
    int store;
} hydro_ctx;

/* vehicle_loads.VehicleLoads.wrench at attitude qa, velocity n: ext[6] the resultant about
 * the origin, and the load-point forces into h->f when h->store is set */
static void hydro_loads(hydro_ctx *h, const double *qa, const double *n, double *ext)
{
    const double u = n[0], v = n[1], w = n[2], p = n[3], qr = n[4], r = n[5];
    const double za = h->za, xh = h->xh;
    const long long m = h->m;
    const double *e = h->e;
    double *f = h->store ? h->f : 0;
    double cbx, cby, cbz, ax, ay, az;
    double sfx = 0.0, sfy = 0.0, sfz = 0.0, sxfy = 0.0, sxfz = 0.0;
    double a[6], cr[6], hl[6], t0 = 0.0, t1 = 0.0, t2 = 0.0, t3 = 0.0, t4 = 0.0, t5 = 0.0;
    long long i, j;
    /* vehicle_loads.body_current */
    {
        const double qx = qa[0], qy = qa[1], qz = qa[2], qw = qa[3];
        const double cx = h->vc[0], cy = h->vc[1], cz = h->vc[2];
        const double s = 2.0 / (qx * qx + qy * qy + qz * qz + qw * qw);
        const double xx = qx * qx, yy = qy * qy, zz = qz * qz;
        const double xy = qx * qy, xz = qx * qz, yz = qy * qz;
        const double xw = qx * qw, yw = qy * qw, zw = qz * qw;
        cbx = (1.0 - s * (yy + zz)) * cx + s * (xy + zw) * cy + s * (xz - yw) * cz;
        cby = s * (xy - zw) * cx + (1.0 - s * (xx + zz)) * cy + s * (yz + xw) * cz;
        cbz = s * (xz + yw) * cx + s * (yz - xw) * cy + (1.0 - s * (xx + yy)) * cz;
    }
    ax = u + qr * za - cbx;
    ay = v - p * za - cby;
    az = w - cbz;
    /* strips: axial and cross-flow drag into o (the stored forces, or scratch), in a loop
     * without reductions that the compiler can vectorize (sqrt of a sum of squares: no
     * errno, -fno-math-errno); then the sums, left to right as before */
    {
        double *o = f ? f : h->scratch;
        const double *sx = h->sx, *kc = h->kc, *ka = h->ka;
        const double *ey = e + m, *ez = e + 2 * m;
        double *oy = o + m, *oz = o + 2 * m;
        for (i = 0; i < m; ++i) {
            const double x = sx[i];
            const double vx = e[i] + ax;
            const double vy = x * r + ay + ey[i];
            const double vz = x * (-qr) + az + ez[i];
            const double s = sqrt(vy * vy + vz * vz) * kc[i];
            o[i] = -(ka[i] * fabs(vx) * vx);
            oy[i] = -(s * vy);
            oz[i] = -(s * vz);
        }
        if (m > 0) {
            sfx = o[0]; sfy = oy[0]; sfz = oz[0];
            sxfy = sx[0] * oy[0]; sxfz = sx[0] * oz[0];
        }
        for (i = 1; i < m; ++i) {
            sfx += o[i];
            sfy += oy[i];
            sfz += oz[i];
            sxfy += sx[i] * oy[i];
            sxfz += sx[i] * oz[i];
        }
    }
    a[0] = sfx; a[1] = 0.0; a[2] = 0.0; a[3] = 0.0; a[4] = za * sfx; a[5] = 0.0;
    cr[0] = 0.0; cr[1] = sfy; cr[2] = sfz; cr[3] = -(za * sfy); cr[4] = -sxfz; cr[5] = sxfy;
    /* hull lift */
    j = 3 * m;
    {
        const double hx = ax + e[j];
        const double hy = ay + r * xh + e[j + 1];
        const double hz = az - qr * xh + e[j + 2];
        const double kk = h->kh * hx;
        const double Fy = -(kk * hy);
        const double Fz = -(kk * hz);
        if (f) {
            f[j] = 0.0;
            f[j + 1] = Fy;
            f[j + 2] = Fz;
        }
        hl[0] = 0.0; hl[1] = Fy; hl[2] = Fz;
        hl[3] = -(za * Fy); hl[4] = -(xh * Fz); hl[5] = xh * Fy;
    }
    /* fins */
    j += 3;
    for (i = 0; i < h->nf; ++i) {
        const double *fn = h->fins + FN_STRIDE * i;
        const double xf = fn[FN_FX], ny = fn[FN_NY], nz = fn[FN_NZ], kf = fn[FN_KF];
        const double stall = fn[FN_STALL];
        const double fux = ax + e[j];
        const double fuy = ay + r * xf + e[j + 1];
        const double fuz = az - qr * xf + e[j + 2];
        const double wf = fuy * ny + fuz * nz;
        const double V2 = fux * fux + wf * wf;
        double alpha = atan2(wf, fabs(fux));
        double cl, cd, kd, Fx, Fn, Fy, Fz;
        if (alpha > stall)
            alpha = stall;
        else if (alpha < -stall)
            alpha = -stall;
        cl = fn[FN_SLOPE] * alpha;
        cd = fn[FN_CD0] + cl * cl * fn[FN_IND];
        kd = kf * sqrt(V2) * cd;
        Fx = -(kd * fux);
        Fn = -(kf * V2 * cl) - kd * wf;
        Fy = Fn * ny;
        Fz = Fn * nz;
        if (f) {
            f[j] = Fx;
            f[j + 1] = Fy;
            f[j + 2] = Fz;
        }
        t0 += Fx;
        t1 += Fy;
        t2 += Fz;
        t3 += -(za * Fy);
        t4 += za * Fx - xf * Fz;
        t5 += xf * Fy;
        j += 3;
    }
    ext[0] = ((a[0] + cr[0]) + hl[0]) + t0;
    ext[1] = ((a[1] + cr[1]) + hl[1]) + t1;
    ext[2] = ((a[2] + cr[2]) + hl[2]) + t2;
    ext[3] = ((a[3] + cr[3]) + hl[3]) + t3;
    ext[4] = ((a[4] + cr[4]) + hl[4]) + t4;
    ext[5] = ((a[5] + cr[5]) + hl[5]) + t5;
    h->store = 0;
}

/* rates at attitude qa[4], velocity n[6]: rigid._pos_rate (pd[3]) and rigid._nu_dot (nd[6]);
 * with h, the vehicle loads at (qa, n) are added to the held wrench t */
static void rates(const double *c, long long flags, const double *qa, const double *n,
                  const double *t0, hydro_ctx *hc, double *pd, double *nd)
{
    const double qx = qa[0], qy = qa[1], qz = qa[2], qw = qa[3];
    const double u = n[0], v = n[1], w = n[2], p = n[3], q = n[4], r = n[5];
    const double *M = c + C_M, *Mi = c + C_MI;
    const double *t = t0;
    double tt[6];
    double f0, f1, f2, f3, f4, f5;
    double h0, h1, h2, h3, h4, h5;
    if (hc) {
        double ext[6];
        int i;
        hydro_loads(hc, qa, n, ext);
        for (i = 0; i < 6; ++i)
            tt[i] = t0[i] + ext[i];
        t = tt;
    }
    /* _pos_rate */
    {
        const double sc = 2.0 / (qx * qx + qy * qy + qz * qz + qw * qw);
        const double xx = qx * qx, yy = qy * qy, zz = qz * qz;
        const double xy = qx * qy, xz = qx * qz, yz = qy * qz;
        const double xw = qx * qw, yw = qy * qw, zw = qz * qw;
        pd[0] = (1.0 - sc * (yy + zz)) * u + sc * (xy - zw) * v + sc * (xz + yw) * w;
        pd[1] = sc * (xy + zw) * u + (1.0 - sc * (xx + zz)) * v + sc * (yz - xw) * w;
        pd[2] = sc * (xz - yw) * u + sc * (yz + xw) * v + (1.0 - sc * (xx + yy)) * w;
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
        if (flags & F_RG) {
            const double *rg = c + C_RG;
            f3 -= W * (rg[1] * kz - rg[2] * ky);
            f4 -= W * (rg[2] * kx - rg[0] * kz);
            f5 -= W * (rg[0] * ky - rg[1] * kx);
        }
    }
    nd[0] = Mi[0] * f0 + Mi[1] * f1 + Mi[2] * f2 + Mi[3] * f3 + Mi[4] * f4 + Mi[5] * f5;
    nd[1] = Mi[6] * f0 + Mi[7] * f1 + Mi[8] * f2 + Mi[9] * f3 + Mi[10] * f4 + Mi[11] * f5;
    nd[2] = Mi[12] * f0 + Mi[13] * f1 + Mi[14] * f2 + Mi[15] * f3 + Mi[16] * f4
            + Mi[17] * f5;
    nd[3] = Mi[18] * f0 + Mi[19] * f1 + Mi[20] * f2 + Mi[21] * f3 + Mi[22] * f4
            + Mi[23] * f5;
    nd[4] = Mi[24] * f0 + Mi[25] * f1 + Mi[26] * f2 + Mi[27] * f3 + Mi[28] * f4
            + Mi[29] * f5;
    nd[5] = Mi[30] * f0 + Mi[31] * f1 + Mi[32] * f2 + Mi[33] * f3 + Mi[34] * f4
            + Mi[35] * f5;
}

/* rigid._rkmk4: one step of [p, q, nu] in place */
static void rkmk4(const double *c, long long flags, const double *tau, hydro_ctx *hc,
                  double *p, double *q, double *nu)
{
    const double dt = c[C_DT];
    const double h2 = 0.5 * dt;
    const double h6 = dt / 6.0;
    const double c3 = dt * dt / 8.0;
    const double c5 = dt * dt / 12.0;
    double q0[4], qs[4], ns[6];
    double pd1[3], pd2[3], pd3[3], pd4[3], nd1[6], nd2[6], nd3[6], nd4[6];
    double w1[3], w2[3], w3[3], w4[3], th[3];
    double n2, inv;
    int i;
    n2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3];
    if (!(n2 > 0.0 && n2 <= DBL_MAX)) {
        /* zero or non-finite attitude: an invalid state, NaN (rigid._NAN13) */
        for (i = 0; i < 3; ++i) p[i] = NAN;
        for (i = 0; i < 4; ++i) q[i] = NAN;
        for (i = 0; i < 6; ++i) nu[i] = NAN;
        return;
    }
    inv = 1.0 / sqrt(n2);
    for (i = 0; i < 4; ++i) q0[i] = q[i] * inv;
    /* stage 1 */
    rates(c, flags, q0, nu, tau, hc, pd1, nd1);
    for (i = 0; i < 3; ++i) w1[i] = nu[3 + i];
    /* stage 2: u2 = k1 / 2 */
    for (i = 0; i < 6; ++i) ns[i] = nu[i] + h2 * nd1[i];
    qmul_exp(q0, h2 * w1[0], h2 * w1[1], h2 * w1[2], qs);
    rates(c, flags, qs, ns, tau, hc, pd2, nd2);
    for (i = 0; i < 3; ++i) w2[i] = ns[3 + i];
    /* stage 3: u3 = k2 / 2 + [k1, k2] / 8 */
    for (i = 0; i < 6; ++i) ns[i] = nu[i] + h2 * nd2[i];
    qmul_exp(q0, h2 * w2[0] + c3 * (w1[1] * w2[2] - w1[2] * w2[1]),
             h2 * w2[1] + c3 * (w1[2] * w2[0] - w1[0] * w2[2]),
             h2 * w2[2] + c3 * (w1[0] * w2[1] - w1[1] * w2[0]), qs);
    rates(c, flags, qs, ns, tau, hc, pd3, nd3);
    for (i = 0; i < 3; ++i) w3[i] = ns[3 + i];
    /* stage 4: u4 = k3 */
    for (i = 0; i < 6; ++i) ns[i] = nu[i] + dt * nd3[i];
    qmul_exp(q0, dt * w3[0], dt * w3[1], dt * w3[2], qs);
    rates(c, flags, qs, ns, tau, hc, pd4, nd4);
    for (i = 0; i < 3; ++i) w4[i] = ns[3 + i];
    /* update: (k1 + 2 k2 + 2 k3 + k4) / 6 + [k1, k4] / 12 */
    for (i = 0; i < 3; ++i)
        p[i] = p[i] + h6 * (pd1[i] + 2.0 * (pd2[i] + pd3[i]) + pd4[i]);
    for (i = 0; i < 6; ++i)
        nu[i] = nu[i] + h6 * (nd1[i] + 2.0 * (nd2[i] + nd3[i]) + nd4[i]);
    for (i = 0; i < 3; ++i)
        th[i] = h6 * (w1[i] + 2.0 * (w2[i] + w3[i]) + w4[i]);
    qmul_exp(q0, th[0] + c5 * (w1[1] * w4[2] - w1[2] * w4[1]),
             th[1] + c5 * (w1[2] * w4[0] - w1[0] * w4[2]),
             th[2] + c5 * (w1[0] * w4[1] - w1[1] * w4[0]), q);
}

/* n steps of Stepper.step with the held wrench of b, in place on the state of b */
/* the vehicle-load tables of b's coefficient vector and work arrays (flag HYDRO) */
static void hydro_setup(const hydro_block *b, hydro_ctx *h)
{
    const double *coef = b->coef;
    const long long k = b->k, m = b->n_strips, nf = b->n_fins;
    const long long nr = 3 * m + 3 + 3 * nf;
    const double *strips = coef + C_MODAL + K_STRIDE * k;
    h->m = m;
    h->nf = nf;
    h->sx = strips + S_SX * m;
    h->kc = strips + S_KC * m;
    h->ka = strips + S_KA * m;
    h->fins = strips + S_STRIDE * m;
    h->za = coef[C_ZA];
    h->xh = coef[C_XH];
    h->kh = coef[C_KH];
    h->vc = b->current;
    h->e = b->work;
    h->f = b->work + nr;
    h->scratch = b->work + 2 * nr + k;
    h->store = 0;
}

/* the elastic velocity of the load points, ev = rows @ eta_dot, each row summed left to
 * right over its non-zero span */
static void elastic_velocity(const hydro_block *b, const double *eta_dot, double *ev)
{
    const long long k = b->k, m = b->n_strips, nf = b->n_fins;
    const long long nr = 3 * m + 3 + 3 * nf;
    const double *rows = b->coef + C_MODAL + K_STRIDE * k + S_STRIDE * m + FN_STRIDE * nf;
    const double *span = rows + nr * k;
    long long rr, i;
    for (rr = 0; rr < nr; ++rr) {
        const double *y = rows + k * rr;
        const long long lo = (long long)span[2 * rr], hi = (long long)span[2 * rr + 1];
        double acc = 0.0;
        if (hi > lo) {
            acc = y[lo] * eta_dot[lo];
            for (i = lo + 1; i < hi; ++i)
                acc += y[i] * eta_dot[i];
        }
        ev[rr] = acc;
    }
}

static void block_step(const hydro_block *b, long long n)
{
    const double *coef = b->coef;
    const double *wrench = b->wrench;
    const long long k = b->k, flags = b->flags;
    double *p = b->p, *q = b->q, *nu = b->nu, *eta = b->eta, *eta_dot = b->eta_dot;
    const double ming = -coef[C_G];
    const double *modal = coef + C_MODAL;
    const double *pt = modal + K_PSI_THRUST * k;     /* psi_thrust (k x 6) */
    const double *pg = modal + K_PSI_GRAVITY * k;    /* psi_gravity (k x 3) */
    const double *d11 = modal + K_D11 * k;
    const double *p12 = modal + K_P12 * k;
    const double *g1 = modal + K_G1 * k;
    const double *p21 = modal + K_P21 * k;
    const double *d22 = modal + K_D22 * k;
    const double *g2 = modal + K_G2 * k;
    const int grav = (flags & F_MODAL_GRAVITY) != 0;
    const int hyd = (flags & F_HYDRO) != 0;
    const long long m = b->n_strips, nf = b->n_fins;
    const long long nr = 3 * m + 3 + 3 * nf;
    const double *strips = modal + K_STRIDE * k;
    const double *rows = strips + S_STRIDE * m + FN_STRIDE * nf;   /* (nr x k) */
    const double *span = rows + nr * k;                              /* (nr x 2) */
    double *ev = b->work, *fv = b->work + nr, *gv = b->work + 2 * nr;
    hydro_ctx hctx, *hc = 0;
    double tau[6];
    long long step, i;
    int j;

    if (hyd) {
        hydro_setup(b, &hctx);
        hc = &hctx;
    }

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
        double gs0 = 0.0, gs1 = 0.0, gs2 = 0.0;
        if (grav) {
            const double x = q[0], yq = q[1], z = q[2], w = q[3];
            gs0 = 2.0 * (x * z - yq * w) * ming;
            gs1 = 2.0 * (yq * z + x * w) * ming;
            gs2 = (1.0 - 2.0 * (x * x + yq * yq)) * ming;
        }
        /* 1. rigid body (with the vehicle loads: the elastic velocity of the load points at
         * the step start, rows @ eta_dot left to right; the first stage stores the forces) */
        if (hyd) {
            elastic_velocity(b, eta_dot, ev);
            hctx.store = 1;
        }
        rkmk4(coef, flags, tau, hc, p, q, nu);

        /* 2. modal loads (gravity at the mean of start and end attitude) and the ZOH */
        {
            double gb0 = 0.0, gb1 = 0.0, gb2 = 0.0;
            if (grav) {
                const double x = q[0], yq = q[1], z = q[2], w = q[3];
                gb0 = 0.5 * (gs0 + 2.0 * (x * z - yq * w) * ming);
                gb1 = 0.5 * (gs1 + 2.0 * (yq * z + x * w) * ming);
                gb2 = 0.5 * (gs2 + (1.0 - 2.0 * (x * x + yq * yq)) * ming);
            }
            if (hyd) {
                /* rows^T f of the step-start forces into gv[k], each mode summed left to
                 * right over the load points (the load-point loop outside, so the k sums
                 * run side by side on contiguous rows); NaN if the rigid step found an
                 * invalid attitude and no stage ran */
                if (hctx.store) {
                    for (i = 0; i < k; ++i)
                        gv[i] = NAN;
                } else {
                    long long rr;
                    for (i = 0; i < k; ++i)
                        gv[i] = 0.0;
                    for (rr = 0; rr < nr; ++rr) {
                        const double *y = rows + k * rr;
                        const long long hi = (long long)span[2 * rr + 1];
                        const double fr = fv[rr];
                        for (i = (long long)span[2 * rr]; i < hi; ++i)
                            gv[i] += y[i] * fr;
                    }
                }
            }
            for (i = 0; i < k; ++i) {
                const double *a = pt + 6 * i;
                const double e = eta[i], ed = eta_dot[i];
                double gen = a[0] * wrench[0];
                for (j = 1; j < 6; ++j)
                    gen += a[j] * wrench[j];
                if (grav) {
                    const double *bg = pg + 3 * i;
                    gen = gen + (bg[0] * gb0 + bg[1] * gb1 + bg[2] * gb2);
                }
                if (hyd)
                    gen = gen + gv[i];
                eta[i] = d11[i] * e + p12[i] * ed + g1[i] * gen + e;
                eta_dot[i] = p21[i] * e + d22[i] * ed + g2[i] * gen + ed;
            }
        }
    }
}

/*
 * Compact entry point for ctypes (two arguments: each ctypes argument costs ~0.15 us,
 * about what 0.5 step of C costs). Returns n (the step cannot fail).
 */
HYDRO_EXPORT long long hydro_block_run(const hydro_block *b, long long n)
{
    if (n > 0)
        block_step(b, n);
    return n > 0 ? n : 0;
}

/*
 * hydro_block_record: hydro_block_run for a->n steps, recording the state before step j, for
 * j = a->first, a->first + a->stride, ... < a->n, into a->rec (one row of 13 + 2k doubles per
 * record: p[3], q[4], nu[6], eta[k], eta_dot[k]), so that a replay stretch with one held
 * wrench is one call (two pointer arguments, as hydro_block_run). The steps are taken in
 * sub-blocks of block_step, which gives the same numbers as any other split. Returns n.
 */
/* the state [p, q, nu, eta, eta_dot] of b into row (13 + 2k doubles) */
static void store_row(const hydro_block *b, double *row)
{
    const long long k = b->k;
    long long i;
    for (i = 0; i < 3; ++i) row[i] = b->p[i];
    for (i = 0; i < 4; ++i) row[3 + i] = b->q[i];
    for (i = 0; i < 6; ++i) row[7 + i] = b->nu[i];
    for (i = 0; i < k; ++i) row[13 + i] = b->eta[i];
    for (i = 0; i < k; ++i) row[13 + k + i] = b->eta_dot[i];
}

HYDRO_EXPORT long long hydro_block_record(const hydro_block *b, const hydro_record_args *a)
{
    const long long k = b->k, n = a->n;
    const long long width = 13 + 2 * k;
    const long long stride = a->stride < 1 ? 1 : a->stride;
    long long j = 0, next = a->first < 0 ? 0 : a->first;
    double *rec = a->rec;
    while (j < n) {
        long long to;
        if (j == next) {
            store_row(b, rec);
            rec += width;
            next += stride;
        }
        to = next < n ? next : n;
        block_step(b, to - j);
        j = to;
    }
    return n;
}

/* 1 if the n doubles at x are all finite */
static int all_finite(const double *x, long long n)
{
    long long i;
    for (i = 0; i < n; ++i)
        if (!isfinite(x[i]))
            return 0;
    return 1;
}

/*
 * hydro_block_ops: a->n_ops stretches in one call, each as hydro_block_record with its own
 * held wrench (a->wrenches + 6 i), from the state the previous one ended in: stretch i takes
 * a->n[i] steps and records the states before steps a->first[i], a->first[i] + a->stride,
 * ... < a->n[i] into a->out[i], then writes the state after its last step as the next row
 * of a->out[i]. So a replay window of many commands is one call, with the GIL released
 * throughout (fast.py). The same numbers as one hydro_block_record per stretch. Stops after
 * the first stretch with a non-finite number in what it wrote, and returns the number of
 * stretches completed with finite numbers (a->n_ops when all are).
 */
HYDRO_EXPORT long long hydro_block_ops(const hydro_block *b, const hydro_ops_args *a)
{
    const long long k = b->k, width = 13 + 2 * k;
    const long long stride = a->stride < 1 ? 1 : a->stride;
    hydro_block bb = *b;
    hydro_record_args ra;
    long long op;
    for (op = 0; op < a->n_ops; ++op) {
        const long long n = a->n[op], first = a->first[op] < 0 ? 0 : a->first[op];
        const long long m = n > first ? (n - first + stride - 1) / stride : 0;
        bb.wrench = a->wrenches + 6 * op;
        ra.n = n;
        ra.first = first;
        ra.stride = stride;
        ra.rec = a->out[op];
        if (n > 0)
            hydro_block_record(&bb, &ra);
        store_row(b, a->out[op] + m * width);
        if (!all_finite(a->out[op], (m + 1) * width))
            return op;
    }
    return a->n_ops;
}

/*
 * hydro_point_forces: the load-point forces (vehicle_loads.VehicleLoads.point_forces) of a->m
 * states, given as rows of 13 + 2k doubles [p, q, nu, eta, eta_dot] at a->states, into the
 * rows of 3 n_strips + 3 + 3 n_fins doubles at a->out, with the current at b->current: the
 * forces the first stage of a step from that state stores, for the structural outputs.
 * Returns a->m (0 without the flag HYDRO).
 */
HYDRO_EXPORT long long hydro_point_forces(const hydro_block *b, const hydro_forces_args *a)
{
    const long long k = b->k, width = 13 + 2 * k;
    const long long nr = 3 * b->n_strips + 3 + 3 * b->n_fins;
    hydro_ctx h;
    double ext[6];
    long long r;
    if (!(b->flags & F_HYDRO))
        return 0;
    hydro_setup(b, &h);
    for (r = 0; r < a->m; ++r) {
        const double *st = a->states + r * width;
        elastic_velocity(b, st + 13 + k, b->work);
        h.f = a->out + r * nr;
        h.store = 1;
        hydro_loads(&h, st + 3, st + 7, ext);
    }
    return a->m;
}

/* a[0] b[0] + a[1] b[1] + ... + a[n-1] b[n-1], summed left to right (n >= 1) */
static double dot_lr(const double *a, const double *b, long long n)
{
    double s = a[0] * b[0];
    long long j;
    for (j = 1; j < n; ++j)
        s += a[j] * b[j];
    return s;
}

/*
 * The outputs of one state (Stepper.output_loads, one row): the generalized force ψᵀ f of
 * the wrench w held at the thrust point (and of gravity and buoyancy at attitude q when
 * F_MODAL_GRAVITY), and the tip deflection tip_rows eta plus the static correction of the
 * truncated modes to the same loads. Every dot product is summed left to right, so a state
 * gives the same bits whichever call and however many rows. ``mat``: tip_rows (3 x k),
 * tip_resid_thrust (3 x 6), tip_resid_gravity (3 x 3), row-major.
 */
static void outputs_row(const double *coef, long long k, long long flags, const double *q,
                        const double *eta, const double *w, const double *mat, double *gen,
                        double *tip)
{
    const double *modal = coef + C_MODAL;
    const double *pt = modal + K_PSI_THRUST * k;
    const double *pg = modal + K_PSI_GRAVITY * k;
    const double *tr = mat, *tt = mat + 3 * k, *tg = mat + 3 * k + 18;
    const int grav = (flags & F_MODAL_GRAVITY) != 0;
    double gb[3];
    long long i;
    if (grav) {
        const double x = q[0], y = q[1], z = q[2], ww = q[3], mg = -coef[C_G];
        gb[0] = (2 * (x * z - y * ww)) * mg;
        gb[1] = (2 * (y * z + x * ww)) * mg;
        gb[2] = (1 - 2 * (x * x + y * y)) * mg;
    }
    for (i = 0; i < k; ++i) {
        double s = dot_lr(pt + 6 * i, w, 6);
        if (grav)
            s = s + dot_lr(pg + 3 * i, gb, 3);
        gen[i] = s;
    }
    for (i = 0; i < 3; ++i) {
        double s = k > 0 ? dot_lr(tr + k * i, eta, k) : 0.0;
        s = s + dot_lr(tt + 6 * i, w, 6);
        if (grav)
            s = s + dot_lr(tg + 3 * i, gb, 3);
        tip[i] = s;
    }
}

/*
 * hydro_outputs: the outputs (outputs_row) of a->m states, attitudes a->q (4 per row) and
 * modal coordinates a->eta (k per row), with the wrenches a->wrenches (6 per row), into rows
 * of k + 3 doubles [generalized force, tip deflection] at a->out. Returns a->m.
 */
HYDRO_EXPORT long long hydro_outputs(const hydro_block *b, const hydro_outputs_args *a)
{
    const long long k = b->k;
    long long r;
    for (r = 0; r < a->m; ++r)
        outputs_row(b->coef, k, b->flags, a->q + 4 * r, a->eta + k * r, a->wrenches + 6 * r,
                    a->rows, a->out + r * (k + 3), a->out + r * (k + 3) + k);
    return a->m;
}

/*
 * hydro_block_tick: a->n steps as hydro_block_run (none if n <= 0), then the state reached
 * into a->state (13 + 2k doubles) and its outputs with the held wrench (outputs_row) into
 * a->out (k + 3 doubles): one call for a live tick. Returns 1 if all of it is finite and the
 * state within the divergence bounds, else 0: the comparisons of runner.DivergenceBounds,
 * (u u + v v) + w w > a->speed_sq_limit and |eta_j| > a->eta_limit[j] (no modal bound if
 * eta_limit is NULL), in the same order of operations.
 */
HYDRO_EXPORT long long hydro_block_tick(const hydro_block *b, const hydro_tick_args *a)
{
    const long long k = b->k, width = 13 + 2 * k;
    const double *s = a->state;
    long long j;
    if (a->n > 0)
        block_step(b, a->n);
    store_row(b, a->state);
    outputs_row(b->coef, k, b->flags, a->state + 3, a->state + 13, b->wrench, a->rows,
                a->out, a->out + k);
    if (!all_finite(a->state, width) || !all_finite(a->out, k + 3))
        return 0;
    if ((s[7] * s[7] + s[8] * s[8]) + s[9] * s[9] > a->speed_sq_limit)
        return 0;
    if (a->eta_limit != NULL)
        for (j = 0; j < k; ++j)
            if (fabs(s[13 + j]) > a->eta_limit[j])
                return 0;
    return 1;
}
