/* The learners' inner loops in C: a whole DQN training round (hundreds of Adam steps on
 * 16-transition batches) in one call, the first layer's sparse forward, greedy acting, and the
 * single-tensor Adam and RMSprop steps of PPO's hand-written update (agents/ppo_update.py).
 *
 * The network is the flat float32 vector of agents/qlearner.py: W1^T (D x H, input-major),
 * b1 (H), W2 (A x H), b2 (A). States are 0/1 uint8 rows, so the first layer is a sum of the
 * W1^T rows of the set bits (about 36 of 392), exact for any uint8 value as each row is scaled.
 *
 * Reproducibility: the code is built without FMA contraction and without reassociation, and
 * every sum runs in the order written here (the dot products in eight fixed lanes), so the
 * numbers do not depend on the vector width chosen at load time (target_clones) or the CPU.
 * See docs/fast-learner.md.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

/* The code paths: GCC's target_clones builds each hot loop for AVX-512, AVX2 and the baseline
 * and picks one when the module loads. DPWA_ONE_PATH builds one of them alone (2 = avx512f,
 * 1 = avx2, 0 = default), so tests can run each path and compare their bits
 * (agents/kernel.py builds both kinds). */
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define DPWA_X86_CLONES 1
#endif
#if defined(DPWA_ONE_PATH) && defined(DPWA_X86_CLONES)
#if DPWA_ONE_PATH == 2
#define DPWA_CLONES __attribute__((target("avx512f")))
#define DPWA_PATH_NAME "avx512f"
#elif DPWA_ONE_PATH == 1
#define DPWA_CLONES __attribute__((target("avx2")))
#define DPWA_PATH_NAME "avx2"
#else
#define DPWA_CLONES
#define DPWA_PATH_NAME "default"
#endif
#elif defined(DPWA_X86_CLONES)
#define DPWA_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define DPWA_CLONES
#define DPWA_PATH_NAME "default"
#endif

/* The hash of this file the build was made from (agents/kernel.py passes it), so a build of
 * other source is named when it loads instead of failing somewhere inside a run. */
#ifndef DPWA_SOURCE_SHA
#define DPWA_SOURCE_SHA "unknown"
#endif

/* Flush denormals to zero while the kernel runs: Adam's moments of rarely used parameters decay
 * into the denormal range (m by 0.9 a step), where x86 arithmetic is 10-100x slower. Values below
 * 1.2e-38 change an update by less than 1e-30, so the training is the same. */
#if defined(__SSE__) || defined(__x86_64__)
#include <xmmintrin.h>
#define FTZ_DAZ 0x8040u
#define FLUSH_BEGIN const unsigned int saved_csr = _mm_getcsr(); _mm_setcsr(saved_csr | FTZ_DAZ);
#define FLUSH_END _mm_setcsr(saved_csr);
#else
#define FLUSH_BEGIN
#define FLUSH_END
#endif

#define LANES 8

/* sum_k a[k] * b[k], in LANES fixed partial sums combined pairwise: the same order on every CPU. */
static inline float dot(const float *a, const float *b, Py_ssize_t n) {
    float acc[LANES] = {0};
    Py_ssize_t k = 0;
    for (; k + LANES <= n; k += LANES)
        for (int l = 0; l < LANES; l++) acc[l] += a[k + l] * b[k + l];
    for (Py_ssize_t r = k; r < n; r++) acc[r - k] += a[r] * b[r];
    float s0 = (acc[0] + acc[4]) + (acc[2] + acc[6]);
    float s1 = (acc[1] + acc[5]) + (acc[3] + acc[7]);
    return s0 + s1;
}

/* relu(b1 + x W1) for one state row; returns the number of set bits written to idx. */
static inline Py_ssize_t hidden_row(const float *w1t, const float *b1, const uint8_t *x, Py_ssize_t D,
                             Py_ssize_t H, float *h, Py_ssize_t *idx) {
    Py_ssize_t n = 0;
    for (Py_ssize_t j = 0; j < D; j++) {  /* branch-free: the set bits are unpredictable */
        idx[n] = j;
        n += x[j] != 0;
    }
    memcpy(h, b1, (size_t)H * sizeof(float));
    for (Py_ssize_t t = 0; t < n; t++) {
        const float *row = w1t + idx[t] * H;
        const float s = (float)x[idx[t]];
        if (s == 1.0f)
            for (Py_ssize_t k = 0; k < H; k++) h[k] += row[k];
        else
            for (Py_ssize_t k = 0; k < H; k++) h[k] += s * row[k];
    }
    for (Py_ssize_t k = 0; k < H; k++) h[k] = h[k] > 0.0f ? h[k] : 0.0f;
    return n;
}

/* torch.optim.Adam's update on all P parameters (bias corrections folded into step and eps),
 * zeroing each gradient entry once used. */
static inline void adam(float *p, float *g, float *m, float *v, Py_ssize_t P, float beta1, float beta2,
                 float step, float eps) {
    const float w1 = 1.0f - beta1, w2 = 1.0f - beta2;
    for (Py_ssize_t i = 0; i < P; i++) {
        const float gi = g[i];
        const float mi = m[i] + w1 * (gi - m[i]);  /* torch lerp_, weight < 0.5 */
        const float vi = v[i] * beta2 + w2 * gi * gi;
        m[i] = mi;
        v[i] = vi;
        p[i] = p[i] - step * (mi / (sqrtf(vi) + eps));
        g[i] = 0.0f;
    }
}

/* N consecutive DQN steps (see train_round); returns the Adam step count after the last. */
DPWA_CLONES
static long long steps(float *p, float *g, float *m, float *v, const uint8_t *X,
                       const int64_t *act, const float *Y, double *losses, Py_ssize_t D,
                       Py_ssize_t H, Py_ssize_t A, Py_ssize_t B, Py_ssize_t N, double lr,
                       double beta1, double beta2, double eps, double huber, long long t,
                       float *h, Py_ssize_t *idx, Py_ssize_t *nset, float *dq) {
    const Py_ssize_t P = D * H + H + A * H + A;
    float *dh = h + B * H;
    float *w1t = p, *b1 = p + D * H, *w2 = b1 + H, *b2 = w2 + A * H;
    float *gw1t = g, *gb1 = g + D * H, *gw2 = gb1 + H, *gb2 = gw2 + A * H;
    const float inv_n = 1.0f / (float)B, two_n = 2.0f / (float)B, delta = (float)huber;
    for (Py_ssize_t it = 0; it < N; it++) {
        const uint8_t *x = X + it * B * D;
        const int64_t *a = act + it * B;
        const float *y = Y + it * B;
        float sq = 0.0f;
        for (Py_ssize_t r = 0; r < B; r++) {
            float *hr = h + r * H;
            nset[r] = hidden_row(w1t, b1, x + r * D, D, H, hr, idx + r * D);
            const float err = dot(hr, w2 + a[r] * H, H) + (b2[a[r]] - y[r]);
            if (huber > 0.0) {
                const float ae = fabsf(err);
                dq[r] = (err < -delta ? -delta : (err > delta ? delta : err)) / (float)B;
                sq += ae < delta ? 0.5f * err * err : delta * (ae - 0.5f * delta);
            } else {
                dq[r] = err * two_n;
                sq += err * err;
            }
        }
        losses[it] = (double)sq * (double)inv_n;
        /* gradients: output rows of the taken actions, then the hidden layer's */
        for (Py_ssize_t r = 0; r < B; r++) {
            const float *hr = h + r * H, *w2a = w2 + a[r] * H;
            float *gw2a = gw2 + a[r] * H;
            const float d = dq[r];
            for (Py_ssize_t k = 0; k < H; k++) {
                gw2a[k] += hr[k] * d;
                dh[k] = hr[k] > 0.0f ? w2a[k] * d : 0.0f;
            }
            gb2[a[r]] += d;
            for (Py_ssize_t k = 0; k < H; k++) gb1[k] += dh[k];
            const uint8_t *xr = x + r * D;
            const Py_ssize_t *ir = idx + r * D;
            for (Py_ssize_t s = 0; s < nset[r]; s++) {
                float *row = gw1t + ir[s] * H;
                const float xs = (float)xr[ir[s]];
                for (Py_ssize_t k = 0; k < H; k++) row[k] += xs * dh[k];
            }
        }
        t += 1;
        const double bias1 = 1.0 - pow(beta1, (double)t);
        const double bias2_sqrt = sqrt(1.0 - pow(beta2, (double)t));
        adam(p, g, m, v, P, (float)beta1, (float)beta2, (float)(lr * bias2_sqrt / bias1),
             (float)(eps * bias2_sqrt));
    }
    return t;
}

DPWA_CLONES
static void hidden_rows(const float *p, const uint8_t *X, float *out, Py_ssize_t N, Py_ssize_t D,
                        Py_ssize_t H, Py_ssize_t *idx) {
    for (Py_ssize_t r = 0; r < N; r++) hidden_row(p, p + D * H, X + r * D, D, H, out + r * H, idx);
}

/* argmax_a Q(x, a), the first of equal maxima. */
DPWA_CLONES
static Py_ssize_t greedy_row(const float *p, const uint8_t *x, Py_ssize_t D, Py_ssize_t H,
                             Py_ssize_t A, float *h, Py_ssize_t *idx) {
    const float *w2 = p + D * H + H, *b2 = w2 + A * H;
    hidden_row(p, p + D * H, x, D, H, h, idx);
    Py_ssize_t best = 0;
    float best_q = -INFINITY;
    for (Py_ssize_t a = 0; a < A; a++) {
        const float q = dot(h, w2 + a * H, H) + b2[a];
        if (a == 0 || q > best_q) {
            best_q = q;
            best = a;
        }
    }
    return best;
}

typedef struct {
    Py_buffer view;
    int held;
} Buf;

/* Acquire a C-contiguous buffer (writable if asked); its size is checked separately. */
static int get_any(PyObject *obj, Buf *b, int writable) {
    if (PyObject_GetBuffer(obj, &b->view, PyBUF_C_CONTIGUOUS | (writable ? PyBUF_WRITABLE : 0)) < 0)
        return -1;
    b->held = 1;
    return 0;
}

static int check(const Buf *b, Py_ssize_t itemsize, Py_ssize_t n, const char *name) {
    if (b->view.itemsize != itemsize || b->view.len != n * itemsize) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd items of %zd bytes, got %zd bytes",
                     name, n, itemsize, b->view.len);
        return -1;
    }
    return 0;
}

static int get_buf(PyObject *obj, Buf *b, int writable, Py_ssize_t itemsize, Py_ssize_t n,
                   const char *name) {
    return get_any(obj, b, writable) || check(b, itemsize, n, name);
}

static void release(Buf *bufs, int n) {
    for (int i = 0; i < n; i++)
        if (bufs[i].held) PyBuffer_Release(&bufs[i].view);
}

/* train_round(params, grad, m, v, states, actions, targets, losses, dims, adam, huber)
 *   params, grad, m, v: float32[P]; states: uint8[N*B*D]; actions: int64[N*B];
 *   targets: float32[N*B]; losses: float64[N] (written); dims = (D, H, A, B);
 *   adam = (lr, beta1, beta2, eps, first_step); huber: delta, or <= 0 for the MSE loss.
 * Runs N consecutive steps; returns the Adam step count after the last one. */
static PyObject *train_round(PyObject *self, PyObject *args) {
    PyObject *o[8];
    Py_ssize_t D, H, A, B;
    double lr, beta1, beta2, eps, huber;
    long long step0;
    if (!PyArg_ParseTuple(args, "OOOOOOOO(nnnn)(ddddL)d", &o[0], &o[1], &o[2], &o[3], &o[4],
                          &o[5], &o[6], &o[7], &D, &H, &A, &B, &lr, &beta1, &beta2, &eps,
                          &step0, &huber))
        return NULL;
    const Py_ssize_t P = D * H + H + A * H + A;
    Buf b[8];
    memset(b, 0, sizeof b);
    if (get_buf(o[0], &b[0], 1, 4, P, "params") || get_buf(o[1], &b[1], 1, 4, P, "grad") ||
        get_buf(o[2], &b[2], 1, 4, P, "m") || get_buf(o[3], &b[3], 1, 4, P, "v")) {
        release(b, 8);
        return NULL;
    }
    if (get_any(o[6], &b[6], 0)) {
        release(b, 8);
        return NULL;
    }
    const Py_ssize_t NB = b[6].view.len / 4, N = B > 0 ? NB / B : 0;
    if (B <= 0 || N * B != NB || check(&b[6], 4, NB, "targets") ||
        get_buf(o[4], &b[4], 0, 1, NB * D, "states") ||
        get_buf(o[5], &b[5], 0, 8, NB, "actions") || get_buf(o[7], &b[7], 1, 8, N, "losses")) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "targets: not a whole number of batches");
        release(b, 8);
        return NULL;
    }
    float *p = b[0].view.buf, *g = b[1].view.buf, *m = b[2].view.buf, *v = b[3].view.buf;
    const uint8_t *X = b[4].view.buf;
    const int64_t *act = b[5].view.buf;
    const float *Y = b[6].view.buf;
    double *losses = b[7].view.buf;
    for (Py_ssize_t i = 0; i < NB; i++)
        if (act[i] < 0 || act[i] >= A) {
            release(b, 8);
            return PyErr_Format(PyExc_ValueError, "actions: %lld outside [0, %zd)",
                                (long long)act[i], A);
        }
    float *h = PyMem_Malloc(sizeof(float) * (size_t)(B * H + H));
    Py_ssize_t *idx = PyMem_Malloc(sizeof(Py_ssize_t) * (size_t)(B * D));
    Py_ssize_t *nset = PyMem_Malloc(sizeof(Py_ssize_t) * (size_t)B);
    float *dq = PyMem_Malloc(sizeof(float) * (size_t)B);
    if (!h || !idx || !nset || !dq) {
        PyMem_Free(h); PyMem_Free(idx); PyMem_Free(nset); PyMem_Free(dq);
        release(b, 8);
        return PyErr_NoMemory();
    }
    long long t = step0;

    Py_BEGIN_ALLOW_THREADS
    FLUSH_BEGIN
    t = steps(p, g, m, v, X, act, Y, losses, D, H, A, B, N, lr, beta1, beta2, eps, huber, t, h,
              idx, nset, dq);
    FLUSH_END
    Py_END_ALLOW_THREADS

    PyMem_Free(h); PyMem_Free(idx); PyMem_Free(nset); PyMem_Free(dq);
    release(b, 8);
    return PyLong_FromLongLong(t);
}

/* hidden(params, states, out, dims): out[N*H] = relu(b1 + states W1) for N uint8 state rows. */
static PyObject *hidden(PyObject *self, PyObject *args) {
    PyObject *o[3];
    Py_ssize_t D, H, A;
    if (!PyArg_ParseTuple(args, "OOO(nnn)", &o[0], &o[1], &o[2], &D, &H, &A)) return NULL;
    Buf b[3];
    memset(b, 0, sizeof b);
    if (get_buf(o[0], &b[0], 0, 4, D * H + H + A * H + A, "params")) {
        release(b, 3);
        return NULL;
    }
    if (get_any(o[1], &b[1], 0)) {
        release(b, 3);
        return NULL;
    }
    const Py_ssize_t N = b[1].view.len / D;
    if (b[1].view.itemsize != 1 || N * D != b[1].view.len ||
        get_buf(o[2], &b[2], 1, 4, N * H, "out")) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "states: expected uint8 rows");
        release(b, 3);
        return NULL;
    }
    const float *p = b[0].view.buf;
    const uint8_t *X = b[1].view.buf;
    float *out = b[2].view.buf;
    Py_ssize_t *idx = PyMem_Malloc(sizeof(Py_ssize_t) * (size_t)D);
    if (!idx) {
        release(b, 3);
        return PyErr_NoMemory();
    }
    Py_BEGIN_ALLOW_THREADS
    hidden_rows(p, X, out, N, D, H, idx);
    Py_END_ALLOW_THREADS
    PyMem_Free(idx);
    release(b, 3);
    Py_RETURN_NONE;
}

/* greedy(params, state, dims): argmax_a Q(state, a) (the first of equal maxima), one uint8 row. */
static PyObject *greedy(PyObject *self, PyObject *args) {
    PyObject *o[2];
    Py_ssize_t D, H, A;
    if (!PyArg_ParseTuple(args, "OO(nnn)", &o[0], &o[1], &D, &H, &A)) return NULL;
    Buf b[2];
    memset(b, 0, sizeof b);
    if (get_buf(o[0], &b[0], 0, 4, D * H + H + A * H + A, "params") ||
        get_buf(o[1], &b[1], 0, 1, D, "state")) {
        release(b, 2);
        return NULL;
    }
    const float *p = b[0].view.buf;
    float hbuf[1024];
    Py_ssize_t ibuf[1024];
    float *h = H <= 1024 ? hbuf : PyMem_Malloc(sizeof(float) * (size_t)H);
    Py_ssize_t *idx = D <= 1024 ? ibuf : PyMem_Malloc(sizeof(Py_ssize_t) * (size_t)D);
    if (!h || !idx) {
        if (h != hbuf) PyMem_Free(h);
        if (idx != ibuf) PyMem_Free(idx);
        release(b, 2);
        return PyErr_NoMemory();
    }
    const Py_ssize_t best = greedy_row(p, b[1].view.buf, D, H, A, h, idx);
    if (h != hbuf) PyMem_Free(h);
    if (idx != ibuf) PyMem_Free(idx);
    release(b, 2);
    return PyLong_FromSsize_t(best);
}

/* torch.optim.Adam's single-tensor step (no weight decay, no amsgrad) on n floats, in torch's
 * order: denom = sqrt(v) / sqrt(1 - beta2^t) + eps, p -= lr / (1 - beta1^t) * m / denom. */
DPWA_CLONES
static void adam_torch(float *p, const float *g, float *m, float *v, Py_ssize_t n, float w1,
                       float beta2, float w2, float bias2_sqrt, float eps, float step) {
    for (Py_ssize_t i = 0; i < n; i++) {
        const float mi = m[i] + w1 * (g[i] - m[i]);
        const float vi = v[i] * beta2 + w2 * g[i] * g[i];
        m[i] = mi;
        v[i] = vi;
        p[i] = p[i] - step * (mi / (sqrtf(vi) / bias2_sqrt + eps));
    }
}

/* torch.optim.RMSprop's single-tensor step (no momentum, not centred, no weight decay). */
DPWA_CLONES
static void rmsprop_torch(float *p, const float *g, float *sq, Py_ssize_t n, float alpha,
                          float w, float eps, float lr) {
    for (Py_ssize_t i = 0; i < n; i++) {
        const float si = sq[i] * alpha + w * g[i] * g[i];
        sq[i] = si;
        p[i] = p[i] - lr * (g[i] / (sqrtf(si) + eps));
    }
}

/* The optimiser steps take the parameter, gradient and state buffers of one tensor. */
static int step_bufs(PyObject *const *o, Buf *b, int k, Py_ssize_t *n) {
    if (get_any(o[0], &b[0], 1)) return -1;
    *n = b[0].view.len / 4;
    if (b[0].view.itemsize != 4) {
        PyErr_SetString(PyExc_ValueError, "param: expected float32");
        return -1;
    }
    static const char *names[] = {"param", "grad", "state", "state"};
    for (int i = 1; i < k; i++)
        if (get_buf(o[i], &b[i], i != 1, 4, *n, names[i])) return -1;
    return 0;
}

/* adam(param, grad, exp_avg, exp_avg_sq, (lr, beta1, beta2, eps, step)) */
static PyObject *adam_step(PyObject *self, PyObject *args) {
    PyObject *o[4];
    double lr, beta1, beta2, eps, step;
    if (!PyArg_ParseTuple(args, "OOOO(ddddd)", &o[0], &o[1], &o[2], &o[3], &lr, &beta1, &beta2,
                          &eps, &step))
        return NULL;
    Buf b[4];
    memset(b, 0, sizeof b);
    Py_ssize_t n = 0;
    if (step_bufs(o, b, 4, &n)) {
        release(b, 4);
        return NULL;
    }
    FLUSH_BEGIN
    adam_torch(b[0].view.buf, b[1].view.buf, b[2].view.buf, b[3].view.buf, n,
               (float)(1.0 - beta1), (float)beta2, (float)(1.0 - beta2),
               (float)sqrt(1.0 - pow(beta2, step)), (float)eps,
               (float)(lr / (1.0 - pow(beta1, step))));
    FLUSH_END
    release(b, 4);
    Py_RETURN_NONE;
}

/* rmsprop(param, grad, square_avg, (lr, alpha, eps)) */
static PyObject *rmsprop_step(PyObject *self, PyObject *args) {
    PyObject *o[3];
    double lr, alpha, eps;
    if (!PyArg_ParseTuple(args, "OOO(ddd)", &o[0], &o[1], &o[2], &lr, &alpha, &eps)) return NULL;
    Buf b[3];
    memset(b, 0, sizeof b);
    Py_ssize_t n = 0;
    if (step_bufs(o, b, 3, &n)) {
        release(b, 3);
        return NULL;
    }
    FLUSH_BEGIN
    rmsprop_torch(b[0].view.buf, b[1].view.buf, b[2].view.buf, n, (float)alpha,
                  (float)(1.0 - alpha), (float)eps, (float)lr);
    FLUSH_END
    release(b, 3);
    Py_RETURN_NONE;
}

/* code_path() -> the path the hot loops run: the one built alone, or the one target_clones'
 * resolver picks on this CPU (the first of avx512f, avx2 it supports, else default). */
static PyObject *code_path(PyObject *self, PyObject *args) {
#if defined(DPWA_PATH_NAME)
    return PyUnicode_FromString(DPWA_PATH_NAME);
#else
    __builtin_cpu_init();
    if (__builtin_cpu_supports("avx512f")) return PyUnicode_FromString("avx512f");
    if (__builtin_cpu_supports("avx2")) return PyUnicode_FromString("avx2");
    return PyUnicode_FromString("default");
#endif
}

/* paths() -> the code paths this CPU can run, best first. */
static PyObject *paths(PyObject *self, PyObject *args) {
#if defined(DPWA_X86_CLONES)
    __builtin_cpu_init();
    if (__builtin_cpu_supports("avx512f")) return Py_BuildValue("(sss)", "avx512f", "avx2", "default");
    if (__builtin_cpu_supports("avx2")) return Py_BuildValue("(ss)", "avx2", "default");
#endif
    return Py_BuildValue("(s)", "default");
}

static PyMethodDef methods[] = {
    {"code_path", code_path, METH_NOARGS, "The code path the hot loops run on this CPU."},
    {"paths", paths, METH_NOARGS, "The code paths this CPU can run, best first."},
    {"train_round", train_round, METH_VARARGS, "Consecutive DQN Adam steps on sampled batches."},
    {"hidden", hidden, METH_VARARGS, "First-layer ReLU activations of uint8 state rows."},
    {"greedy", greedy, METH_VARARGS, "Greedy action of one uint8 state row."},
    {"adam", adam_step, METH_VARARGS, "torch.optim.Adam's step on one float32 tensor."},
    {"rmsprop", rmsprop_step, METH_VARARGS, "torch.optim.RMSprop's step on one float32 tensor."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_qkernel",
                                    "The learners' compiled inner loops.", -1, methods};

PyMODINIT_FUNC PyInit__qkernel(void) {
    PyObject *m = PyModule_Create(&module);
    if (m != NULL && PyModule_AddStringConstant(m, "source_sha", DPWA_SOURCE_SHA) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
