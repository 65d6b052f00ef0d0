/*
 * The live node's outbox: CDR messages published at their deadlines by a native thread.
 *
 * Plain C, loaded with ctypes by hydroelastic_ros/ros/outbox.py (no Python headers, like
 * core/_blockstep.c). The node computes its outputs ahead (ros/lookahead.py) and pushes each
 * output step here: its time on the node clock (CLOCK_REALTIME, as time.time_ns) and its
 * messages, each a serialized message and the rcl_publisher_t of its topic (rclpy's
 * Publisher.handle.pointer). A thread sleeps to each step's time and publishes its messages
 * with rcl_publish_serialized_message, found at run time in the librcl.so that rclpy loaded,
 * so nothing links against ROS here. The Python thread then wakes once per batch instead of
 * once per output step: on this class of machine each wake-up of the interpreter costs
 * several times its work. ob_cancel stops it between two steps and tells the last step
 * published, so that a command or a parameter change can take over from there.
 *
 * "dry" outboxes publish nothing and only record the times (the tests).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* rcl_serialized_message_t is rcutils_uint8_array_t: buffer, length, capacity, allocator
 * (rcutils_allocator_t: four function pointers and a state pointer) */
typedef struct { void *allocate, *deallocate, *reallocate, *zero_allocate, *state; } ob_alloc;
typedef struct {
  uint8_t *buffer;
  size_t buffer_length;
  size_t buffer_capacity;
  ob_alloc allocator;
} ob_serialized;
typedef int (*ob_publish_fn)(const void *, const ob_serialized *, void *);

typedef struct {
  int64_t t_ns, step;
  int n;
  void **pubs;
  size_t *lens;
  uint8_t *data;     /* the n messages, back to back */
} ob_entry;

typedef struct {
  pthread_mutex_t mu;
  pthread_cond_t cv;
  ob_entry *ring;
  int cap, head, count;
  int inflight;
  int64_t last_step;
  int has_last;
  int64_t *done;     /* pairs (step, wall ns) published since the last drain */
  int done_n, done_cap;
  int stop, started;
  int64_t errors;
  pthread_t th;
  ob_publish_fn publish;
} ob_t;

static int64_t now_ns(void) {
  struct timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

static void free_entry(ob_entry *e) {
  free(e->pubs);
  free(e->lens);
  free(e->data);
  memset(e, 0, sizeof *e);
}

static void *run(void *arg) {
  ob_t *ob = (ob_t *)arg;
  pthread_mutex_lock(&ob->mu);
  while (!ob->stop) {
    if (ob->count == 0) {
      pthread_cond_wait(&ob->cv, &ob->mu);
      continue;
    }
    ob_entry *h = &ob->ring[ob->head];
    if (now_ns() < h->t_ns) {
      struct timespec ts = {(time_t)(h->t_ns / 1000000000LL), (long)(h->t_ns % 1000000000LL)};
      pthread_cond_timedwait(&ob->cv, &ob->mu, &ts);
      continue;        /* a push, a cancel or the time: look again */
    }
    ob_entry e = *h;
    memset(h, 0, sizeof *h);
    ob->head = (ob->head + 1) % ob->cap;
    ob->count--;
    ob->inflight = 1;
    pthread_mutex_unlock(&ob->mu);
    int64_t errors = 0;
    size_t off = 0;
    for (int i = 0; i < e.n; i++) {
      if (ob->publish != NULL) {
        ob_serialized m;
        memset(&m, 0, sizeof m);
        m.buffer = e.data + off;
        m.buffer_length = m.buffer_capacity = e.lens[i];
        if (ob->publish(e.pubs[i], &m, NULL) != 0)
          errors++;
      }
      off += e.lens[i];
    }
    int64_t wall = now_ns();
    int64_t step = e.step;
    free_entry(&e);
    pthread_mutex_lock(&ob->mu);
    ob->errors += errors;
    if (ob->done_n == ob->done_cap) {
      int cap = ob->done_cap ? 2 * ob->done_cap : 256;
      int64_t *d = realloc(ob->done, sizeof(int64_t) * 2 * (size_t)cap);
      if (d != NULL) {
        ob->done = d;
        ob->done_cap = cap;
      }
    }
    if (ob->done_n < ob->done_cap) {
      ob->done[2 * ob->done_n] = step;
      ob->done[2 * ob->done_n + 1] = wall;
      ob->done_n++;
    }
    ob->last_step = step;
    ob->has_last = 1;
    ob->inflight = 0;
    pthread_cond_broadcast(&ob->cv);
  }
  pthread_mutex_unlock(&ob->mu);
  return NULL;
}

/* rcl_publish_serialized_message of the librcl.so that rclpy loaded into *fn (NULL when dry):
 * 0, or -1 if it is not there. */
static int find_publish(int dry, ob_publish_fn *fn) {
  *fn = NULL;
  if (dry)
    return 0;
  void *lib = dlopen("librcl.so", RTLD_NOW | RTLD_NOLOAD);
  if (lib == NULL)
    return -1;
  *fn = (ob_publish_fn)dlsym(lib, "rcl_publish_serialized_message");
  return *fn != NULL ? 0 : -1;
}

/* A new outbox of `capacity` steps; NULL if librcl (not dry) or memory is missing. */
void *ob_create(int capacity, int dry) {
  if (capacity < 1)
    return NULL;
  ob_publish_fn fn = NULL;
  if (find_publish(dry, &fn) != 0)
    return NULL;
  ob_t *ob = calloc(1, sizeof *ob);
  if (ob == NULL)
    return NULL;
  ob->ring = calloc((size_t)capacity, sizeof(ob_entry));
  if (ob->ring == NULL) {
    free(ob);
    return NULL;
  }
  ob->cap = capacity;
  ob->publish = fn;
  pthread_mutex_init(&ob->mu, NULL);
  pthread_cond_init(&ob->cv, NULL);
  if (pthread_create(&ob->th, NULL, run, ob) != 0) {
    free(ob->ring);
    free(ob);
    return NULL;
  }
  ob->started = 1;
  return ob;
}

/* Queue one step: 0, or -1 when full, -2 out of memory, -3 not after the last step queued. */
int ob_push(void *p, int64_t t_ns, int64_t step, int n, void **pubs, const uint8_t **datas,
            const size_t *lens) {
  ob_t *ob = (ob_t *)p;
  size_t total = 0;
  for (int i = 0; i < n; i++)
    total += lens[i];
  ob_entry e;
  memset(&e, 0, sizeof e);
  e.t_ns = t_ns;
  e.step = step;
  e.n = n;
  e.pubs = malloc(sizeof(void *) * (size_t)(n > 0 ? n : 1));
  e.lens = malloc(sizeof(size_t) * (size_t)(n > 0 ? n : 1));
  e.data = malloc(total > 0 ? total : 1);
  if (e.pubs == NULL || e.lens == NULL || e.data == NULL) {
    free_entry(&e);
    return -2;
  }
  size_t off = 0;
  for (int i = 0; i < n; i++) {
    e.pubs[i] = pubs[i];
    e.lens[i] = lens[i];
    memcpy(e.data + off, datas[i], lens[i]);
    off += lens[i];
  }
  pthread_mutex_lock(&ob->mu);
  int rc = 0;
  if (ob->count == ob->cap) {
    rc = -1;
  } else if (ob->count > 0 &&
             ob->ring[(ob->head + ob->count - 1) % ob->cap].step >= step) {
    rc = -3;
  } else {
    ob->ring[(ob->head + ob->count) % ob->cap] = e;
    ob->count++;
    pthread_cond_broadcast(&ob->cv);
  }
  pthread_mutex_unlock(&ob->mu);
  if (rc != 0)
    free_entry(&e);
  return rc;
}

/* Drop every step not published yet (after the one being published, if any). Returns 1 and
 * the last step published in *last, or 0 if none ever was. */
int ob_cancel(void *p, int64_t *last) {
  ob_t *ob = (ob_t *)p;
  pthread_mutex_lock(&ob->mu);
  while (ob->count > 0) {
    free_entry(&ob->ring[ob->head]);
    ob->head = (ob->head + 1) % ob->cap;
    ob->count--;
  }
  while (ob->inflight)
    pthread_cond_wait(&ob->cv, &ob->mu);
  int has = ob->has_last;
  *last = ob->last_step;
  pthread_mutex_unlock(&ob->mu);
  return has;
}

/* Copy up to `max` (step, wall ns) pairs published since the last drain; their number. */
int ob_drain(void *p, int64_t *out, int max) {
  ob_t *ob = (ob_t *)p;
  pthread_mutex_lock(&ob->mu);
  int n = ob->done_n < max ? ob->done_n : max;
  memcpy(out, ob->done, sizeof(int64_t) * 2 * (size_t)n);
  memmove(ob->done, ob->done + 2 * n, sizeof(int64_t) * 2 * (size_t)(ob->done_n - n));
  ob->done_n -= n;
  pthread_mutex_unlock(&ob->mu);
  return n;
}

/* Steps queued and not published yet. */
int ob_pending(void *p) {
  ob_t *ob = (ob_t *)p;
  pthread_mutex_lock(&ob->mu);
  int n = ob->count + ob->inflight;
  pthread_mutex_unlock(&ob->mu);
  return n;
}

/* rcl_publish_serialized_message calls that failed so far. */
int64_t ob_errors(void *p) {
  ob_t *ob = (ob_t *)p;
  pthread_mutex_lock(&ob->mu);
  int64_t n = ob->errors;
  pthread_mutex_unlock(&ob->mu);
  return n;
}

/* Stop the thread (the step being published is finished), free everything. */
void ob_destroy(void *p) {
  ob_t *ob = (ob_t *)p;
  if (ob == NULL)
    return;
  pthread_mutex_lock(&ob->mu);
  ob->stop = 1;
  pthread_cond_broadcast(&ob->cv);
  pthread_mutex_unlock(&ob->mu);
  if (ob->started)
    pthread_join(ob->th, NULL);
  while (ob->count > 0) {
    free_entry(&ob->ring[ob->head]);
    ob->head = (ob->head + 1) % ob->cap;
    ob->count--;
  }
  pthread_mutex_destroy(&ob->mu);
  pthread_cond_destroy(&ob->cv);
  free(ob->done);
  free(ob->ring);
  free(ob);
}

/*
 * The native stepper: between two commands, a C thread steps the model to each publish step,
 * encodes the output topics and publishes them, with no Python at all.
 *
 * On this class of machine a wake-up of the interpreter after a 4 ms sleep costs several
 * times its work (cold caches), so the live node's steady state is done here: the thread
 * sleeps to the time of publish step P, calls the compiled stepper's hydro_block_tick (in
 * core/_blockstep.c, passed as a function pointer with a hydro_block of its own buffers) for
 * the steps up to P, fills each topic's CDR template (stamp and float64 fields copied from
 * the state and outputs), publishes it and keeps the row of P for the Python thread, which
 * wakes a few times a second to take the rows (gen_drain) for its bookkeeping and the
 * recording. It stops by itself before a publish step at or past k_limit (the command
 * timeout: the Python thread takes that step), when its ring of rows is full, or on a
 * non-finite state (not published; the Python thread applies the non-finite policy). gen_stop
 * stops it between two steps; the state is then that of the last step it stepped to.
 */
typedef long long (*gen_tick_fn)(const void *block, const void *args);
typedef struct {       /* hydro_tick_args of core/_blockstep_layout.h */
  long long n;
  const double *rows;
  double *state;
  double *out;
} gen_tick_args;

typedef struct {
  void *pub;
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

/* rcl_wait_set_t (rcl/wait.h): the entity arrays and their sizes, then the impl pointer */
typedef struct {
  const void **subs;
  size_t n_subs;
  const void **gcs;
  size_t n_gcs;
  const void **timers;
  size_t n_timers;
  const void **clients;
  size_t n_clients;
  const void **services;
  size_t n_services;
  const void **events;
  size_t n_events;
  void *impl;
} gen_wait_set;

typedef struct {       /* the rcl functions of the intake, found in librcl.so / librcutils.so */
  ob_alloc (*allocator)(void);
  int (*init)(gen_wait_set *, size_t, size_t, size_t, size_t, size_t, size_t, void *, ob_alloc);
  int (*fini)(gen_wait_set *);
  int (*clear)(gen_wait_set *);
  int (*add_sub)(gen_wait_set *, const void *, size_t *);
  int (*add_gc)(gen_wait_set *, const void *, size_t *);
  int (*wait)(gen_wait_set *, int64_t);
  int (*take)(const void *, ob_serialized *, void *, void *);
  int (*trigger)(void *);
} gen_rcl;

typedef struct {       /* a command message the thread took, or one it passes on */
  uint8_t *data;
  size_t len;
  int64_t t_ns, k, k_pub;
  int status;          /* taken: 0 accepted, 1 clamped */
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
  int started, quit;
  int armed, stop_req, inflight, idle, nonfinite, fast;
  ob_publish_fn publish;
  const void *block;
  gen_tick_fn tick;
  gen_tick_args args;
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
  void *sub, *gc;
  gen_rcl rcl;
  gen_wait_set ws;
  ob_serialized in;
  uint8_t info[512];   /* rmw_message_info_t, unread */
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

static void gen_put_i32(uint8_t *p, int64_t v) {
  int32_t x = (int32_t)v;
  memcpy(p, &x, 4);
}

static void gen_put_u32(uint8_t *p, int64_t v) {
  uint32_t x = (uint32_t)v;
  memcpy(p, &x, 4);
}

/*
 * The first step whose start time is past the timeout of a command held from step kc: the
 * float test of Runner.timeout_step_after and CommandPolicy.effective, operation by operation
 * (the start is an estimate; the two loops make it the smallest k that passes).
 */
static int64_t gen_timeout_step(int64_t kc, int64_t dt, double timeout) {
  const double held = (double)(kc * dt) * 1e-9;
  int64_t k = (int64_t)floor((held + timeout) * 1e9 / (double)dt);
  if (k < 0)
    k = 0;
  while ((double)(k * dt) * 1e-9 - held <= timeout + 1e-12)
    k++;
  while (k > 0 && (double)((k - 1) * dt) * 1e-9 - held > timeout + 1e-12)
    k--;
  return k;
}

/* Wake the stepping thread (under the lock): it waits on the condition or, with the intake,
 * in rcl_wait on the guard condition too. */
static void gen_wake(gen_t *g) {
  pthread_cond_broadcast(&g->cv);
  if (g->intake)
    g->rcl.trigger(g->gc);
}

/* The thread stops by itself (under the lock): the Python thread takes over (gen_wait). */
static void gen_go_idle(gen_t *g) {
  g->idle = 1;
  g->idle_note = 1;
  pthread_cond_broadcast(&g->cv);
}

/* gen_command under the lock, without waiting for the step in progress and without waking
 * the thread (see gen_command). */
static int64_t gen_take_command(gen_t *g, int64_t t_ns, const double *w, int publish,
                                double timeout, int64_t *k_pub) {
  if (!g->armed || g->idle || g->stop_req || g->cmd_pending || g->inflight)
    return -1;
  int64_t d = t_ns - g->t0, k = d > 0 ? (d + g->dt - 1) / g->dt : 0;
  if (k <= g->k)
    k = g->k + 1;
  if (g->k_limit >= 0 && k > g->k_limit)     /* after the held command's timeout */
    return -1;
  g->cmd_k = k;
  memcpy(g->cmd_w, w, sizeof g->cmd_w);
  g->cmd_publish = publish;
  g->cmd_pending = 1;
  g->k_limit = gen_timeout_step(k, g->dt, timeout);
  *k_pub = g->k;
  return k;
}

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
 * consistent length (io/cdr_fast.decode_wrench), in the body frame or none, with finite
 * components (CommandPolicy.classify). Returns 0 (accepted) or 1 (clamped to the limits,
 * as np.clip) with the wrench in w, or -1: the Python thread decides (a rejected or a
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
    return 0;
  for (int i = 0; i < 6; i++) {
    double lim = i < 3 ? g->max_force : g->max_torque;
    w[i] = w[i] < -lim ? -lim : (w[i] > lim ? lim : w[i]);
  }
  return 1;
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
static void gen_intake_wait(gen_t *g, int64_t until) {
  int64_t timeout = -1;
  if (until >= 0) {
    timeout = until - now_ns();
    if (timeout < 0)
      timeout = 0;
  }
  pthread_mutex_unlock(&g->mu);
  int ready = 0, rc = g->rcl.clear(&g->ws);
  if (rc == 0)
    rc = g->rcl.add_sub(&g->ws, g->sub, NULL);
  if (rc == 0)
    rc = g->rcl.add_gc(&g->ws, g->gc, NULL);
  if (rc == 0) {
    rc = g->rcl.wait(&g->ws, timeout);
    if (rc == 0)
      ready = g->ws.subs[0] != NULL;
    else if (rc == 2)          /* RCL_RET_TIMEOUT */
      rc = 0;
  }
  if (rc != 0) {               /* e.g. the context shut down: not a busy loop */
    struct timespec ts = {0, 2000000};
    nanosleep(&ts, NULL);
  }
  while (ready) {
    g->in.buffer_length = 0;
    int taken = g->rcl.take(g->sub, &g->in, g->info, NULL);
    if (taken != 0) {
      if (taken != 401)        /* RCL_RET_SUBSCRIPTION_TAKE_FAILED: none left */
        rc = taken;
      break;
    }
    int64_t t = now_ns();
    pthread_mutex_lock(&g->mu);
    gen_offer(g, g->in.buffer, g->in.buffer_length, t);
    pthread_mutex_unlock(&g->mu);
  }
  pthread_mutex_lock(&g->mu);
  if (rc != 0)
    g->intake_errors++;
}

/* one output step P (called without the lock): step (the wrench w from step kc, if w), encode,
 * publish, keep the row */
static int gen_one(gen_t *g, int64_t P, int64_t kc, const double *w) {
  const int64_t t_ns = g->t0 + P * g->dt;
  int64_t w0 = now_ns();
  int finite;
  if (w != NULL) {
    g->args.n = kc - g->k;
    finite = (int)g->tick(g->block, &g->args);
    memcpy(g->wrench, w, sizeof(double) * 6);
    g->args.n = P - kc;
    finite = (int)g->tick(g->block, &g->args) && finite;
  } else {
    g->args.n = P - g->k;
    finite = (int)g->tick(g->block, &g->args);
  }
  if (!finite)
    return 0;
  int64_t sec = t_ns / 1000000000LL, nsec = t_ns % 1000000000LL;
  if (nsec < 0) {
    nsec += 1000000000LL;
    sec -= 1;
  }
  int64_t errors = 0;
  for (int i = 0; i < g->n_topics; i++) {
    gen_topic *tp = &g->topics[i];
    gen_put_i32(tp->msg + tp->o_sec, sec);
    gen_put_u32(tp->msg + tp->o_nsec, nsec);
    for (int f = 0; f < tp->nf; f++) {
      const int64_t *fd = tp->fields + 3 * f;
      memcpy(tp->msg + fd[0], g->flat + fd[1], sizeof(double) * (size_t)fd[2]);
    }
    if (g->publish != NULL) {
      ob_serialized m;
      memset(&m, 0, sizeof m);
      m.buffer = tp->msg;
      m.buffer_length = m.buffer_capacity = tp->len;
      if (g->publish(tp->pub, &m, NULL) != 0)
        errors++;
    } else {
      if (g->cap_len + tp->len > g->cap_size) {
        size_t sz = g->cap_size ? 2 * g->cap_size : 65536;
        while (sz < g->cap_len + tp->len)
          sz *= 2;
        uint8_t *c = realloc(g->cap, sz);
        if (c != NULL) {
          g->cap = c;
          g->cap_size = sz;
        }
      }
      if (g->cap_len + tp->len <= g->cap_size) {
        memcpy(g->cap + g->cap_len, tp->msg, tp->len);
        g->cap_len += tp->len;
      }
    }
  }
  int64_t wall = now_ns();
  pthread_mutex_lock(&g->mu);
  int at = (g->r_head + g->r_count) % g->r_cap;
  g->r_step[at] = P;
  g->r_wall[at] = wall;
  memcpy(g->r_rows + (size_t)at * (size_t)g->n_flat, g->flat, sizeof(double) * (size_t)g->n_flat);
  g->r_count++;
  g->errors += errors;
  if (wall - w0 > g->max_work_ns)
    g->max_work_ns = wall - w0;
  pthread_mutex_unlock(&g->mu);
  return 1;
}

static void *gen_run(void *arg) {
  gen_t *g = (gen_t *)arg;
  pthread_mutex_lock(&g->mu);
  while (!g->quit) {
    int64_t until = -1;          /* not stepping: until woken (or a message) */
    if (g->armed && !g->idle && !g->stop_req) {
      int64_t P = (g->k / g->spp + 1) * g->spp;
      int cmd = g->cmd_pending && g->cmd_k <= P;
      if (cmd && g->cmd_publish)
        P = g->cmd_k;            /* the command's step, published at once */
      if (!cmd && ((g->k_limit >= 0 && P >= g->k_limit) || g->r_count >= g->r_cap)) {
        gen_go_idle(g);          /* the Python thread takes over */
        continue;
      }
      int64_t t_ns = g->t0 + P * g->dt;
      if (!g->fast && !(cmd && g->cmd_publish) && now_ns() < t_ns) {
        until = t_ns;
      } else {
        double w[6];
        int64_t kc = g->cmd_k;
        if (cmd) {
          memcpy(w, g->cmd_w, sizeof w);
          g->cmd_pending = 0;
        }
        g->inflight = 1;
        pthread_mutex_unlock(&g->mu);
        int ok = gen_one(g, P, kc, cmd ? w : NULL);
        pthread_mutex_lock(&g->mu);
        g->state_step = P;
        g->inflight = 0;
        if (ok) {
          g->k = P;
        } else {
          g->nonfinite = 1;
          gen_go_idle(g);
        }
        pthread_cond_broadcast(&g->cv);
        continue;
      }
    }
    /* a stop, a command, a message or the time: look again */
    if (g->intake) {
      gen_intake_wait(g, until);
    } else if (until < 0) {
      pthread_cond_wait(&g->cv, &g->mu);
    } else {
      struct timespec ts = {(time_t)(until / 1000000000LL), (long)(until % 1000000000LL)};
      pthread_cond_timedwait(&g->cv, &g->mu, &ts);
    }
  }
  pthread_mutex_unlock(&g->mu);
  return NULL;
}

/* A native stepper with a ring of `ring` rows; NULL if librcl (not dry) or memory is missing. */
void *gen_create(int ring, int dry) {
  if (ring < 1)
    return NULL;
  ob_publish_fn fn = NULL;
  if (find_publish(dry, &fn) != 0)
    return NULL;
  gen_t *g = calloc(1, sizeof *g);
  if (g == NULL)
    return NULL;
  g->publish = fn;
  g->r_cap = ring;
  g->r_step = calloc((size_t)ring, sizeof(int64_t));
  g->r_wall = calloc((size_t)ring, sizeof(int64_t));
  g->took.m = calloc(GEN_LOG, sizeof(gen_msg));
  g->fwd.m = calloc(GEN_FWD, sizeof(gen_msg));
  g->took.cap = GEN_LOG;
  g->fwd.cap = GEN_FWD;
  pthread_mutex_init(&g->mu, NULL);
  pthread_cond_init(&g->cv, NULL);
  if (g->r_step == NULL || g->r_wall == NULL || g->took.m == NULL || g->fwd.m == NULL ||
      pthread_create(&g->th, NULL, gen_run, g) != 0) {
    free(g->r_step);
    free(g->r_wall);
    free(g->took.m);
    free(g->fwd.m);
    free(g);
    return NULL;
  }
  g->started = 1;
  return g;
}

static void gen_free_topics(gen_t *g) {
  for (int i = 0; i < g->n_topics; i++) {
    free(g->topics[i].msg);
    free(g->topics[i].fields);
  }
  memset(g->topics, 0, sizeof g->topics);
  g->n_topics = 0;
}

/*
 * Start stepping (the thread must be stopped): the hydro_block `block` (its state buffers
 * hold the state at step k, the last one published), hydro_block_tick `tick`, the output
 * matrices `rows`, the flat row buffer (n_flat doubles: state of `width`, then the outputs),
 * the clock (t0 + step dt), spp steps per publish, k_limit (-1: none) and the topics: per
 * topic its publisher, template, stamp offsets and nf[i] field triples. `fast`: no sleeping
 * (dry tests). 0, or -1 if running, -2 out of memory, -3 bad arguments.
 */
int gen_arm(void *p, const void *block, void *tick, double *wrench, const double *rows,
            double *flat,
            int64_t width, int64_t n_flat, int64_t k, int64_t spp, int64_t t0, int64_t dt,
            int64_t k_limit, int fast, int n_topics, void **pubs, const uint8_t **templates,
            const size_t *lens, const int64_t *o_sec, const int64_t *o_nsec, const int *nf,
            const int64_t *fields) {
  gen_t *g = (gen_t *)p;
  if (n_topics < 0 || n_topics > GEN_TOPICS || spp < 1 || dt < 1 || width < 13 ||
      n_flat < width || tick == NULL || block == NULL || wrench == NULL)
    return -3;
  pthread_mutex_lock(&g->mu);
  if (g->armed) {
    pthread_mutex_unlock(&g->mu);
    return -1;
  }
  if (g->n_flat != n_flat) {
    free(g->r_rows);
    g->r_rows = malloc(sizeof(double) * (size_t)n_flat * (size_t)g->r_cap);
    g->n_flat = g->r_rows != NULL ? n_flat : 0;
    if (g->r_rows == NULL) {
      pthread_mutex_unlock(&g->mu);
      return -2;
    }
  }
  gen_free_topics(g);
  const int64_t *fd = fields;
  for (int i = 0; i < n_topics; i++) {
    gen_topic *tp = &g->topics[i];
    tp->pub = pubs[i];
    tp->len = lens[i];
    tp->o_sec = o_sec[i];
    tp->o_nsec = o_nsec[i];
    tp->nf = nf[i];
    tp->msg = malloc(lens[i] > 0 ? lens[i] : 1);
    tp->fields = malloc(sizeof(int64_t) * 3 * (size_t)(nf[i] > 0 ? nf[i] : 1));
    g->n_topics = i + 1;
    if (tp->msg == NULL || tp->fields == NULL) {
      gen_free_topics(g);
      pthread_mutex_unlock(&g->mu);
      return -2;
    }
    memcpy(tp->msg, templates[i], lens[i]);
    for (int f = 0; f < nf[i]; f++, fd += 3) {
      if (fd[0] < 0 || fd[1] < 0 || fd[2] < 0 || (size_t)(fd[0] + 8 * fd[2]) > lens[i] ||
          fd[1] + fd[2] > n_flat || o_sec[i] < 0 || (size_t)(o_sec[i] + 4) > lens[i] ||
          o_nsec[i] < 0 || (size_t)(o_nsec[i] + 4) > lens[i]) {
        gen_free_topics(g);
        pthread_mutex_unlock(&g->mu);
        return -3;
      }
      memcpy(tp->fields + 3 * f, fd, sizeof(int64_t) * 3);
    }
  }
  g->block = block;
  g->tick = (gen_tick_fn)tick;
  g->wrench = wrench;
  g->cmd_pending = 0;
  g->args.rows = rows;
  g->args.state = flat;
  g->args.out = flat + width;
  g->flat = flat;
  g->k = g->state_step = k;
  g->spp = spp;
  g->t0 = t0;
  g->dt = dt;
  g->k_limit = k_limit;
  g->fast = fast;
  g->idle = g->nonfinite = g->stop_req = 0;
  g->max_work_ns = 0;
  g->idle_note = 0;
  g->armed = 1;
  gen_wake(g);
  pthread_mutex_unlock(&g->mu);
  return 0;
}

/* Stop stepping (after the step in progress) and wait for it. out[0]: the last step published,
 * out[1]: the step the state is at, out[2]: 1 if that state is not finite (not published). */
void gen_stop(void *p, int64_t *out) {
  gen_t *g = (gen_t *)p;
  pthread_mutex_lock(&g->mu);
  g->stop_req = 1;
  gen_wake(g);
  while (g->inflight)
    pthread_cond_wait(&g->cv, &g->mu);
  g->armed = 0;
  g->cmd_pending = 0;
  out[0] = g->k;
  out[1] = g->state_step;
  out[2] = g->nonfinite;
  pthread_mutex_unlock(&g->mu);
}

/*
 * A command received at t_ns (CLOCK_REALTIME) with the wrench w, for the running thread: it
 * takes effect at the first step boundary at or after t_ns that is after the last step
 * published, and with `publish` that step is published at once. Its timeout (`timeout` s,
 * gen_timeout_step) becomes the step limit. Returns that step and the last step published
 * in *k_pub, or -1 if the thread is not running, still has a command to apply, or the step
 * is past the held command's timeout (the Python thread then takes over).
 */
int64_t gen_command(void *p, int64_t t_ns, const double *w, int publish, double timeout,
                    int64_t *k_pub) {
  gen_t *g = (gen_t *)p;
  pthread_mutex_lock(&g->mu);
  while (g->inflight)
    pthread_cond_wait(&g->cv, &g->mu);
  int64_t k = gen_take_command(g, t_ns, w, publish, timeout, k_pub);
  if (k >= 0)
    gen_wake(g);
  pthread_mutex_unlock(&g->mu);
  return k;
}

/* Take up to `max` rows published since the last drain, in order: their number. */
int gen_drain(void *p, int64_t *steps, int64_t *walls, double *rows, int max) {
  gen_t *g = (gen_t *)p;
  pthread_mutex_lock(&g->mu);
  int n = g->r_count < max ? g->r_count : max;
  for (int i = 0; i < n; i++) {
    int at = (g->r_head + i) % g->r_cap;
    steps[i] = g->r_step[at];
    walls[i] = g->r_wall[at];
    memcpy(rows + (size_t)i * (size_t)g->n_flat, g->r_rows + (size_t)at * (size_t)g->n_flat,
           sizeof(double) * (size_t)g->n_flat);
  }
  g->r_head = (g->r_head + n) % g->r_cap;
  g->r_count -= n;
  pthread_mutex_unlock(&g->mu);
  return n;
}

/* out: [armed, idle (stopped by itself), rows waiting, failed publishes, the longest step's
 * work since armed (ns), the step limit, commands taken by the intake in all, messages passed
 * on and dropped (the queue full), intake errors, intake on] */
void gen_status(void *p, int64_t *out) {
  gen_t *g = (gen_t *)p;
  pthread_mutex_lock(&g->mu);
  out[0] = g->armed;
  out[1] = g->idle;
  out[2] = g->r_count;
  out[3] = g->errors;
  out[4] = g->max_work_ns;
  out[5] = g->k_limit;
  out[6] = g->taken_total;
  out[7] = g->fwd_dropped;
  out[8] = g->intake_errors;
  out[9] = g->intake;
  pthread_mutex_unlock(&g->mu);
}

/*
 * The intake: the thread itself waits on the rcl subscription `sub` (cmd_wrench, rclpy's
 * _rclpy.Subscription.pointer, not added to any executor) and the guard condition `gc` (of
 * the rcl context `ctx`), takes each message as it arrives and hands a command it can take
 * (gen_classify, gen_take_command) to the step at once; the others go to the Python thread
 * (gen_wait, gen_next). A command then costs no interpreter wake-up before its step is
 * published. 0, or -1 if rcl is missing (or dry), -2 if already on, -3 if rcl refused.
 */
int gen_intake(void *p, void *sub, void *gc, void *ctx) {
  gen_t *g = (gen_t *)p;
  if (g->publish == NULL || sub == NULL || gc == NULL || ctx == NULL)
    return -1;
  void *rcl = dlopen("librcl.so", RTLD_NOW | RTLD_NOLOAD);
  void *ru = dlopen("librcutils.so", RTLD_NOW | RTLD_NOLOAD);
  if (rcl == NULL || ru == NULL)
    return -1;
  gen_rcl f;
  *(void **)&f.allocator = dlsym(ru, "rcutils_get_default_allocator");
  *(void **)&f.init = dlsym(rcl, "rcl_wait_set_init");
  *(void **)&f.fini = dlsym(rcl, "rcl_wait_set_fini");
  *(void **)&f.clear = dlsym(rcl, "rcl_wait_set_clear");
  *(void **)&f.add_sub = dlsym(rcl, "rcl_wait_set_add_subscription");
  *(void **)&f.add_gc = dlsym(rcl, "rcl_wait_set_add_guard_condition");
  *(void **)&f.wait = dlsym(rcl, "rcl_wait");
  *(void **)&f.take = dlsym(rcl, "rcl_take_serialized_message");
  *(void **)&f.trigger = dlsym(rcl, "rcl_trigger_guard_condition");
  if (!f.allocator || !f.init || !f.fini || !f.clear || !f.add_sub || !f.add_gc || !f.wait ||
      !f.take || !f.trigger)
    return -1;
  pthread_mutex_lock(&g->mu);
  if (g->intake) {
    pthread_mutex_unlock(&g->mu);
    return -2;
  }
  ob_alloc a = f.allocator();
  memset(&g->ws, 0, sizeof g->ws);
  if (f.init(&g->ws, 1, 1, 0, 0, 0, 0, ctx, a) != 0) {
    pthread_mutex_unlock(&g->mu);
    return -3;
  }
  memset(&g->in, 0, sizeof g->in);
  g->in.buffer = ((void *(*)(size_t, void *))a.allocate)(4096, a.state);
  if (g->in.buffer == NULL) {
    f.fini(&g->ws);
    pthread_mutex_unlock(&g->mu);
    return -3;
  }
  g->in.buffer_capacity = 4096;
  g->in.allocator = a;
  g->rcl = f;
  g->sub = sub;
  g->gc = gc;
  g->intake = 1;
  gen_wake(g);
  pthread_mutex_unlock(&g->mu);
  return 0;
}

/* The policy of the commands the thread takes itself (CommandPolicy: the body frame, the
 * limits, the timeout; publish_on_command). 0, or -3 if the frame is too long. */
int gen_policy(void *p, const uint8_t *frame, size_t frame_len, double max_force,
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
void gen_offer_message(void *p, const uint8_t *d, size_t len, int64_t t_ns) {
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
int gen_wait(void *p, int64_t until) {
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
void gen_ring(void *p) {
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
int64_t gen_next(void *p, int which, uint8_t *buf, size_t cap, int64_t *meta, double *w) {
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

/* Dry: copy out up to `max` bytes of the messages "published" so far and forget them. */
size_t gen_capture(void *p, uint8_t *buf, size_t max) {
  gen_t *g = (gen_t *)p;
  pthread_mutex_lock(&g->mu);
  size_t n = g->cap_len < max ? g->cap_len : max;
  memcpy(buf, g->cap, n);
  memmove(g->cap, g->cap + n, g->cap_len - n);
  g->cap_len -= n;
  pthread_mutex_unlock(&g->mu);
  return n;
}

/* Stop the thread, free everything. */
void gen_destroy(void *p) {
  gen_t *g = (gen_t *)p;
  if (g == NULL)
    return;
  pthread_mutex_lock(&g->mu);
  g->quit = 1;
  g->stop_req = 1;
  gen_wake(g);
  pthread_mutex_unlock(&g->mu);
  if (g->started)
    pthread_join(g->th, NULL);
  if (g->intake) {
    g->rcl.fini(&g->ws);
    ((void (*)(void *, void *))g->in.allocator.deallocate)(g->in.buffer, g->in.allocator.state);
  }
  gen_queue *qs[2] = {&g->took, &g->fwd};
  for (int i = 0; i < 2; i++) {
    for (int j = 0; j < qs[i]->count; j++)
      free(qs[i]->m[(qs[i]->head + j) % qs[i]->cap].data);
    free(qs[i]->m);
  }
  gen_free_topics(g);
  pthread_mutex_destroy(&g->mu);
  pthread_cond_destroy(&g->cv);
  free(g->r_step);
  free(g->r_wall);
  free(g->r_rows);
  free(g->cap);
  free(g);
}
