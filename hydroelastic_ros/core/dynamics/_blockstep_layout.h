/*
 * Generated from hydroelastic_ros/core/dynamics/block_layout.py by
 *   python -m hydroelastic_ros.core.dynamics.block_layout
 * Do not edit: change the declaration there and regenerate (a test compares).
 *
 * Coefficient vector (doubles): the head at offsets C_*, then for k modes the
 * per-mode arrays at coef + C_MODAL + K_* * k (K_STRIDE doubles per mode).
 */
#ifndef HYDRO_BLOCKSTEP_LAYOUT_H
#define HYDRO_BLOCKSTEP_LAYOUT_H

#include <stddef.h>

#define C_DT 0   /* 1 */
#define C_G 1   /* 1 */
#define C_W 2   /* 1 */
#define C_B 3   /* 1 */
#define C_RB 4   /* 3 */
#define C_XT 7   /* 1 */
#define C_M 8   /* 36 */
#define C_MI 44   /* 36 */
#define C_DL 80   /* 36 */
#define C_DQ 116   /* 6 */
#define C_RG 122   /* 3 */
#define C_ZA 125   /* 1 */
#define C_XH 126   /* 1 */
#define C_KH 127   /* 1 */
#define C_MODAL 128

#define K_PSI_THRUST 0   /* 6 per mode */
#define K_PSI_GRAVITY 6   /* 3 per mode */
#define K_D11 9   /* 1 per mode */
#define K_P12 10   /* 1 per mode */
#define K_G1 11   /* 1 per mode */
#define K_P21 12   /* 1 per mode */
#define K_D22 13   /* 1 per mode */
#define K_G2 14   /* 1 per mode */
#define K_STRIDE 15

/* vehicle loads (F_HYDRO): m strip arrays at coef + C_MODAL + K_STRIDE * k
 * + S_* * m, then n_fins rows of FN_STRIDE, then the (3m + 3 + 3 n_fins) x k
 * modal rows of the load points, then their non-zero spans [lo, hi) as * 2 (3m + 3 + 3 n_fins) doubles */
#define S_SX 0   /* 1 per strip */
#define S_KC 1   /* 1 per strip */
#define S_KA 2   /* 1 per strip */
#define S_STRIDE 3
#define FN_FX 0   /* 1 per fin */
#define FN_NY 1   /* 1 per fin */
#define FN_NZ 2   /* 1 per fin */
#define FN_KF 3   /* 1 per fin */
#define FN_SLOPE 4   /* 1 per fin */
#define FN_STALL 5   /* 1 per fin */
#define FN_CD0 6   /* 1 per fin */
#define FN_IND 7   /* 1 per fin */
#define FN_STRIDE 8

#define F_DL 1
#define F_DQ 2
#define F_RESTORE 4
#define F_MODAL_GRAVITY 8
#define F_RG 16
#define F_HYDRO 32

/* the command policy (core/dynamics/commands.py): status codes, and the timeout test
 * of CommandPolicy.effective (commands.timed_out), operation by operation */
#define HYDRO_CMD_ACCEPTED 0
#define HYDRO_CMD_CLAMPED 1
#define HYDRO_CMD_NONFINITE 2
#define HYDRO_CMD_FRAME 3
#define HYDRO_CMD_TIMEOUT_TOL 0x1.19799812dea11p-40   /* 1e-12 s */
static inline int hydro_cmd_timed_out(double age, double timeout)
{
    return age > timeout + HYDRO_CMD_TIMEOUT_TOL;
}

typedef struct {
    long long k;
    long long flags;
    const double *coef;
    const double *wrench;
    double *p;
    double *q;
    double *nu;
    double *eta;
    double *eta_dot;
    long long n_strips;
    long long n_fins;
    const double *current;
    double *work;
} hydro_block;

typedef struct {
    long long n;
    long long first;
    long long stride;
    double *rec;
} hydro_record_args;

typedef struct {
    long long n_ops;
    const long long *n;
    const long long *first;
    long long stride;
    const double *wrenches;
    double *const *out;
} hydro_ops_args;

typedef struct {
    long long m;
    const double *states;
    double *out;
} hydro_forces_args;

typedef struct {
    long long m;
    const double *q;
    const double *eta;
    const double *wrenches;
    const double *rows;
    double *out;
} hydro_outputs_args;

typedef struct {
    long long n;
    const double *rows;
    double *state;
    double *out;
    double speed_sq_limit;
    const double *eta_limit;
} hydro_tick_args;

typedef struct {
    const void *block;
    const void *tick;
    double *wrench;
    const double *rows;
    double *flat;
    long long width;
    long long n_flat;
    long long k;
    long long spp;
    long long t0;
    long long dt;
    long long k_limit;
    long long fast;
    double speed_sq_limit;
    const double *eta_limit;
    long long n_topics;
    void *const *pubs;
    const unsigned char *const *templates;
    const long long *lens;
    const long long *o_sec;
    const long long *o_nsec;
    const long long *nf;
    const long long *fields;
} hydro_arm_args;

typedef struct {
    long long armed;
    long long idle;
    long long rows;
    long long errors;
    long long max_work_ns;
    long long k_limit;
    long long taken;
    long long dropped;
    long long intake_errors;
    long long intake;
} hydro_loop_status;

/* CRC-32 of the names of the layout values, in order */
#define HYDRO_LAYOUT_NAMES 3082473120LL
/* CRC-32 of this text without these two lines (block_layout.layout_values) */
#define HYDRO_LAYOUT_HASH 4167782907LL

/* the values hydro_layout() and native_layout() export, checked when the
 * libraries load (fast.check_layout) */
#define HYDRO_LAYOUT_COUNT 131
#define HYDRO_LAYOUT_VALUES { \
    (long long)(sizeof(double)), \
    (long long)(sizeof(long long)), \
    (long long)(sizeof(void *)), \
    (long long)(sizeof(hydro_block)), \
    (long long)(offsetof(hydro_block, k)), \
    (long long)(offsetof(hydro_block, flags)), \
    (long long)(offsetof(hydro_block, coef)), \
    (long long)(offsetof(hydro_block, wrench)), \
    (long long)(offsetof(hydro_block, p)), \
    (long long)(offsetof(hydro_block, q)), \
    (long long)(offsetof(hydro_block, nu)), \
    (long long)(offsetof(hydro_block, eta)), \
    (long long)(offsetof(hydro_block, eta_dot)), \
    (long long)(offsetof(hydro_block, n_strips)), \
    (long long)(offsetof(hydro_block, n_fins)), \
    (long long)(offsetof(hydro_block, current)), \
    (long long)(offsetof(hydro_block, work)), \
    (long long)(sizeof(hydro_record_args)), \
    (long long)(offsetof(hydro_record_args, n)), \
    (long long)(offsetof(hydro_record_args, first)), \
    (long long)(offsetof(hydro_record_args, stride)), \
    (long long)(offsetof(hydro_record_args, rec)), \
    (long long)(sizeof(hydro_ops_args)), \
    (long long)(offsetof(hydro_ops_args, n_ops)), \
    (long long)(offsetof(hydro_ops_args, n)), \
    (long long)(offsetof(hydro_ops_args, first)), \
    (long long)(offsetof(hydro_ops_args, stride)), \
    (long long)(offsetof(hydro_ops_args, wrenches)), \
    (long long)(offsetof(hydro_ops_args, out)), \
    (long long)(sizeof(hydro_forces_args)), \
    (long long)(offsetof(hydro_forces_args, m)), \
    (long long)(offsetof(hydro_forces_args, states)), \
    (long long)(offsetof(hydro_forces_args, out)), \
    (long long)(sizeof(hydro_outputs_args)), \
    (long long)(offsetof(hydro_outputs_args, m)), \
    (long long)(offsetof(hydro_outputs_args, q)), \
    (long long)(offsetof(hydro_outputs_args, eta)), \
    (long long)(offsetof(hydro_outputs_args, wrenches)), \
    (long long)(offsetof(hydro_outputs_args, rows)), \
    (long long)(offsetof(hydro_outputs_args, out)), \
    (long long)(sizeof(hydro_tick_args)), \
    (long long)(offsetof(hydro_tick_args, n)), \
    (long long)(offsetof(hydro_tick_args, rows)), \
    (long long)(offsetof(hydro_tick_args, state)), \
    (long long)(offsetof(hydro_tick_args, out)), \
    (long long)(offsetof(hydro_tick_args, speed_sq_limit)), \
    (long long)(offsetof(hydro_tick_args, eta_limit)), \
    (long long)(sizeof(hydro_arm_args)), \
    (long long)(offsetof(hydro_arm_args, block)), \
    (long long)(offsetof(hydro_arm_args, tick)), \
    (long long)(offsetof(hydro_arm_args, wrench)), \
    (long long)(offsetof(hydro_arm_args, rows)), \
    (long long)(offsetof(hydro_arm_args, flat)), \
    (long long)(offsetof(hydro_arm_args, width)), \
    (long long)(offsetof(hydro_arm_args, n_flat)), \
    (long long)(offsetof(hydro_arm_args, k)), \
    (long long)(offsetof(hydro_arm_args, spp)), \
    (long long)(offsetof(hydro_arm_args, t0)), \
    (long long)(offsetof(hydro_arm_args, dt)), \
    (long long)(offsetof(hydro_arm_args, k_limit)), \
    (long long)(offsetof(hydro_arm_args, fast)), \
    (long long)(offsetof(hydro_arm_args, speed_sq_limit)), \
    (long long)(offsetof(hydro_arm_args, eta_limit)), \
    (long long)(offsetof(hydro_arm_args, n_topics)), \
    (long long)(offsetof(hydro_arm_args, pubs)), \
    (long long)(offsetof(hydro_arm_args, templates)), \
    (long long)(offsetof(hydro_arm_args, lens)), \
    (long long)(offsetof(hydro_arm_args, o_sec)), \
    (long long)(offsetof(hydro_arm_args, o_nsec)), \
    (long long)(offsetof(hydro_arm_args, nf)), \
    (long long)(offsetof(hydro_arm_args, fields)), \
    (long long)(sizeof(hydro_loop_status)), \
    (long long)(offsetof(hydro_loop_status, armed)), \
    (long long)(offsetof(hydro_loop_status, idle)), \
    (long long)(offsetof(hydro_loop_status, rows)), \
    (long long)(offsetof(hydro_loop_status, errors)), \
    (long long)(offsetof(hydro_loop_status, max_work_ns)), \
    (long long)(offsetof(hydro_loop_status, k_limit)), \
    (long long)(offsetof(hydro_loop_status, taken)), \
    (long long)(offsetof(hydro_loop_status, dropped)), \
    (long long)(offsetof(hydro_loop_status, intake_errors)), \
    (long long)(offsetof(hydro_loop_status, intake)), \
    (long long)(C_DT), \
    (long long)(C_G), \
    (long long)(C_W), \
    (long long)(C_B), \
    (long long)(C_RB), \
    (long long)(C_XT), \
    (long long)(C_M), \
    (long long)(C_MI), \
    (long long)(C_DL), \
    (long long)(C_DQ), \
    (long long)(C_RG), \
    (long long)(C_ZA), \
    (long long)(C_XH), \
    (long long)(C_KH), \
    (long long)(C_MODAL), \
    (long long)(K_PSI_THRUST), \
    (long long)(K_PSI_GRAVITY), \
    (long long)(K_D11), \
    (long long)(K_P12), \
    (long long)(K_G1), \
    (long long)(K_P21), \
    (long long)(K_D22), \
    (long long)(K_G2), \
    (long long)(K_STRIDE), \
    (long long)(S_SX), \
    (long long)(S_KC), \
    (long long)(S_KA), \
    (long long)(S_STRIDE), \
    (long long)(FN_FX), \
    (long long)(FN_NY), \
    (long long)(FN_NZ), \
    (long long)(FN_KF), \
    (long long)(FN_SLOPE), \
    (long long)(FN_STALL), \
    (long long)(FN_CD0), \
    (long long)(FN_IND), \
    (long long)(FN_STRIDE), \
    (long long)(F_DL), \
    (long long)(F_DQ), \
    (long long)(F_RESTORE), \
    (long long)(F_MODAL_GRAVITY), \
    (long long)(F_RG), \
    (long long)(F_HYDRO), \
    (long long)(HYDRO_CMD_ACCEPTED), \
    (long long)(HYDRO_CMD_CLAMPED), \
    (long long)(HYDRO_CMD_NONFINITE), \
    (long long)(HYDRO_CMD_FRAME), \
    (long long)(HYDRO_LAYOUT_NAMES), \
    (long long)(HYDRO_LAYOUT_HASH), \
}

#endif
