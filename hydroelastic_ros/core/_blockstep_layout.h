/*
 * Generated from hydroelastic_ros/core/block_layout.py by
 *   python -m hydroelastic_ros.core.block_layout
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
#define C_MODAL 122

#define K_PSI_THRUST 0   /* 6 per mode */
#define K_PSI_GRAVITY 6   /* 3 per mode */
#define K_D11 9   /* 1 per mode */
#define K_P12 10   /* 1 per mode */
#define K_G1 11   /* 1 per mode */
#define K_P21 12   /* 1 per mode */
#define K_D22 13   /* 1 per mode */
#define K_G2 14   /* 1 per mode */
#define K_STRIDE 15

#define F_DL 1
#define F_DQ 2
#define F_RESTORE 4
#define F_MODAL_GRAVITY 8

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
} hydro_block;

typedef struct {
    long long n;
    long long first;
    long long stride;
    double *rec;
} hydro_record_args;

/* the values hydro_layout() exports, checked by fast.py at load time */
#define HYDRO_LAYOUT_COUNT 42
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
    (long long)(sizeof(hydro_record_args)), \
    (long long)(offsetof(hydro_record_args, n)), \
    (long long)(offsetof(hydro_record_args, first)), \
    (long long)(offsetof(hydro_record_args, stride)), \
    (long long)(offsetof(hydro_record_args, rec)), \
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
    (long long)(F_DL), \
    (long long)(F_DQ), \
    (long long)(F_RESTORE), \
    (long long)(F_MODAL_GRAVITY), \
}

#endif
