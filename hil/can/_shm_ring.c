/* hil.can._shm_ring: the lock-free writer and reader of a hil_shm ring (docs/hil_shm.md).
 *
 * Python has no atomic instructions, so the two operations that need them live here:
 *
 *   claim   one 16-byte compare-and-swap (x86-64 cmpxchg16b) on the header pair
 *           (claim_seq, last_stamp_ns): the frame gets the next sequence number k and the stamp
 *           max(now, last_stamp) + wire_ns together, so stamps never decrease along the sequence
 *           and the bit-rate model's "bus free at" time is the same word;
 *   publish take the slot (k - 1) % n_slots with a CAS of its seq word to BUSY|node|k, write the
 *           body with plain stores, store seq = k with release order, then an atomic add on the
 *           header's `published` word (a full barrier, and the futex word readers sleep on), then
 *           the wake-ups: FUTEX_WAKE when a reader's wait flag says FLAG_FUTEX, and one byte
 *           written to the FIFO of each reader whose flag says FLAG_PIPE (set_wake()).
 *
 * Readers are a seqlock: load seq (acquire) == k, copy the body, acquire fence, load seq again.
 * Writers never wait for each other. The one exception is a writer whose slot is still held by a
 * writer one full ring lap older (preempted or killed mid-write): send() hands that case back to
 * Python, which waits while the holder lives and takes the slot over (`steal`) when it is dead.
 *
 * Only x86-64 with GCC/clang on Linux gets LOCK_FREE = 1 (the only target this was tested on);
 * elsewhere the module still imports, with LOCK_FREE = 0, and hil_shm uses its flock writers.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <structmember.h>
#include <stdint.h>
#include <string.h>
#include <time.h>

#if defined(__x86_64__) && defined(__linux__) && defined(__GNUC__)
#define HIL_LOCK_FREE 1
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <linux/futex.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/syscall.h>
#include <unistd.h>
#else
#define HIL_LOCK_FREE 0
#endif

/* u64 word indices of the header (hil/can/shm_segment.py) */
#define W_CLAIM_SEQ 8
#define W_LAST_STAMP 9
#define W_BUS_BUSY 10
#define W_PUBLISHED 11
#define SLOT_BYTES 96
#define DATA_BYTES 64
#define BUSY (1ULL << 63)
#define LOW48 ((1ULL << 48) - 1)
/* wait-flag values (hil/can/shm_pipe.py): how a sleeping reader wants to be woken */
#define FLAG_FUTEX 1
#define FLAG_PIPE 2
#define NODE_BYTES 32
#define FIFO_PATH_MAX 512

/* a writer's cached descriptor of one node slot's wake FIFO, valid while the slot holds node_id */
typedef struct {
    uint64_t node_id;  /* 0: nothing cached */
    int fd;            /* -1: open or write failed for this node_id (reader gone): never retried */
} WakeFd;

/* can.Message's slots, in this order */
enum { F_TIMESTAMP, F_ARB, F_EXT_, F_RTR_, F_ERR_, F_FD_, F_BRS_, F_ESI_, F_CHANNEL, F_DLC, F_DATA, F_IS_RX,
       N_FIELDS };
static const char *FIELD_NAMES[N_FIELDS] = {
    "timestamp", "arbitration_id", "is_extended_id", "is_remote_frame", "is_error_frame", "is_fd",
    "bitrate_switch", "error_state_indicator", "channel", "dlc", "data", "is_rx"};

typedef struct {
    PyObject_HEAD
    Py_buffer view;
    int has_view;
    uint64_t *words;       /* the segment, as u64 words */
    unsigned char *slots;  /* first slot */
    const uint64_t *wait_flags;
    Py_ssize_t n_wait_words;
    uint64_t n_slots;
    uint64_t node_id;
    uint64_t busy_tag;     /* BUSY | node_index << 48 */
    uint64_t node_index;
    const unsigned char *nodes;   /* the node table (set_wake), NULL: no FIFO wake-ups */
    Py_ssize_t n_nodes;
    WakeFd *wake;                 /* n_nodes entries */
    char fifo_prefix[FIFO_PATH_MAX];  /* "/dev/shm/hil_shm_wake.<channel>.<created_ns>." */
    int fifo_fd;                  /* this node's own wake FIFO (set_fifo), closed by release; -1 */
    unsigned long long next_seq;  /* the next frame recv() looks at */
    int receive_own;
    int deliver_at_stamp;  /* bit-rate model: a frame is delivered once its stamp has passed */
    int allow_fd;          /* send_message() refuses FD frames when 0 (fd=False) */
    /* diagnostics of the last wake-up (CLOCK_MONOTONIC ns, 0: none yet), for scripts/bench_shm.py:
     * one clock read (vDSO, tens of ns) next to a syscall of microseconds, never on the hot path */
    unsigned long long last_wake_ns;   /* writer: just before its last wake-up syscall */
    unsigned long long last_woken_ns;  /* reader: its last sleep syscall returned (GIL not yet back) */
    unsigned long long last_built_ns;  /* reader: the frame after that sleep built (GIL held) */
    int last_wake_ns_set;              /* this publish stamped last_wake_ns already */
    PyTypeObject *msg_type;       /* can.Message, built without its __init__ */
    PyObject *channel;
    PyObject *descr[N_FIELDS];    /* its slot descriptors */
    Py_ssize_t offset[N_FIELDS];  /* where each slot lives in the object; -1: use its descriptor */
} Ring;

#if HIL_LOCK_FREE
static inline int cas128(uint64_t *p, uint64_t *lo, uint64_t *hi, uint64_t new_lo, uint64_t new_hi) {
    unsigned char ok;
    __asm__ __volatile__("lock cmpxchg16b %1\n\tsetz %0"
                         : "=q"(ok), "+m"(*(volatile unsigned __int128 *)p), "+a"(*lo), "+d"(*hi)
                         : "b"(new_lo), "c"(new_hi)
                         : "memory", "cc");
    return ok;
}
#endif

static inline uint64_t mono_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000ULL + (uint64_t)ts.tv_nsec;
}

/* the full sequence number of a busy word, the one nearest k with the same low 48 bits */
static inline uint64_t busy_seq(uint64_t word, uint64_t k) {
    int64_t d = (int64_t)(((word & LOW48) - (k & LOW48)) << 16) >> 16;
    return k + (uint64_t)d;
}

static inline unsigned char *slot_of(Ring *r, uint64_t k) {
    return r->slots + ((k - 1) % r->n_slots) * SLOT_BYTES;
}

static int ring_check(Ring *r) {
    if (!r->has_view) {
        PyErr_SetString(PyExc_ValueError, "hil_shm ring released (bus shut down)");
        return -1;
    }
    return 0;
}

static void ring_clear_messages(Ring *r) {
    Py_CLEAR(r->msg_type);
    Py_CLEAR(r->channel);
    for (int i = 0; i < N_FIELDS; i++)
        Py_CLEAR(r->descr[i]);
}

static PyObject *ring_new(PyTypeObject *type, PyObject *args, PyObject *kwds) {
    Ring *r = (Ring *)PyType_GenericNew(type, args, kwds);
    if (r != NULL)
        r->fifo_fd = -1;  /* zeroed memory would say descriptor 0 */
    return (PyObject *)r;
}

static void ring_close_wake(Ring *r) {
#if HIL_LOCK_FREE
    if (r->wake != NULL) {
        for (Py_ssize_t i = 0; i < r->n_nodes; i++)
            if (r->wake[i].node_id && r->wake[i].fd >= 0)
                close(r->wake[i].fd);
        free(r->wake);
        r->wake = NULL;
    }
#endif
    r->nodes = NULL;
    r->n_nodes = 0;
    if (r->fifo_fd >= 0)
        close(r->fifo_fd);
    r->fifo_fd = -1;
}

static void ring_dealloc(Ring *r) {
    ring_close_wake(r);
    if (r->has_view) {
        PyBuffer_Release(&r->view);
        r->has_view = 0;
    }
    ring_clear_messages(r);
    Py_TYPE(r)->tp_free((PyObject *)r);
}

/* Ring(mm, n_slots, slots_off, flags_off, flags_bytes, node_index, node_id) */
static int ring_init(Ring *r, PyObject *args, PyObject *Py_UNUSED(kwds)) {
    PyObject *mm;
    unsigned long long n_slots, slots_off, flags_off, flags_bytes, node_index, node_id;
    if (!PyArg_ParseTuple(args, "OKKKKKK", &mm, &n_slots, &slots_off, &flags_off, &flags_bytes,
                          &node_index, &node_id))
        return -1;
    ring_close_wake(r);
    if (r->has_view) {
        PyBuffer_Release(&r->view);
        r->has_view = 0;
    }
    if (PyObject_GetBuffer(mm, &r->view, PyBUF_WRITABLE) < 0)
        return -1;
    r->has_view = 1;
    if (n_slots < 2 || node_index >= 4096 || flags_bytes % 8 || flags_off % 8 || slots_off % 8
        || (uintptr_t)r->view.buf % 16
        || (unsigned long long)r->view.len < slots_off + n_slots * SLOT_BYTES
        || flags_off + flags_bytes > slots_off || slots_off < 128) {
        PyBuffer_Release(&r->view);
        r->has_view = 0;
        PyErr_SetString(PyExc_ValueError, "hil_shm ring: geometry does not fit the mapping");
        return -1;
    }
    r->words = (uint64_t *)r->view.buf;
    r->slots = (unsigned char *)r->view.buf + slots_off;
    r->wait_flags = (const uint64_t *)((unsigned char *)r->view.buf + flags_off);
    r->n_wait_words = (Py_ssize_t)(flags_bytes / 8);
    r->n_slots = n_slots;
    r->node_id = node_id;
    r->busy_tag = BUSY | (node_index << 48);
    r->node_index = node_index;
    return 0;
}

/* set_wake(nodes_off, max_nodes, fifo_prefix): turn on FIFO wake-ups of readers whose flag is
 * FLAG_PIPE; node i's FIFO is fifo_prefix + str(node_id of table entry i) */
static PyObject *ring_set_wake(Ring *r, PyObject *args) {
#if HIL_LOCK_FREE
    unsigned long long nodes_off, max_nodes;
    const char *prefix;
    Py_ssize_t prefix_len;
    if (!PyArg_ParseTuple(args, "KKy#", &nodes_off, &max_nodes, &prefix, &prefix_len))
        return NULL;
    if (ring_check(r) < 0)
        return NULL;
    if (nodes_off < 128 || nodes_off % 8 || max_nodes < 1 || max_nodes > 4096
        || (unsigned long long)r->view.len < nodes_off + max_nodes * NODE_BYTES
        || (unsigned long long)(r->n_wait_words * 8) < max_nodes) {
        PyErr_SetString(PyExc_ValueError, "hil_shm ring: node table does not fit the mapping");
        return NULL;
    }
    if (prefix_len + 21 >= FIFO_PATH_MAX || (Py_ssize_t)strlen(prefix) != prefix_len) {
        PyErr_Format(PyExc_ValueError, "hil_shm ring: FIFO path prefix of %zd bytes, at most %d",
                     prefix_len, FIFO_PATH_MAX - 22);
        return NULL;
    }
    ring_close_wake(r);
    r->wake = calloc((size_t)max_nodes, sizeof(WakeFd));
    if (r->wake == NULL)
        return PyErr_NoMemory();
    memcpy(r->fifo_prefix, prefix, (size_t)prefix_len + 1);
    r->nodes = (const unsigned char *)r->view.buf + nodes_off;
    r->n_nodes = (Py_ssize_t)max_nodes;
    Py_RETURN_NONE;
#else
    (void)r;
    (void)args;
    PyErr_SetString(PyExc_NotImplementedError, "hil_shm lock-free ring: not built for this machine");
    return NULL;
#endif
}

/* set_wait_flag(value): this node's wait flag, stored with a full barrier (xchg), so the ring
 * re-check that follows cannot be satisfied before the flag is visible to writers */
static PyObject *ring_set_wait_flag(Ring *r, PyObject *arg) {
#if HIL_LOCK_FREE
    long v = PyLong_AsLong(arg);
    if (v == -1 && PyErr_Occurred())
        return NULL;
    if (v < 0 || v > 255) {
        PyErr_Format(PyExc_ValueError, "hil_shm ring: wait flag %ld, expected 0 .. 255", v);
        return NULL;
    }
    if (ring_check(r) < 0)
        return NULL;
    unsigned char *flags = (unsigned char *)r->wait_flags;
    __atomic_exchange_n(&flags[r->node_index], (unsigned char)v, __ATOMIC_SEQ_CST);
    Py_RETURN_NONE;
#else
    (void)r;
    (void)arg;
    PyErr_SetString(PyExc_NotImplementedError, "hil_shm lock-free ring: not built for this machine");
    return NULL;
#endif
}

/* configure(message_type, channel, receive_own, deliver_at_stamp, allow_fd=True): what recv()
 * builds and send_message() reads */
static PyObject *ring_configure(Ring *r, PyObject *args) {
    PyObject *type, *channel;
    int own, at_stamp, allow_fd = 1;
    if (!PyArg_ParseTuple(args, "O!Opp|p", &PyType_Type, &type, &channel, &own, &at_stamp, &allow_fd))
        return NULL;
    ring_clear_messages(r);
    for (int i = 0; i < N_FIELDS; i++) {
        PyObject *d = PyObject_GetAttrString(type, FIELD_NAMES[i]);
        if (d == NULL)
            return NULL;
        if (Py_TYPE(d)->tp_descr_set == NULL || Py_TYPE(d)->tp_descr_get == NULL) {
            Py_DECREF(d);  /* not a slot nor a property: Python would have to build the messages */
            ring_clear_messages(r);
            PyErr_Format(PyExc_TypeError, "%s.%s is not a slot", ((PyTypeObject *)type)->tp_name,
                         FIELD_NAMES[i]);
            return NULL;
        }
        r->descr[i] = d;
        /* a plain object slot is stored and read at its offset; anything else (a property, say,
         * in some later python-can) through its descriptor */
        PyMemberDef *member = Py_IS_TYPE(d, &PyMemberDescr_Type) ? ((PyMemberDescrObject *)d)->d_member : NULL;
        r->offset[i] = member != NULL && member->type == T_OBJECT_EX && !(member->flags & READONLY)
                       ? member->offset : -1;
    }
    Py_INCREF(type);
    r->msg_type = (PyTypeObject *)type;
    Py_INCREF(channel);
    r->channel = channel;
    r->receive_own = own;
    r->deliver_at_stamp = at_stamp;
    r->allow_fd = allow_fd;
    Py_RETURN_NONE;
}

static PyObject *ring_release(Ring *r, PyObject *Py_UNUSED(ignored)) {
    ring_close_wake(r);
    if (r->has_view) {
        PyBuffer_Release(&r->view);
        r->has_view = 0;
    }
    Py_RETURN_NONE;
}

#if HIL_LOCK_FREE
/* One byte into node slot i's wake FIFO: the descriptor is opened on first use and kept while
 * the slot holds the same node; EAGAIN (FIFO full: the reader has wake-ups pending anyway) is
 * fine; ENOENT/ENXIO at open or EPIPE at write mean the reader is gone: dropped for that node. */
static void pipe_wake(Ring *r, Py_ssize_t i) {
    if (r->wake == NULL || i >= r->n_nodes)
        return;
    uint64_t id = __atomic_load_n((const uint64_t *)(r->nodes + (size_t)i * NODE_BYTES), __ATOMIC_RELAXED);
    WakeFd *w = &r->wake[i];
    if (w->node_id != id) {
        if (w->node_id && w->fd >= 0)
            close(w->fd);
        w->node_id = 0;
        w->fd = -1;
        if (id == 0)
            return;
        char path[FIFO_PATH_MAX + 24];  /* prefix (checked in set_wake) + up to 20 digits */
        snprintf(path, sizeof path, "%s%llu", r->fifo_prefix, (unsigned long long)id);
        int fd = open(path, O_WRONLY | O_NONBLOCK | O_CLOEXEC);
        if (fd < 0 && (errno == EMFILE || errno == ENFILE || errno == EINTR || errno == ENOMEM))
            return;  /* our problem, not the reader's: try again at the next frame */
        w->node_id = id;
        w->fd = fd;
    }
    if (w->fd < 0)
        return;
    const char byte = 0;
    if (write(w->fd, &byte, 1) < 0 && errno != EAGAIN && errno != EINTR) {
        close(w->fd);
        w->fd = -1;
    }
}

/* Take slot k (0), or: 1 = a newer writer has it (our frame was lapped), 2 = held by an older
 * writer still writing (its busy word in *held). `steal` is a busy word we may replace. */
static int take_slot(Ring *r, uint64_t k, uint64_t steal, uint64_t *held) {
    uint64_t *seqp = (uint64_t *)slot_of(r, k);
    uint64_t s = __atomic_load_n(seqp, __ATOMIC_ACQUIRE);
    uint64_t mine = r->busy_tag | (k & LOW48);
    for (;;) {
        if (s & BUSY) {
            if (busy_seq(s, k) >= k)
                return 1;
            if (s != steal) {
                *held = s;
                return 2;
            }
        } else if (s >= k) {
            return 1;
        }
        /* acquire: the body stores below cannot move before the busy mark */
        if (__atomic_compare_exchange_n(seqp, &s, mine, 0, __ATOMIC_ACQ_REL, __ATOMIC_ACQUIRE))
            return 0;
    }
}

static void fill_and_publish(Ring *r, uint64_t k, uint64_t stamp, uint32_t arb, uint16_t flags,
                             uint8_t dlc, const char *data, Py_ssize_t len) {
    unsigned char *slot = slot_of(r, k);
    uint8_t length = (uint8_t)len;
    memcpy(slot + 8, &stamp, 8);
    memcpy(slot + 16, &r->node_id, 8);
    memcpy(slot + 24, &arb, 4);
    memcpy(slot + 28, &flags, 2);
    slot[30] = dlc;
    slot[31] = length;
    memcpy(slot + 32, data, (size_t)len);
    __atomic_store_n((uint64_t *)slot, k, __ATOMIC_RELEASE);
    /* a full barrier (lock xadd) between the publish and the wait-flag loads: a reader whose
     * flag we miss finds `published` changed in FUTEX_WAIT's compare (shm_wait) */
    __atomic_fetch_add(&r->words[W_PUBLISHED], 1, __ATOMIC_SEQ_CST);
    int futex_woken = 0;
    r->last_wake_ns_set = 0;
    for (Py_ssize_t i = 0; i < r->n_wait_words; i++) {
        if (!__atomic_load_n(&r->wait_flags[i], __ATOMIC_RELAXED))
            continue;  /* the common case: 8 nodes awake, one load */
        const unsigned char *flag = (const unsigned char *)&r->wait_flags[i];
        for (int b = 0; b < 8; b++) {
            unsigned char f = __atomic_load_n(&flag[b], __ATOMIC_RELAXED);
            if (f && !r->last_wake_ns_set) {
                r->last_wake_ns = mono_ns();
                r->last_wake_ns_set = 1;
            }
            if (f == FLAG_FUTEX && !futex_woken) {
                syscall(SYS_futex, (uint32_t *)&r->words[W_PUBLISHED], FUTEX_WAKE, INT_MAX, NULL, NULL, 0);
                futex_woken = 1;
            } else if (f == FLAG_PIPE) {
                pipe_wake(r, i * 8 + b);
            }
        }
    }
}

static int get_data(PyObject *obj, const char **data, Py_ssize_t *len, Py_buffer *tmp, int *has_tmp) {
    *has_tmp = 0;
    if (PyByteArray_Check(obj)) {
        *data = PyByteArray_AS_STRING(obj);
        *len = PyByteArray_GET_SIZE(obj);
    } else if (PyBytes_Check(obj)) {
        *data = PyBytes_AS_STRING(obj);
        *len = PyBytes_GET_SIZE(obj);
    } else {
        if (PyObject_GetBuffer(obj, tmp, PyBUF_SIMPLE) < 0)
            return -1;
        *has_tmp = 1;
        *data = tmp->buf;
        *len = tmp->len;
    }
    if (*len > DATA_BYTES) {
        if (*has_tmp)
            PyBuffer_Release(tmp);
        *has_tmp = 0;
        PyErr_Format(PyExc_ValueError, "hil_shm: %zd data bytes, at most %d", *len, DATA_BYTES);
        return -1;
    }
    return 0;
}

/* result of a send: k on success, -k when a newer writer had lapped the slot (frame lost),
 * (k, stamp, held_word) when an older writer still holds it (call send_claimed later) */
static PyObject *send_result(int rc, uint64_t k, uint64_t stamp, uint64_t held) {
    if (rc == 0)
        return PyLong_FromUnsignedLongLong(k);
    if (rc == 1)
        return PyLong_FromLongLong(-(long long)k);
    return Py_BuildValue("(KKK)", (unsigned long long)k, (unsigned long long)stamp,
                         (unsigned long long)held);
}
#endif

/* send(arbitration_id, flags, dlc, data, wire_ns) */
static PyObject *ring_send(Ring *r, PyObject *const *args, Py_ssize_t nargs) {
#if HIL_LOCK_FREE
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "send(arbitration_id, flags, dlc, data, wire_ns)");
        return NULL;
    }
    if (ring_check(r) < 0)
        return NULL;
    unsigned long arb = PyLong_AsUnsignedLong(args[0]);
    unsigned long flags = PyLong_AsUnsignedLong(args[1]);
    unsigned long dlc = PyLong_AsUnsignedLong(args[2]);
    unsigned long long wire = PyLong_AsUnsignedLongLong(args[4]);
    if (PyErr_Occurred())
        return NULL;
    const char *data;
    Py_ssize_t len;
    Py_buffer tmp;
    int has_tmp;
    if (get_data(args[3], &data, &len, &tmp, &has_tmp) < 0)
        return NULL;
    uint64_t *pair = &r->words[W_CLAIM_SEQ];
    uint64_t lo = __atomic_load_n(&pair[0], __ATOMIC_ACQUIRE);
    uint64_t hi = __atomic_load_n(&pair[1], __ATOMIC_ACQUIRE);
    uint64_t stamp;
    for (;;) {  /* lock-free: a failed CAS means another writer claimed; lo/hi now hold its values */
        uint64_t now = mono_ns();
        stamp = (now > hi ? now : hi) + wire;
        if (cas128(pair, &lo, &hi, lo + 1, stamp))
            break;
    }
    uint64_t k = lo + 1;
    if (wire)
        __atomic_fetch_add(&r->words[W_BUS_BUSY], wire, __ATOMIC_RELAXED);
    uint64_t held = 0;
    int rc = take_slot(r, k, 0, &held);
    if (rc == 0)
        fill_and_publish(r, k, stamp, (uint32_t)arb, (uint16_t)flags, (uint8_t)dlc, data, len);
    if (has_tmp)
        PyBuffer_Release(&tmp);
    return send_result(rc, k, stamp, held);
#else
    PyErr_SetString(PyExc_NotImplementedError, "hil_shm lock-free ring: not built for this machine");
    return NULL;
#endif
}

/* send_claimed(k, stamp, steal_word, arbitration_id, flags, dlc, data): finish a claimed frame */
static PyObject *ring_send_claimed(Ring *r, PyObject *const *args, Py_ssize_t nargs) {
#if HIL_LOCK_FREE
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError, "send_claimed(k, stamp, steal, arbitration_id, flags, dlc, data)");
        return NULL;
    }
    if (ring_check(r) < 0)
        return NULL;
    unsigned long long k = PyLong_AsUnsignedLongLong(args[0]);
    unsigned long long stamp = PyLong_AsUnsignedLongLong(args[1]);
    unsigned long long steal = PyLong_AsUnsignedLongLong(args[2]);
    unsigned long arb = PyLong_AsUnsignedLong(args[3]);
    unsigned long flags = PyLong_AsUnsignedLong(args[4]);
    unsigned long dlc = PyLong_AsUnsignedLong(args[5]);
    if (PyErr_Occurred())
        return NULL;
    const char *data;
    Py_ssize_t len;
    Py_buffer tmp;
    int has_tmp;
    if (get_data(args[6], &data, &len, &tmp, &has_tmp) < 0)
        return NULL;
    uint64_t held = 0;
    int rc = take_slot(r, k, steal, &held);
    if (rc == 0)
        fill_and_publish(r, k, stamp, (uint32_t)arb, (uint16_t)flags, (uint8_t)dlc, data, len);
    if (has_tmp)
        PyBuffer_Release(&tmp);
    return send_result(rc, k, stamp, held);
#else
    PyErr_SetString(PyExc_NotImplementedError, "hil_shm lock-free ring: not built for this machine");
    return NULL;
#endif
}

#if HIL_LOCK_FREE
/* a new reference to field `field` of Message m, read at its slot's offset as the member
 * descriptor would, or through the descriptor (configure() chose which; no attribute lookup) */
static inline PyObject *get_field(Ring *r, PyObject *m, int field) {
    if (r->offset[field] < 0)
        return Py_TYPE(r->descr[field])->tp_descr_get(r->descr[field], m, (PyObject *)Py_TYPE(m));
    PyObject *v = *(PyObject **)((char *)m + r->offset[field]);
    if (v == NULL) {
        PyErr_Format(PyExc_AttributeError, "%s has no %s set", Py_TYPE(m)->tp_name, FIELD_NAMES[field]);
        return NULL;
    }
    Py_INCREF(v);
    return v;
}

/* a truth value of field `field`: 1, 0, -1 on an error */
static inline int field_true(Ring *r, PyObject *m, int field) {
    PyObject *v = get_field(r, m, field);
    if (v == NULL)
        return -1;
    int t = v == Py_True ? 1 : v == Py_False ? 0 : PyObject_IsTrue(v);
    Py_DECREF(v);
    return t;
}
#endif

/* send_message(msg): send() of a can.Message (the configured type or a subclass) without the
 * Python between: its fields read through the slot descriptors, checked as a controller would,
 * the flags built, then claim, stamp, write, publish, wake. No bit-rate model (wire time 0).
 * Returns what send() does, or 0 for a frame to refuse (FD frame with allow_fd 0, too long for
 * its type, identifier beyond 11/29 bits): the caller raises, naming which. */
static PyObject *ring_send_message(Ring *r, PyObject *msg) {
#if HIL_LOCK_FREE
    if (ring_check(r) < 0)
        return NULL;
    if (r->msg_type == NULL) {
        PyErr_SetString(PyExc_RuntimeError, "hil_shm ring: configure() first");
        return NULL;
    }
    if (!PyObject_TypeCheck(msg, r->msg_type)) {
        PyErr_Format(PyExc_TypeError, "hil_shm: send() takes a %s, not %s", r->msg_type->tp_name,
                     Py_TYPE(msg)->tp_name);
        return NULL;
    }
    int ext = field_true(r, msg, F_EXT_), rtr = field_true(r, msg, F_RTR_),
        err = field_true(r, msg, F_ERR_), fd = field_true(r, msg, F_FD_),
        brs = field_true(r, msg, F_BRS_), esi = field_true(r, msg, F_ESI_);
    if (ext < 0 || rtr < 0 || err < 0 || fd < 0 || brs < 0 || esi < 0)
        return NULL;
    PyObject *arb_o = get_field(r, msg, F_ARB);
    if (arb_o == NULL)
        return NULL;
    unsigned long arb = PyLong_AsUnsignedLong(arb_o);
    Py_DECREF(arb_o);
    PyObject *dlc_o = get_field(r, msg, F_DLC);
    if (dlc_o == NULL)
        return NULL;
    long dlc = PyLong_AsLong(dlc_o);
    Py_DECREF(dlc_o);
    if (PyErr_Occurred()) {
        if (!PyErr_ExceptionMatches(PyExc_OverflowError))
            return NULL;
        PyErr_Clear();  /* an identifier past unsigned long: refused below like any too wide */
        arb = ~0UL;
    }
    PyObject *data_o = get_field(r, msg, F_DATA);
    if (data_o == NULL)
        return NULL;
    const char *data;
    Py_ssize_t len;
    Py_buffer tmp;
    int has_tmp = 0;
    if (PyByteArray_Check(data_o)) {  /* the common case; else any buffer, refused beyond 64 */
        data = PyByteArray_AS_STRING(data_o);
        len = PyByteArray_GET_SIZE(data_o);
    } else if (PyBytes_Check(data_o)) {
        data = PyBytes_AS_STRING(data_o);
        len = PyBytes_GET_SIZE(data_o);
    } else {
        if (PyObject_GetBuffer(data_o, &tmp, PyBUF_SIMPLE) < 0) {
            Py_DECREF(data_o);
            return NULL;
        }
        has_tmp = 1;
        data = tmp.buf;
        len = tmp.len;
    }
    if (len > (fd ? DATA_BYTES : 8) || (fd && !r->allow_fd) || (arb >> ((ext || err) ? 29 : 11))) {
        if (has_tmp)
            PyBuffer_Release(&tmp);
        Py_DECREF(data_o);
        return PyLong_FromLong(0);
    }
    uint16_t flags = (uint16_t)((ext ? 1 : 0) | (rtr ? 2 : 0) | (err ? 4 : 0) | (fd ? 8 : 0)
                                | (brs ? 16 : 0) | (esi ? 32 : 0));
    uint64_t *pair = &r->words[W_CLAIM_SEQ];
    uint64_t lo = __atomic_load_n(&pair[0], __ATOMIC_ACQUIRE);
    uint64_t hi = __atomic_load_n(&pair[1], __ATOMIC_ACQUIRE);
    uint64_t stamp;
    for (;;) {  /* as in send() */
        uint64_t now = mono_ns();
        stamp = now > hi ? now : hi;
        if (cas128(pair, &lo, &hi, lo + 1, stamp))
            break;
    }
    uint64_t k = lo + 1;
    uint64_t held = 0;
    int rc = take_slot(r, k, 0, &held);
    if (rc == 0)
        fill_and_publish(r, k, stamp, (uint32_t)arb, flags, (uint8_t)(dlc & 0xFF), data, len);
    if (has_tmp)
        PyBuffer_Release(&tmp);
    Py_DECREF(data_o);
    return send_result(rc, k, stamp, held);
#else
    (void)r;
    (void)msg;
    PyErr_SetString(PyExc_NotImplementedError, "hil_shm lock-free ring: not built for this machine");
    return NULL;
#endif
}

#if HIL_LOCK_FREE
/* store `value` (a new reference; NULL: an allocation failed) in slot `field` of m: at its offset,
 * as its member descriptor would, or through the descriptor (configure() chose which) */
static inline int set_field(Ring *r, PyObject *m, int field, PyObject *value) {
    if (value == NULL)
        return -1;
    if (r->offset[field] < 0) {
        int rc = Py_TYPE(r->descr[field])->tp_descr_set(r->descr[field], m, value);
        Py_DECREF(value);
        return rc;
    }
    PyObject **addr = (PyObject **)((char *)m + r->offset[field]);
    PyObject *old = *addr;
    *addr = value;
    Py_XDECREF(old);
    return 0;
}

static inline PyObject *new_bool(int b) {
    PyObject *o = b ? Py_True : Py_False;
    Py_INCREF(o);
    return o;
}

/* a new, empty can.Message with its channel set: wait() makes one before it sleeps, so the
 * frame that wakes it needs only its own fields stored */
static PyObject *new_message(Ring *r) {
    PyObject *m = r->msg_type->tp_alloc(r->msg_type, 0);
    if (m == NULL)
        return NULL;
    Py_INCREF(r->channel);
    set_field(r, m, F_CHANNEL, r->channel);
    return m;
}

/* the frame as a Message: *spare (made by new_message, then taken: *spare = NULL) or a new one */
static PyObject *build_message(Ring *r, PyObject **spare, uint64_t stamp, uint64_t sender, uint32_t arb,
                               uint16_t flags, uint8_t dlc, const unsigned char *data, uint8_t length) {
    PyObject *m;
    if (spare != NULL && *spare != NULL) {
        m = *spare;
        *spare = NULL;
    } else if ((m = new_message(r)) == NULL) {
        return NULL;
    }
    if (set_field(r, m, F_TIMESTAMP, PyFloat_FromDouble((double)stamp / 1e9)) < 0
        || set_field(r, m, F_ARB, PyLong_FromUnsignedLong(arb)) < 0
        || set_field(r, m, F_EXT_, new_bool(flags & 1)) < 0
        || set_field(r, m, F_RTR_, new_bool(flags & 2)) < 0
        || set_field(r, m, F_ERR_, new_bool(flags & 4)) < 0
        || set_field(r, m, F_FD_, new_bool(flags & 8)) < 0
        || set_field(r, m, F_BRS_, new_bool(flags & 16)) < 0
        || set_field(r, m, F_ESI_, new_bool(flags & 32)) < 0
        || set_field(r, m, F_DLC, PyLong_FromLong(dlc)) < 0
        || set_field(r, m, F_DATA, PyByteArray_FromStringAndSize((const char *)data, length)) < 0
        || set_field(r, m, F_IS_RX, new_bool(sender != r->node_id)) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
#endif

/* recv(): the next frame for this node as a can.Message (own frames skipped unless
 * receive_own), None when frame next_seq has not been claimed yet, or a status of frame k =
 * next_seq as (code, k2, word), next_seq left for the caller to move:
 *   (-1, k2, 0)     lapped: k2 is the oldest frame still in the ring, k .. k2-1 are gone
 *   (-2, k, word)   claimed, not yet published; word = its writer's busy mark, 0 if not seen yet
 *   (-3, k + 1, 0)  overwritten before or while we copied it: lost
 * Needs configure() first. */
#if HIL_LOCK_FREE
static PyObject *recv_into(Ring *r, PyObject **spare);
#endif

static PyObject *ring_recv(Ring *r, PyObject *Py_UNUSED(ignored)) {
#if HIL_LOCK_FREE
    return recv_into(r, NULL);
#else
    PyErr_SetString(PyExc_NotImplementedError, "hil_shm lock-free ring: not built for this machine");
    return NULL;
#endif
}

#if HIL_LOCK_FREE
/* recv(), the frame built in *spare when there is one (see build_message) */
static PyObject *recv_into(Ring *r, PyObject **spare) {
    if (ring_check(r) < 0)
        return NULL;
    if (r->msg_type == NULL) {
        PyErr_SetString(PyExc_RuntimeError, "hil_shm ring: configure() first");
        return NULL;
    }
    for (;;) {
        uint64_t k = r->next_seq;
        uint64_t ws = __atomic_load_n(&r->words[W_CLAIM_SEQ], __ATOMIC_ACQUIRE);
        if (k > ws)
            Py_RETURN_NONE;
        if (ws - k >= r->n_slots)
            return Py_BuildValue("(iKi)", -1, (unsigned long long)(ws - r->n_slots + 1), 0);
        unsigned char *slot = slot_of(r, k);
        uint64_t *seqp = (uint64_t *)slot;
        uint64_t s = __atomic_load_n(seqp, __ATOMIC_ACQUIRE);
        if (s != k) {
            if (s & BUSY) {
                uint64_t bk = busy_seq(s, k);
                if (bk > k)
                    return Py_BuildValue("(iKi)", -3, (unsigned long long)(k + 1), 0);
                return Py_BuildValue("(iKK)", -2, (unsigned long long)k, (unsigned long long)(bk == k ? s : 0));
            }
            if (s > k)
                return Py_BuildValue("(iKi)", -3, (unsigned long long)(k + 1), 0);
            return Py_BuildValue("(iKi)", -2, (unsigned long long)k, 0);
        }
        unsigned char body[SLOT_BYTES - 8];
        memcpy(body, slot + 8, 24);
        uint8_t length = body[23];
        if (length > DATA_BYTES)
            length = DATA_BYTES;  /* torn: the re-check below rejects it */
        memcpy(body + 24, slot + 32, length);
        __atomic_thread_fence(__ATOMIC_ACQUIRE);
        if (__atomic_load_n(seqp, __ATOMIC_RELAXED) != k)
            return Py_BuildValue("(iKi)", -3, (unsigned long long)(k + 1), 0);
        uint64_t stamp, sender;
        uint32_t arb;
        uint16_t flags;
        memcpy(&stamp, body, 8);
        memcpy(&sender, body + 8, 8);
        memcpy(&arb, body + 16, 4);
        memcpy(&flags, body + 20, 2);
        if (r->deliver_at_stamp && stamp > mono_ns())
            Py_RETURN_NONE;  /* still on the wire (bit-rate model) */
        r->next_seq = k + 1;
        if (sender == r->node_id && !r->receive_own)
            continue;
        return build_message(r, spare, stamp, sender, arb, flags, body[22], body + 24, length);
    }
}
#endif

/* set_fifo(fd): this node's own wake FIFO (opened O_RDWR | O_NONBLOCK), owned by the ring from
 * now on: wait(FLAG_PIPE, ...) sleeps on it, release() closes it */
static PyObject *ring_set_fifo(Ring *r, PyObject *arg) {
#if HIL_LOCK_FREE
    long fd = PyLong_AsLong(arg);
    if (fd == -1 && PyErr_Occurred())
        return NULL;
    if (fd < 0 || fd > INT_MAX) {
        PyErr_Format(PyExc_ValueError, "hil_shm ring: FIFO descriptor %ld", fd);
        return NULL;
    }
    if (ring_check(r) < 0)
        return NULL;
    if (r->fifo_fd >= 0)
        close(r->fifo_fd);
    r->fifo_fd = (int)fd;
    Py_RETURN_NONE;
#else
    (void)r;
    (void)arg;
    PyErr_SetString(PyExc_NotImplementedError, "hil_shm lock-free ring: not built for this machine");
    return NULL;
#endif
}

/* wait(flag, timeout_s, chunk_s): the next frame for this node, sleeping until a writer wakes
 * this node or timeout_s (None: for ever) has passed. All of recv(timeout)'s waiting in one C
 * call, so the reader's path from its wake-up to the frame is short (no Python between them):
 *   recv() once (a frame already there is returned, the flag untouched; timeout_s 0 stops here);
 *   drain the FIFO (FLAG_PIPE: the byte of the last wake-up); read `published` (the futex word),
 *   raise the wait flag to `flag` with a full barrier (xchg), re-check the ring (a frame
 *   published before the flag was visible is found here: docs/hil_shm.md, "No lost wake-up");
 *   then until a frame or the timeout: sleep, the GIL released, in ppoll() on the FIFO
 *   (FLAG_PIPE) or FUTEX_WAIT on `published` (FLAG_FUTEX), at most chunk_s at a time; check for a
 *   release() by another thread and for signals (Ctrl-C); read `published` again, re-check (when
 *   the FIFO woke us for nothing: drain it and re-check once more). The flag stays up for the
 *   whole wait and goes down before the return.
 * Returns what recv() returns: a Message, a status tuple (handled by the caller, who calls again),
 * or None once the timeout has passed. A frame claimed but not yet published (status -2) before
 * the first sleep is slept on (its publish wakes us); seen again after a sleep it is returned, so
 * the caller can time a stalled writer out. Raises ValueError when the ring was released (bus
 * shut down) during a sleep. */
#if HIL_LOCK_FREE
/* read this node's wake FIFO (non-blocking) empty */
static void drain_fifo(int fd) {
    char buf[64];
    while (read(fd, buf, sizeof buf) == (ssize_t)sizeof buf) {
    }
}

/* a recv() status (-2, k, word): frame k claimed, not yet published */
static inline int is_pending(PyObject *got) {
    return PyTuple_Check(got) && PyTuple_GET_SIZE(got) == 3 && PyLong_AsLong(PyTuple_GET_ITEM(got, 0)) == -2;
}
#endif

static PyObject *ring_wait(Ring *r, PyObject *const *args, Py_ssize_t nargs) {
#if HIL_LOCK_FREE
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "wait(flag, timeout_s, chunk_s)");
        return NULL;
    }
    long flag = PyLong_AsLong(args[0]);
    int forever = args[1] == Py_None;
    double timeout_s = forever ? 0.0 : PyFloat_AsDouble(args[1]);
    double chunk_s = PyFloat_AsDouble(args[2]);
    if (PyErr_Occurred())
        return NULL;
    if (ring_check(r) < 0)
        return NULL;
    if (flag != FLAG_PIPE && flag != FLAG_FUTEX) {
        PyErr_Format(PyExc_ValueError, "hil_shm ring: wait flag %ld, expected %d (pipe) or %d (futex)",
                     flag, FLAG_PIPE, FLAG_FUTEX);
        return NULL;
    }
    if (flag == FLAG_PIPE && r->fifo_fd < 0) {
        PyErr_SetString(PyExc_RuntimeError, "hil_shm ring: wait for the pipe needs set_fifo() first");
        return NULL;
    }
    if (!(chunk_s > 0)) {
        PyErr_Format(PyExc_ValueError, "hil_shm ring: wait chunk_s %g, expected > 0", chunk_s);
        return NULL;
    }
    if (!(timeout_s > 0))
        timeout_s = 0;  /* also NaN */
    uint64_t chunk_ns = chunk_s >= 1e9 ? (uint64_t)1e18 : (uint64_t)(chunk_s * 1e9);
    uint64_t deadline = 0;  /* forever */
    if (!forever)
        deadline = mono_ns() + (timeout_s >= 1e9 ? (uint64_t)1e18 : (uint64_t)(timeout_s * 1e9));
    /* a frame waiting already (a reader behind a burst): taken without the flag, so no writer
     * sees it raised for nothing and pays a wake-up syscall */
    PyObject *got = ring_recv(r, NULL);
    if (got == NULL || (got != Py_None && !is_pending(got)) || (!forever && timeout_s == 0))
        return got;
    Py_DECREF(got);
    if (flag == FLAG_PIPE)  /* bytes left from the wake-up of the last call, before the flag goes up */
        drain_fifo(r->fifo_fd);
    unsigned char *flags = (unsigned char *)r->wait_flags;
    uint32_t *futex_word = (uint32_t *)&r->words[W_PUBLISHED];  /* low 32 bits, little-endian */
    uint32_t expected = __atomic_load_n(futex_word, __ATOMIC_ACQUIRE);
    __atomic_exchange_n(&flags[r->node_index], (unsigned char)flag, __ATOMIC_SEQ_CST);
    got = ring_recv(r, NULL);
    int slept = 0;
    PyObject *spare = NULL;  /* the Message the waking frame is built in, made before the sleep */
    for (;;) {
        if (got == NULL)
            break;
        if (got != Py_None && (slept || !is_pending(got)))
            break;
        Py_DECREF(got);
        got = NULL;
        if (spare == NULL && (spare = new_message(r)) == NULL)
            break;
        uint64_t left = chunk_ns;
        if (!forever) {
            uint64_t now = mono_ns();
            if (now >= deadline) {
                Py_INCREF(Py_None);
                got = Py_None;
                break;
            }
            if (deadline - now < left)
                left = deadline - now;
        }
        struct timespec ts;
        ts.tv_sec = (time_t)(left / 1000000000ULL);
        ts.tv_nsec = (long)(left % 1000000000ULL);
        int fd = r->fifo_fd;
        int woken = 0;
        uint64_t woken_ns;
        Py_BEGIN_ALLOW_THREADS
        if (flag == FLAG_PIPE) {
            struct pollfd pfd = {.fd = fd, .events = POLLIN, .revents = 0};
            woken = ppoll(&pfd, 1, &ts, NULL) > 0;
        } else {
            syscall(SYS_futex, futex_word, FUTEX_WAIT, expected, &ts, NULL, 0);
        }
        woken_ns = mono_ns();
        Py_END_ALLOW_THREADS
        if (!r->has_view) {  /* shut down by another thread meanwhile: the mapping may be gone */
            Py_XDECREF(spare);
            PyErr_SetString(PyExc_ValueError, "hil_shm ring released (bus shut down)");
            return NULL;
        }
        r->last_woken_ns = woken_ns;
        slept = 1;
        if (PyErr_CheckSignals() < 0)  /* Ctrl-C: the handler's exception, at once */
            break;
        expected = __atomic_load_n(futex_word, __ATOMIC_ACQUIRE);  /* before the re-check */
        got = recv_into(r, &spare);
        if (got == Py_None && woken) {
            /* nothing for us (a spurious byte): drain, then look again, so a byte the drain took
             * from a frame published meanwhile is not lost. With a frame, the byte that woke us
             * stays in the FIFO until the next call drains it before raising the flag: the read
             * syscall is off the path from the wake-up to the frame. The descriptor is still ours
             * (release() closes it under the GIL, which we hold). */
            Py_DECREF(got);
            drain_fifo(fd);
            expected = __atomic_load_n(futex_word, __ATOMIC_ACQUIRE);
            got = recv_into(r, &spare);
        }
        r->last_built_ns = mono_ns();
    }
    __atomic_store_n(&flags[r->node_index], 0, __ATOMIC_RELEASE);
    Py_XDECREF(spare);
    return got;
#else
    (void)r;
    (void)args;
    (void)nargs;
    PyErr_SetString(PyExc_NotImplementedError, "hil_shm lock-free ring: not built for this machine");
    return NULL;
#endif
}

static PyMemberDef ring_members[] = {
    {"next_seq", T_ULONGLONG, offsetof(Ring, next_seq), 0, "the next frame recv() looks at"},
    {"last_wake_ns", T_ULONGLONG, offsetof(Ring, last_wake_ns), READONLY,
     "writer: CLOCK_MONOTONIC ns just before its last wake-up syscall (0: none yet)"},
    {"last_woken_ns", T_ULONGLONG, offsetof(Ring, last_woken_ns), READONLY,
     "reader: CLOCK_MONOTONIC ns when its last sleep in wait() returned, before the GIL (0: none)"},
    {"last_built_ns", T_ULONGLONG, offsetof(Ring, last_built_ns), READONLY,
     "reader: CLOCK_MONOTONIC ns when wait() had the ring re-checked after that sleep (0: none)"},
    {NULL, 0, 0, 0, NULL},
};

static PyMethodDef ring_methods[] = {
    {"recv", (PyCFunction)ring_recv, METH_NOARGS,
     "recv(): the next can.Message for this node, None, or a status tuple; see the module source"},
    {"configure", (PyCFunction)ring_configure, METH_VARARGS,
     "configure(message_type, channel, receive_own, deliver_at_stamp): what recv() builds"},
    {"send", (PyCFunction)(void (*)(void))ring_send, METH_FASTCALL,
     "send(arbitration_id, flags, dlc, data, wire_ns): claim, stamp, publish; see the module source"},
    {"send_message", (PyCFunction)ring_send_message, METH_O,
     "send_message(msg): send() of a can.Message read in C (no bit-rate model); 0: refused"},
    {"send_claimed", (PyCFunction)(void (*)(void))ring_send_claimed, METH_FASTCALL,
     "send_claimed(k, stamp, steal_word, arbitration_id, flags, dlc, data): finish a held claim"},
    {"set_wake", (PyCFunction)ring_set_wake, METH_VARARGS,
     "set_wake(nodes_off, max_nodes, fifo_prefix): write one byte to the FIFO of each reader whose "
     "wait flag is 2 after every publish"},
    {"set_wait_flag", (PyCFunction)ring_set_wait_flag, METH_O,
     "set_wait_flag(value): this node's wait flag, stored with a full barrier"},
    {"set_fifo", (PyCFunction)ring_set_fifo, METH_O,
     "set_fifo(fd): this node's wake FIFO, owned (and closed by release()) by the ring from now on"},
    {"wait", (PyCFunction)(void (*)(void))ring_wait, METH_FASTCALL,
     "wait(flag, timeout_s, chunk_s): raise the wait flag, re-check, sleep on the FIFO (2) or the "
     "futex (1) in sleeps of at most chunk_s until a frame or the timeout (None: for ever); what "
     "recv() returns, None once the timeout has passed"},
    {"release", (PyCFunction)ring_release, METH_NOARGS,
     "drop the buffer on the mapping and close the cached wake FIFO descriptors"},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject RingType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "hil.can._shm_ring.Ring",
    .tp_basicsize = sizeof(Ring),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "Ring(mm, n_slots, slots_off, flags_off, flags_bytes, node_index, node_id): one node's "
              "lock-free access to a hil_shm segment",
    .tp_new = ring_new,
    .tp_init = (initproc)ring_init,
    .tp_dealloc = (destructor)ring_dealloc,
    .tp_methods = ring_methods,
    .tp_members = ring_members,
};

/* full_fence(): a sequentially consistent fence (mfence on x86-64), for the pure-Python paths
 * that store a wait flag and then re-check the ring (hil/can/shm_pipe.py) */
static PyObject *full_fence(PyObject *Py_UNUSED(mod), PyObject *Py_UNUSED(ignored)) {
#if defined(__GNUC__)
    __atomic_thread_fence(__ATOMIC_SEQ_CST);
    Py_RETURN_TRUE;
#else
    Py_RETURN_FALSE;  /* no fence here: the caller falls back to a syscall's barrier */
#endif
}

static PyMethodDef module_methods[] = {
    {"full_fence", full_fence, METH_NOARGS,
     "full_fence(): a sequentially consistent memory fence; False where none is compiled in"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "hil.can._shm_ring",
    "Lock-free writer and seqlock reader of hil_shm segments (see _shm_ring.c).", -1, module_methods,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__shm_ring(void) {
    if (PyType_Ready(&RingType) < 0)
        return NULL;
    PyObject *m = PyModule_Create(&module);
    if (m == NULL)
        return NULL;
    Py_INCREF(&RingType);
    if (PyModule_AddObject(m, "Ring", (PyObject *)&RingType) < 0
        || PyModule_AddIntConstant(m, "LOCK_FREE", HIL_LOCK_FREE) < 0) {
        Py_DECREF(&RingType);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
