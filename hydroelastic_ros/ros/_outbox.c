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
} gen_t;

static void gen_put_i32(uint8_t *p, int64_t v) {
  int32_t x = (int32_t)v;
  memcpy(p, &x, 4);
}

static void gen_put_u32(uint8_t *p, int64_t v) {
  uint32_t x = (uint32_t)v;
  memcpy(p, &x, 4);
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
    if (!g->armed || g->idle || g->stop_req) {
      pthread_cond_wait(&g->cv, &g->mu);
      continue;
    }
    int64_t P = (g->k / g->spp + 1) * g->spp;
    int cmd = g->cmd_pending && g->cmd_k <= P;
    if (cmd && g->cmd_publish)
      P = g->cmd_k;              /* the command's step, published at once */
    if (!cmd && ((g->k_limit >= 0 && P >= g->k_limit) || g->r_count >= g->r_cap)) {
      g->idle = 1;                 /* the Python thread takes over */
      pthread_cond_broadcast(&g->cv);
      continue;
    }
    int64_t t_ns = g->t0 + P * g->dt;
    if (!g->fast && !(cmd && g->cmd_publish) && now_ns() < t_ns) {
      struct timespec ts = {(time_t)(t_ns / 1000000000LL), (long)(t_ns % 1000000000LL)};
      pthread_cond_timedwait(&g->cv, &g->mu, &ts);
      continue;                    /* a stop, a command, or the time: look again */
    }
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
    if (ok) {
      g->k = P;
    } else {
      g->nonfinite = 1;
      g->idle = 1;
    }
    g->inflight = 0;
    pthread_cond_broadcast(&g->cv);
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
  pthread_mutex_init(&g->mu, NULL);
  pthread_cond_init(&g->cv, NULL);
  if (g->r_step == NULL || g->r_wall == NULL ||
      pthread_create(&g->th, NULL, gen_run, g) != 0) {
    free(g->r_step);
    free(g->r_wall);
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
  g->armed = 1;
  pthread_cond_broadcast(&g->cv);
  pthread_mutex_unlock(&g->mu);
  return 0;
}

/* Stop stepping (after the step in progress) and wait for it. out[0]: the last step published,
 * out[1]: the step the state is at, out[2]: 1 if that state is not finite (not published). */
void gen_stop(void *p, int64_t *out) {
  gen_t *g = (gen_t *)p;
  pthread_mutex_lock(&g->mu);
  g->stop_req = 1;
  pthread_cond_broadcast(&g->cv);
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
  if (!g->armed || g->idle || g->stop_req || g->cmd_pending) {
    pthread_mutex_unlock(&g->mu);
    return -1;
  }
  int64_t d = t_ns - g->t0, k = d > 0 ? (d + g->dt - 1) / g->dt : 0;
  if (k <= g->k)
    k = g->k + 1;
  if (g->k_limit >= 0 && k > g->k_limit) {   /* after the held command's timeout */
    pthread_mutex_unlock(&g->mu);
    return -1;
  }
  g->cmd_k = k;
  memcpy(g->cmd_w, w, sizeof g->cmd_w);
  g->cmd_publish = publish;
  g->cmd_pending = 1;
  g->k_limit = gen_timeout_step(k, g->dt, timeout);
  *k_pub = g->k;
  pthread_cond_broadcast(&g->cv);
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
 * work since armed (ns), the step limit] */
void gen_status(void *p, int64_t *out) {
  gen_t *g = (gen_t *)p;
  pthread_mutex_lock(&g->mu);
  out[0] = g->armed;
  out[1] = g->idle;
  out[2] = g->r_count;
  out[3] = g->errors;
  out[4] = g->max_work_ns;
  out[5] = g->k_limit;
  pthread_mutex_unlock(&g->mu);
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
  pthread_cond_broadcast(&g->cv);
  pthread_mutex_unlock(&g->mu);
  if (g->started)
    pthread_join(g->th, NULL);
  gen_free_topics(g);
  pthread_mutex_destroy(&g->mu);
  pthread_cond_destroy(&g->cv);
  free(g->r_step);
  free(g->r_wall);
  free(g->r_rows);
  free(g->cap);
  free(g);
}
