/*
 * The native loop's command intake (see _native_loop.c): the stepping thread waits on the
 * cmd_wrench rcl subscription with a guard condition (gen_intake_wait), takes each
 * message, applies a command it can take at once (gen_offer: CommandPolicy's accept
 * and clamp rules, the codes of the generated layout) and queues the others for the
 * Python thread (gen_wait, gen_next).
 */
#define _GNU_SOURCE

#include "_native_loop.h"

static int gen_push(gen_queue *q, const uint8_t *d, size_t len, int64_t t_ns) {
  if (q->count >= q->cap)
    return -1;
  gen_msg *m = &q->m[(q->head + q->count) % q->cap];
  m->data = malloc(len > 0 ? len : 1);
  if (m->data == NULL)
    return -1;
  memcpy(m->data, d, len);
  m->len = len;
  m->t_ns = t_ns;
  q->count++;
  return 0;
}

/*
 * A cmd_wrench message the thread may take itself: a little-endian CDR WrenchStamped of
 * consistent length (io/encoding/cdr_fast.decode_wrench), in the body frame or none, with finite
 * components (CommandPolicy.classify). Returns HYDRO_CMD_ACCEPTED or HYDRO_CMD_CLAMPED (to
 * the limits, as np.clip) with the wrench in w, or -1: the Python thread decides (a rejected or a
 * malformed message, or one it decodes otherwise).
 */
static int gen_classify(const gen_t *g, const uint8_t *d, size_t len, double *w) {
  if (!g->pol_set || len < 16 || d[0] != 0 || (d[1] != 1 && d[1] != 3))
    return -1;
  uint32_t n;
  memcpy(&n, d + 12, 4);
  if (n < 1 || (size_t)n > len - 16)
    return -1;
  size_t body = 12 + (size_t)n, off = body + (8 - body % 8) % 8;
  if (4 + off + 48 != len || d[16 + n - 1] != 0)
    return -1;
  if (n > 1 && ((size_t)n - 1 != g->frame_len || memcmp(d + 16, g->frame, g->frame_len) != 0))
    return -1;
  memcpy(w, d + 4 + off, 48);
  double mf = 0.0, mt = 0.0;
  for (int i = 0; i < 6; i++) {
    if (!isfinite(w[i]))
      return -1;
    double a = fabs(w[i]);
    if (i < 3 && a > mf)
      mf = a;
    if (i >= 3 && a > mt)
      mt = a;
  }
  if (mf <= g->max_force && mt <= g->max_torque)
    return HYDRO_CMD_ACCEPTED;
  for (int i = 0; i < 6; i++) {
    double lim = i < 3 ? g->max_force : g->max_torque;
    w[i] = w[i] < -lim ? -lim : (w[i] > lim ? lim : w[i]);
  }
  return HYDRO_CMD_CLAMPED;
}

/* One message received at t_ns (under the lock): taken as gen_command would, and logged for
 * the Python thread's books, or passed on to it (it takes over). */
static void gen_offer(gen_t *g, const uint8_t *d, size_t len, int64_t t_ns) {
  double w[6];
  int64_t k = -1, k_pub = 0;
  int status = gen_classify(g, d, len, w);
  if (status >= 0 && g->took.count < g->took.cap)
    k = gen_take_command(g, t_ns, w, g->pol_publish, g->timeout, &k_pub);
  if (k >= 0 && gen_push(&g->took, d, len, t_ns) == 0) {
    gen_msg *m = &g->took.m[(g->took.head + g->took.count - 1) % g->took.cap];
    m->k = k;
    m->k_pub = k_pub;
    m->status = status;
    memcpy(m->w, w, sizeof w);
    g->taken_total++;
    return;
  }
  if (k >= 0) {          /* taken but not logged (no memory): the Python thread takes over */
    g->cmd_pending = 0;
    gen_go_idle(g);
  }
  if (g->fwd.count >= g->fwd.cap) {       /* the oldest goes: the latest wins anyway */
    free(g->fwd.m[g->fwd.head].data);
    g->fwd.head = (g->fwd.head + 1) % g->fwd.cap;
    g->fwd.count--;
    g->fwd_dropped++;
  }
  if (gen_push(&g->fwd, d, len, t_ns) != 0)
    g->fwd_dropped++;
  /* the Python thread takes over (gen_wait) and takes this one first: a later command the
   * thread took itself would otherwise apply before it */
  if (g->armed && !g->idle)
    gen_go_idle(g);
  pthread_cond_broadcast(&g->cv);
}

/* The intake's wait (called and returning under the lock): until the time `until` (ns,
 * CLOCK_REALTIME; -1: until woken) or a message, which it takes and offers. */
NL_INTERNAL void gen_intake_wait(gen_t *g, int64_t until) {
  int64_t timeout = -1;
  if (until >= 0) {
    timeout = until - now_ns();
    if (timeout < 0)
      timeout = 0;
  }
  pthread_mutex_unlock(&g->mu);
  int ready = 0;
  rcl_ret_t rc = rcl_wait_set_clear(&g->ws);
  if (rc == RCL_RET_OK)
    rc = rcl_wait_set_add_subscription(&g->ws, g->sub, NULL);
  if (rc == RCL_RET_OK)
    rc = rcl_wait_set_add_guard_condition(&g->ws, g->gc, NULL);
  if (rc == RCL_RET_OK) {
    rc = rcl_wait(&g->ws, timeout);
    if (rc == RCL_RET_OK)
      ready = g->ws.subscriptions[0] != NULL;
    else if (rc == RCL_RET_TIMEOUT)
      rc = RCL_RET_OK;
  }
  if (rc != RCL_RET_OK) {      /* e.g. the context shut down: not a busy loop */
    rcl_reset_error();
    struct timespec ts = {0, 2000000};
    nanosleep(&ts, NULL);
  }
  while (ready) {
    g->in.buffer_length = 0;
    rcl_ret_t taken = rcl_take_serialized_message(g->sub, &g->in, &g->info, NULL);
    if (taken != RCL_RET_OK) {
      if (taken != RCL_RET_SUBSCRIPTION_TAKE_FAILED)     /* that one: none left */
        rc = taken;
      rcl_reset_error();
      break;
    }
    int64_t t = now_ns();
    pthread_mutex_lock(&g->mu);
    gen_offer(g, g->in.buffer, g->in.buffer_length, t);
    pthread_mutex_unlock(&g->mu);
  }
  pthread_mutex_lock(&g->mu);
  if (rc != RCL_RET_OK)
    g->intake_errors++;
}

/*
 * The intake: the thread itself waits on the rcl subscription `sub` (cmd_wrench, of a
 * subscription no executor waits on) and the guard condition `gc` (of the rcl context
 * `ctx`), takes each message as it arrives and hands a command it can take (gen_classify,
 * gen_take_command) to the step at once; the others go to the Python thread (gen_wait,
 * gen_next). A command then costs no interpreter wake-up before its step is published.
 * 0, or -1 if dry or an argument is NULL, -2 if already on, -3 if rcl refused.
 */
NL_EXPORT int gen_intake(void *p, const rcl_subscription_t *sub, rcl_guard_condition_t *gc,
               rcl_context_t *ctx) {
  gen_t *g = (gen_t *)p;
  if (g->dry || sub == NULL || gc == NULL || ctx == NULL)
    return -1;
  pthread_mutex_lock(&g->mu);
  if (g->intake) {
    pthread_mutex_unlock(&g->mu);
    return -2;
  }
  rcl_allocator_t alloc = rcl_get_default_allocator();
  g->ws = rcl_get_zero_initialized_wait_set();
  if (rcl_wait_set_init(&g->ws, 1, 1, 0, 0, 0, 0, ctx, alloc) != RCL_RET_OK) {
    rcl_reset_error();
    pthread_mutex_unlock(&g->mu);
    return -3;
  }
  g->in = rmw_get_zero_initialized_serialized_message();
  if (rmw_serialized_message_init(&g->in, GEN_MSG, &alloc) != RMW_RET_OK) {
    rcutils_reset_error();
    if (rcl_wait_set_fini(&g->ws) != RCL_RET_OK)
      rcl_reset_error();
    pthread_mutex_unlock(&g->mu);
    return -3;
  }
  g->info = rmw_get_zero_initialized_message_info();
  g->sub = sub;
  g->gc = gc;
  g->intake = 1;
  gen_wake(g);
  pthread_mutex_unlock(&g->mu);
  return 0;
}

/* The policy of the commands the thread takes itself (CommandPolicy: the body frame, the
 * limits, the timeout; publish_on_command). 0, or -3 if the frame is too long. */
NL_EXPORT int gen_policy(void *p, const uint8_t *frame, size_t frame_len, double max_force,
               double max_torque, double timeout, int publish) {
  gen_t *g = (gen_t *)p;
  pthread_mutex_lock(&g->mu);
  int ok = frame_len <= GEN_FRAME;
  if (ok) {
    memcpy(g->frame, frame, frame_len);
    g->frame_len = frame_len;
    g->max_force = max_force;
    g->max_torque = max_torque;
    g->timeout = timeout;
    g->pol_publish = publish;
  }
  g->pol_set = ok;
  pthread_mutex_unlock(&g->mu);
  return ok ? 0 : -3;
}

/* Offer one message received at t_ns, as the intake does (the tests). */
NL_EXPORT void gen_offer_message(void *p, const uint8_t *d, size_t len, int64_t t_ns) {
  gen_t *g = (gen_t *)p;
  pthread_mutex_lock(&g->mu);
  while (g->inflight)
    pthread_cond_wait(&g->cv, &g->mu);
  gen_offer(g, d, len, t_ns);
  gen_wake(g);             /* from another thread than the stepping one */
  pthread_mutex_unlock(&g->mu);
}

/* The Python thread's sleep: until `until` (CLOCK_REALTIME ns; -1: none), gen_ring, a message
 * passed on or the thread stopped by itself. Returns 1 (rung) | 2 (messages) | 4 (stopped). */
NL_EXPORT int gen_wait(void *p, int64_t until) {
  gen_t *g = (gen_t *)p;
  pthread_mutex_lock(&g->mu);
  while (!g->rung && !g->fwd.count && !g->idle_note) {
    if (until < 0) {
      pthread_cond_wait(&g->cv, &g->mu);
    } else {
      if (now_ns() >= until)
        break;
      struct timespec ts = {(time_t)(until / 1000000000LL), (long)(until % 1000000000LL)};
      pthread_cond_timedwait(&g->cv, &g->mu, &ts);
    }
  }
  int r = (g->rung ? 1 : 0) | (g->fwd.count ? 2 : 0) | (g->idle_note ? 4 : 0);
  g->rung = g->idle_note = 0;
  pthread_mutex_unlock(&g->mu);
  return r;
}

/* Wake gen_wait (any thread). */
NL_EXPORT void gen_ring(void *p) {
  gen_t *g = (gen_t *)p;
  pthread_mutex_lock(&g->mu);
  g->rung = 1;
  pthread_cond_broadcast(&g->cv);
  pthread_mutex_unlock(&g->mu);
}

/*
 * The oldest message of the commands taken (which 0) or passed on (1): its bytes into buf
 * (cap bytes), meta = [receipt ns, step, last step published before it, status] and the
 * wrench applied in w (taken). Returns its length, -1 if none, or -(length) - 2 if buf is too
 * small (the message stays).
 */
NL_EXPORT int64_t gen_next(void *p, int which, uint8_t *buf, size_t cap, int64_t *meta,
                           double *w) {
  gen_t *g = (gen_t *)p;
  gen_queue *q = which ? &g->fwd : &g->took;
  pthread_mutex_lock(&g->mu);
  if (q->count == 0) {
    pthread_mutex_unlock(&g->mu);
    return -1;
  }
  gen_msg *m = &q->m[q->head];
  int64_t len = (int64_t)m->len;
  if (m->len > cap) {
    pthread_mutex_unlock(&g->mu);
    return -len - 2;
  }
  memcpy(buf, m->data, m->len);
  meta[0] = m->t_ns;
  meta[1] = m->k;
  meta[2] = m->k_pub;
  meta[3] = m->status;
  memcpy(w, m->w, sizeof m->w);
  free(m->data);
  memset(m, 0, sizeof *m);
  q->head = (q->head + 1) % q->cap;
  q->count--;
  pthread_mutex_unlock(&g->mu);
  return len;
}

/* Free the intake's wait set, message buffer and queues (after the thread is gone). */
NL_INTERNAL void gen_intake_fini(gen_t *g) {
  if (g->intake) {
    if (rcl_wait_set_fini(&g->ws) != RCL_RET_OK)
      rcl_reset_error();
    if (rmw_serialized_message_fini(&g->in) != RMW_RET_OK)
      rcutils_reset_error();
  }
  gen_queue *qs[2] = {&g->took, &g->fwd};
  for (int i = 0; i < 2; i++) {
    for (int j = 0; j < qs[i]->count; j++)
      free(qs[i]->m[(qs[i]->head + j) % qs[i]->cap].data);
    free(qs[i]->m);
  }
}
