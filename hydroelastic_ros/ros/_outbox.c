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

/* A new outbox of `capacity` steps; NULL if librcl (not dry) or memory is missing. */
void *ob_create(int capacity, int dry) {
  if (capacity < 1)
    return NULL;
  ob_publish_fn fn = NULL;
  if (!dry) {
    void *lib = dlopen("librcl.so", RTLD_NOW | RTLD_NOLOAD);
    if (lib == NULL)
      return NULL;
    fn = (ob_publish_fn)dlsym(lib, "rcl_publish_serialized_message");
    if (fn == NULL)
      return NULL;
  }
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
