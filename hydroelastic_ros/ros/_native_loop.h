/*
 * The native loop's private declarations, shared by its two files: _native_loop.c (the
 * stepping and publishing thread and its Python interface) and _native_intake.c (the
 * command intake: the thread's own cmd_wrench subscription and the queues to Python).
 * Not a public header: the library's interface is the NL_EXPORT functions.
 */
#ifndef HYDRO_NATIVE_LOOP_H
#define HYDRO_NATIVE_LOOP_H

#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <rcl/error_handling.h>
#include <rcl/guard_condition.h>
#include <rcl/publisher.h>
#include <rcl/subscription.h>
#include <rcl/types.h>
#include <rcl/wait.h>
#include <rcutils/allocator.h>
#include <rmw/serialized_message.h>
#include <rmw/types.h>

#include "_blockstep_layout.h"

#define NL_EXPORT __attribute__((visibility("default")))

typedef long long (*gen_tick_fn)(const hydro_block *block, const hydro_tick_args *args);

typedef struct {
  const rcl_publisher_t *pub;
  uint8_t *msg;
  size_t len;
  int64_t o_sec, o_nsec;
  int nf;
  int64_t *fields;     /* nf triples: byte offset, index into the flat row, count */
} gen_topic;

#define GEN_TOPICS 16
#define GEN_FRAME 256        /* the longest body frame the thread compares itself */
#define GEN_LOG 1024         /* commands the thread took and not booked yet */
#define GEN_FWD 256          /* messages passed on to the Python thread, not taken yet */
#define GEN_MSG 4096         /* the intake's first buffer (rmw grows it as needed) */

typedef struct {       /* a command message the thread took, or one it passes on */
  uint8_t *data;
  size_t len;
  int64_t t_ns, k, k_pub;
  int status;          /* taken: HYDRO_CMD_ACCEPTED or HYDRO_CMD_CLAMPED */
  double w[6];         /* taken: the wrench applied */
} gen_msg;

typedef struct {
  gen_msg *m;
  int cap, head, count;
} gen_queue;

typedef struct {
  pthread_mutex_t mu;
  pthread_cond_t cv;
  pthread_t th;
  int started, quit, dry;
  int armed, stop_req, inflight, idle, nonfinite, fast;
  const hydro_block *block;
  gen_tick_fn tick;
  hydro_tick_args args;
  double *flat;
  int64_t n_flat;
  int64_t k, state_step, spp, t0, dt, k_limit;
  double *wrench;      /* the held wrench of the hydro_block (6 doubles) */
  int cmd_pending, cmd_publish;
  int64_t cmd_k;
  double cmd_w[6];
  gen_topic topics[GEN_TOPICS];
  int n_topics;
  int64_t *r_step, *r_wall;
  double *r_rows;
  int r_cap, r_head, r_count;
  uint8_t *cap;        /* dry: the messages "published", back to back */
  size_t cap_len, cap_size;
  int64_t errors, max_work_ns;
  /* the command intake (gen_intake): the thread waits on the cmd_wrench subscription */
  int intake;
  const rcl_subscription_t *sub;
  rcl_guard_condition_t *gc;
  rcl_wait_set_t ws;
  rcl_serialized_message_t in;
  rmw_message_info_t info;   /* unread */
  int64_t intake_errors, taken_total;
  /* the policy of the commands it takes (gen_policy); others go to the Python thread */
  int pol_set, pol_publish;
  uint8_t frame[GEN_FRAME];
  size_t frame_len;
  double max_force, max_torque, timeout;
  gen_queue took, fwd;
  int64_t fwd_dropped;
  int rung, idle_note; /* for gen_wait: the Python thread's bell, the thread stopped itself */
} gen_t;

#define NL_INTERNAL __attribute__((visibility("hidden")))

/* _native_loop.c */
NL_INTERNAL int64_t now_ns(void);
NL_INTERNAL void gen_wake(gen_t *g);
NL_INTERNAL void gen_go_idle(gen_t *g);
NL_INTERNAL int64_t gen_take_command(gen_t *g, int64_t t_ns, const double *w, int publish,
                                     double timeout, int64_t *k_pub);
/* _native_intake.c */
NL_INTERNAL void gen_intake_wait(gen_t *g, int64_t until);
NL_INTERNAL void gen_intake_fini(gen_t *g);

#endif
