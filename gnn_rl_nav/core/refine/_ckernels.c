/*
 * The inner loops of the `sqp` refinement in C (gnn_rl_nav.core.refine._ckernels).
 *
 * On a robot's row (5 segments, ~100 points) numpy's cost is its calls, not their arithmetic:
 * these loops do in one call what the numpy kernels (kernels.py, NumpyKernels) do in tens. They
 * compute the same values bit for bit: every formula is written in numpy's order of operations
 * (closest_xy, norm_xy, _linearised of geometry.py / kernels.py), the build turns off the
 * contraction of a * b + c into one fused multiply-add (-ffp-contract=off, setup.py), and the
 * sum of squared violations is numpy's pairwise summation. test/test_refine_kernels.py holds
 * the two to that.
 *
 * Arrays come in through the buffer protocol (no numpy headers at build time): C-contiguous
 * float64, except the int64 hint of first_feasible. Paths are (n, 2) robot-frame points whose
 * segments are origin->q_1, q_1->q_2, ...; points (M, 2); required clearances req (n, M) [m].
 */

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

#define EPS_LEN2 1e-12 /* [m^2] as geometry.EPS_LEN2 */
#define STACK_SEGMENTS 16 /* paths up to this long keep their segments on the stack */
#define RING 8 /* recent violators first_feasible checks first */

typedef struct {
    double ax, ay, ex, ey, len2;
} Seg;

typedef struct {
    Py_buffer view;
    int held;
} Buf;

static void release(Buf *b)
{
    if (b->held) {
        PyBuffer_Release(&b->view);
        b->held = 0;
    }
}

/* Take a C-contiguous buffer of `ndim` dimensions of one kind: 'd' float64, 'q' int64 (also
 * 'l' where long is 64-bit), 'f' float32, '?' bool. */
static int take_kind(PyObject *obj, Buf *b, int ndim, int writable, char kind, const char *name)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    const char *label = kind == 'd' ? "float64" : kind == 'q' ? "int64"
                        : kind == 'f' ? "float32" : "bool";
    Py_ssize_t size = kind == 'f' ? 4 : kind == '?' ? 1 : 8;
    const char *fmt;
    if (PyObject_GetBuffer(obj, &b->view, flags) < 0) {
        PyErr_Format(PyExc_ValueError, "%s must be a C-contiguous%s %s array", name,
                     writable ? " writable" : "", label);
        return -1;
    }
    b->held = 1;
    fmt = b->view.format ? b->view.format : "B";
    if (*fmt == '<' || *fmt == '=' || *fmt == '@')
        fmt++;
    if (b->view.ndim != ndim || b->view.itemsize != size
        || (fmt[0] != kind && !(kind == 'q' && fmt[0] == 'l')) || fmt[1] != '\0') {
        PyErr_Format(PyExc_ValueError, "%s must be a %d-d %s array", name, ndim, label);
        release(b);
        return -1;
    }
    return 0;
}

/* float64 arrays, or int64 with `integer` (the refinement's). */
static int take(PyObject *obj, Buf *b, int ndim, int writable, int integer, const char *name)
{
    return take_kind(obj, b, ndim, writable, integer ? 'q' : 'd', name);
}

/* The segments of one path (n, 2): start a, vector e = q - a, |e|^2 >= EPS_LEN2. */
static void segments(const double *x, Py_ssize_t n, Seg *s)
{
    for (Py_ssize_t j = 0; j < n; j++) {
        double ax = j ? x[2 * j - 2] : 0.0, ay = j ? x[2 * j - 1] : 0.0;
        double ex = x[2 * j] - ax, ey = x[2 * j + 1] - ay;
        double l = ex * ex + ey * ey;
        s[j].ax = ax;
        s[j].ay = ay;
        s[j].ex = ex;
        s[j].ey = ey;
        s[j].len2 = l < EPS_LEN2 ? EPS_LEN2 : l;
    }
}

/* Room for n segments: `stack` where it fits, else the heap (NULL and MemoryError if none). */
static Seg *seg_alloc(Py_ssize_t n, Seg *stack)
{
    Seg *s = n <= STACK_SEGMENTS ? stack : PyMem_Malloc((size_t)n * sizeof(Seg));
    if (!s)
        PyErr_NoMemory();
    return s;
}

static void seg_free(Seg *s, Seg *stack)
{
    if (s && s != stack)
        PyMem_Free(s);
}

/* Distance of point (px, py) from segment s [m]; its projection parameter t and w = p - c. */
static inline double pair(const Seg *s, double px, double py, double *t_out, double *wx_out,
                          double *wy_out)
{
    double apx = px - s->ax, apy = py - s->ay;
    double t = (apx * s->ex + apy * s->ey) / s->len2;
    double wx, wy;
    t = t < 0.0 ? 0.0 : t;
    t = t > 1.0 ? 1.0 : t;
    wx = apx - t * s->ex;
    wy = apy - t * s->ey;
    *t_out = t;
    *wx_out = wx;
    *wy_out = wy;
    return sqrt(wx * wx + wy * wy);
}

static inline double pair_d(const Seg *s, double px, double py)
{
    double t, wx, wy;
    return pair(s, px, py, &t, &wx, &wy);
}

/* numpy's pairwise summation of a contiguous float64 array (its DOUBLE_pairwise_sum). */
static double pairwise_sum(const double *a, Py_ssize_t n)
{
    if (n < 8) {
        double res = 0.0;
        for (Py_ssize_t i = 0; i < n; i++)
            res += a[i];
        return res;
    }
    if (n <= 128) {
        double r[8], res;
        Py_ssize_t i;
        for (int j = 0; j < 8; j++)
            r[j] = a[j];
        for (i = 8; i < n - (n % 8); i += 8)
            for (int j = 0; j < 8; j++)
                r[j] += a[i + j];
        res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; i++)
            res += a[i];
        return res;
    }
    {
        Py_ssize_t n2 = n / 2;
        n2 -= n2 % 8;
        return pairwise_sum(a, n2) + pairwise_sum(a + n2, n - n2);
    }
}

/* Check paths of n points ending in `last` (2) against points (M, 2) and req (n, M); M out. */
static int shapes(Py_ssize_t n, Py_ssize_t last, Buf *p, Buf *r, Py_ssize_t *m)
{
    *m = p->view.shape[0];
    if (last != 2 || p->view.shape[1] != 2) {
        PyErr_SetString(PyExc_ValueError, "paths and points must end in 2 (x, y)");
        return -1;
    }
    if (n < 1) {
        PyErr_SetString(PyExc_ValueError, "a path needs at least 1 point");
        return -1;
    }
    if (r->view.shape[0] != n || r->view.shape[1] != *m) {
        PyErr_Format(PyExc_ValueError, "req must be (%zd, %zd), got (%zd, %zd)", n, *m,
                     r->view.shape[0], r->view.shape[1]);
        return -1;
    }
    return 0;
}

/* One path (n, 2); n, M out. */
static int row_shapes(Buf *x, Buf *p, Buf *r, Py_ssize_t *n, Py_ssize_t *m)
{
    *n = x->view.shape[0];
    return shapes(*n, x->view.shape[1], p, r, m);
}

/* Paths (C, n, 2); C, n, M out. */
static int batch_shapes(Buf *c, Buf *p, Buf *r, Py_ssize_t *count, Py_ssize_t *n,
                        Py_ssize_t *m)
{
    *count = c->view.shape[0];
    *n = c->view.shape[1];
    return shapes(*n, c->view.shape[2], p, r, m);
}

/* Min slack of one path; with `merit`, also the sum of squared violations (pairwise). */
static int row_violation(const double *x, Py_ssize_t n, const double *p, Py_ssize_t m,
                         const double *req, double *low, double *merit)
{
    Seg stack[STACK_SEGMENTS], *s = seg_alloc(n, stack);
    double lowest = INFINITY;
    double *sq = NULL;
    if (!s)
        return -1;
    segments(x, n, s);
    if (merit) {
        sq = PyMem_Malloc((size_t)(n * m > 0 ? n * m : 1) * sizeof(double));
        if (!sq) {
            seg_free(s, stack);
            PyErr_NoMemory();
            return -1;
        }
    }
    for (Py_ssize_t j = 0; j < n; j++) {
        const double *rj = req + j * m;
        for (Py_ssize_t k = 0; k < m; k++) {
            double sl = pair_d(&s[j], p[2 * k], p[2 * k + 1]) - rj[k];
            if (sl < lowest)
                lowest = sl;
            if (sq) {
                double v = sl < 0.0 ? sl : 0.0;
                sq[j * m + k] = v * v;
            }
        }
    }
    *low = lowest;
    if (merit) {
        *merit = pairwise_sum(sq, n * m);
        PyMem_Free(sq);
    }
    seg_free(s, stack);
    return 0;
}

/* min_slack and violation: parse (x, points, req), evaluate; the float, or the pair. */
static PyObject *row_call(PyObject *args, int with_merit)
{
    PyObject *ox, *op, *orq;
    Buf x = {0}, p = {0}, r = {0};
    Py_ssize_t n, m;
    double low, merit;
    PyObject *out = NULL;
    if (!PyArg_ParseTuple(args, "OOO", &ox, &op, &orq))
        return NULL;
    if (take(ox, &x, 2, 0, 0, "x") < 0 || take(op, &p, 2, 0, 0, "points") < 0
        || take(orq, &r, 2, 0, 0, "req") < 0 || row_shapes(&x, &p, &r, &n, &m) < 0)
        goto done;
    if (row_violation(x.view.buf, n, p.view.buf, m, r.view.buf, &low,
                      with_merit ? &merit : NULL) == 0)
        out = with_merit ? Py_BuildValue("(dd)", low, merit) : PyFloat_FromDouble(low);
done:
    release(&x);
    release(&p);
    release(&r);
    return out;
}

PyDoc_STRVAR(min_slack_doc,
             "min_slack(x, points, req) -> float\n\n"
             "Min over segments and points of distance - req of path x (n, 2) [m]; inf "
             "without points.");

static PyObject *py_min_slack(PyObject *self, PyObject *args)
{
    return row_call(args, 0);
}

PyDoc_STRVAR(violation_doc,
             "violation(x, points, req) -> (min_slack, merit)\n\n"
             "Min slack [m] and the sum of squared violations sum(min(slack, 0)^2) [m^2] of "
             "path x (n, 2), summed in numpy's order.");

static PyObject *py_violation(PyObject *self, PyObject *args)
{
    return row_call(args, 1);
}

PyDoc_STRVAR(linearise_doc,
             "linearise(x, points, req, k, inflation, keep, elastic, a, b) -> None\n\n"
             "The linearised clearance constraints a dx <= b of path x (n, 2): per segment "
             "its k pairs of least slack (all of them, in point order, when M <= k; else "
             "by slack, ties by point), written into a (n kk, 2n + elastic) and b (n kk,).\n"
             "As kernels.NumpyKernels.linearise: dd/da = -(1 - t) u, dd/db = -t u; aim r "
             "(inflation 0), min(r + inflation, max(d, r)) (keep) or r + inflation.");

static PyObject *py_linearise(PyObject *self, PyObject *args)
{
    PyObject *ox, *op, *orq, *oa, *ob;
    Py_ssize_t k;
    double inflation;
    int keep, elastic;
    Buf x = {0}, p = {0}, r = {0}, a = {0}, b = {0};
    Py_ssize_t n, m, kk, width;
    Seg stack[STACK_SEGMENTS], *s = NULL;
    double *bestv = NULL;
    Py_ssize_t *besti = NULL;
    PyObject *out = NULL;
    if (!PyArg_ParseTuple(args, "OOOndppOO", &ox, &op, &orq, &k, &inflation, &keep, &elastic,
                          &oa, &ob))
        return NULL;
    if (take(ox, &x, 2, 0, 0, "x") < 0 || take(op, &p, 2, 0, 0, "points") < 0
        || take(orq, &r, 2, 0, 0, "req") < 0 || take(oa, &a, 2, 1, 0, "a") < 0
        || take(ob, &b, 1, 1, 0, "b") < 0 || row_shapes(&x, &p, &r, &n, &m) < 0)
        goto done;
    if (k < 1) {
        PyErr_SetString(PyExc_ValueError, "k must be >= 1");
        goto done;
    }
    kk = m > k ? k : m;
    width = 2 * n + (elastic ? 1 : 0);
    if (a.view.shape[0] != n * kk || a.view.shape[1] != width || b.view.shape[0] != n * kk) {
        PyErr_Format(PyExc_ValueError, "a must be (%zd, %zd) and b (%zd,)", n * kk, width,
                     n * kk);
        goto done;
    }
    bestv = PyMem_Malloc((size_t)(kk > 0 ? kk : 1) * sizeof(double));
    besti = PyMem_Malloc((size_t)(kk > 0 ? kk : 1) * sizeof(Py_ssize_t));
    if (!bestv || !besti) {
        PyErr_NoMemory();
        goto done;
    }
    if (!(s = seg_alloc(n, stack)))
        goto done;
    {
        const double *px = p.view.buf, *req = r.view.buf;
        double *av = a.view.buf, *bv = b.view.buf;
        segments(x.view.buf, n, s);
        memset(av, 0, (size_t)(n * kk * width) * sizeof(double));
        for (Py_ssize_t j = 0; j < n; j++) {
            const double *rj = req + j * m;
            Py_ssize_t have = 0;
            if (m > k) { /* the k least slacks, ascending, ties by point */
                for (Py_ssize_t q = 0; q < m; q++) {
                    double sl = pair_d(&s[j], px[2 * q], px[2 * q + 1]) - rj[q];
                    Py_ssize_t at;
                    if (have == kk && !(sl < bestv[kk - 1]))
                        continue;
                    at = have < kk ? have : kk - 1;
                    while (at > 0 && sl < bestv[at - 1]) {
                        bestv[at] = bestv[at - 1];
                        besti[at] = besti[at - 1];
                        at--;
                    }
                    bestv[at] = sl;
                    besti[at] = q;
                    if (have < kk)
                        have++;
                }
            } else {
                for (Py_ssize_t q = 0; q < m; q++)
                    besti[q] = q;
            }
            for (Py_ssize_t i = 0; i < kk; i++) {
                Py_ssize_t q = besti[i], row = j * kk + i;
                double t, wx, wy, ux, uy, aim, rq = rj[q];
                double d = pair(&s[j], px[2 * q], px[2 * q + 1], &t, &wx, &wy);
                double *ar = av + row * width;
                if (d < 1e-9) { /* a point on the segment: its left normal */
                    double inv_len = 1.0 / sqrt(s[j].len2);
                    ux = -s[j].ey * inv_len;
                    uy = s[j].ex * inv_len;
                } else {
                    double inv = 1.0 / d;
                    ux = wx * inv;
                    uy = wy * inv;
                }
                if (inflation == 0.0)
                    aim = rq;
                else if (keep) {
                    double hi = rq + inflation, lo = d > rq ? d : rq;
                    aim = hi < lo ? hi : lo;
                } else
                    aim = rq + inflation;
                ar[2 * j] = t * ux;
                ar[2 * j + 1] = t * uy;
                if (j > 0) {
                    ar[2 * j - 2] = (1.0 - t) * ux;
                    ar[2 * j - 1] = (1.0 - t) * uy;
                }
                if (elastic)
                    ar[2 * n] = -1.0;
                bv[row] = d - aim;
            }
        }
    }
    out = Py_None;
    Py_INCREF(out);
done:
    seg_free(s, stack);
    PyMem_Free(bestv);
    PyMem_Free(besti);
    release(&x);
    release(&p);
    release(&r);
    release(&a);
    release(&b);
    return out;
}

/* Whether point q keeps req from every segment of s (slack >= 0 everywhere). */
static inline int point_clear(const Seg *s, Py_ssize_t n, const double *px, const double *req,
                              Py_ssize_t m, Py_ssize_t q)
{
    for (Py_ssize_t j = 0; j < n; j++)
        if (!(pair_d(&s[j], px[2 * q], px[2 * q + 1]) - req[j * m + q] >= 0.0))
            return 0;
    return 1;
}

PyDoc_STRVAR(first_feasible_doc,
             "first_feasible(cand, points, req, hint) -> int\n\n"
             "Index of the first path of cand (C, n, 2) whose slack is >= 0 from every point, "
             "or -1. hint: int64 point indices to check first (those that block Q_ref); a "
             "point that made a path fail is checked first against the next ones (speed "
             "only: the answer is the first feasible path).");

static PyObject *py_first_feasible(PyObject *self, PyObject *args)
{
    PyObject *oc, *op, *orq, *oh;
    Buf c = {0}, p = {0}, r = {0}, h = {0};
    Py_ssize_t count, n, m, ring[RING], held = 0;
    Seg stack[STACK_SEGMENTS], *s = NULL;
    PyObject *out = NULL;
    if (!PyArg_ParseTuple(args, "OOOO", &oc, &op, &orq, &oh))
        return NULL;
    if (take(oc, &c, 3, 0, 0, "cand") < 0 || take(op, &p, 2, 0, 0, "points") < 0
        || take(orq, &r, 2, 0, 0, "req") < 0 || take(oh, &h, 1, 0, 1, "hint") < 0
        || batch_shapes(&c, &p, &r, &count, &n, &m) < 0 || !(s = seg_alloc(n, stack)))
        goto done;
    {
        const double *cv = c.view.buf, *px = p.view.buf, *req = r.view.buf;
        const int64_t *hv = h.view.buf;
        Py_ssize_t found = -1;
        for (Py_ssize_t i = 0; i < h.view.shape[0] && held < RING; i++) {
            if (hv[i] < 0 || hv[i] >= m) {
                PyErr_SetString(PyExc_ValueError, "hint holds a point index out of range");
                goto done;
            }
            ring[held++] = (Py_ssize_t)hv[i];
        }
        for (Py_ssize_t ci = 0; ci < count && found < 0; ci++) {
            Py_ssize_t bad = -1;
            segments(cv + ci * n * 2, n, s);
            for (Py_ssize_t i = 0; i < held; i++)
                if (!point_clear(s, n, px, req, m, ring[i])) {
                    bad = i;
                    break;
                }
            if (bad >= 0) { /* move it to the front */
                Py_ssize_t q = ring[bad];
                memmove(ring + 1, ring, (size_t)bad * sizeof(Py_ssize_t));
                ring[0] = q;
                continue;
            }
            for (Py_ssize_t j = 0; j < n && bad < 0; j++) {
                const double *rj = req + j * m;
                for (Py_ssize_t q = 0; q < m; q++)
                    if (!(pair_d(&s[j], px[2 * q], px[2 * q + 1]) - rj[q] >= 0.0)) {
                        bad = q;
                        break;
                    }
            }
            if (bad < 0) {
                found = ci;
                break;
            }
            if (held < RING)
                held++;
            memmove(ring + 1, ring, (size_t)(held - 1) * sizeof(Py_ssize_t));
            ring[0] = bad;
        }
        out = PyLong_FromSsize_t(found);
    }
done:
    seg_free(s, stack);
    release(&c);
    release(&p);
    release(&r);
    release(&h);
    return out;
}

PyDoc_STRVAR(largest_slack_doc,
             "largest_slack(cand, points, req, count) -> tuple\n\n"
             "The count paths of cand (C, n, 2) of largest min slack, largest first, ties "
             "lower index first (argsort(-min_slack, stable)[:count]); a path is given up as "
             "soon as its slack so far cannot reach the count-th largest.");

static PyObject *py_largest_slack(PyObject *self, PyObject *args)
{
    PyObject *oc, *op, *orq;
    Py_ssize_t want;
    Buf c = {0}, p = {0}, r = {0};
    Py_ssize_t count, n, m, have = 0;
    Seg stack[STACK_SEGMENTS], *s = NULL;
    double *topv = NULL;
    Py_ssize_t *topi = NULL;
    PyObject *out = NULL;
    if (!PyArg_ParseTuple(args, "OOOn", &oc, &op, &orq, &want))
        return NULL;
    if (take(oc, &c, 3, 0, 0, "cand") < 0 || take(op, &p, 2, 0, 0, "points") < 0
        || take(orq, &r, 2, 0, 0, "req") < 0 || batch_shapes(&c, &p, &r, &count, &n, &m) < 0)
        goto done;
    if (want < 0) {
        PyErr_SetString(PyExc_ValueError, "count must be >= 0");
        goto done;
    }
    want = want < count ? want : count;
    topv = PyMem_Malloc((size_t)(want + 1) * sizeof(double));
    topi = PyMem_Malloc((size_t)(want + 1) * sizeof(Py_ssize_t));
    if (!topv || !topi) {
        PyErr_NoMemory();
        goto done;
    }
    if (!(s = seg_alloc(n, stack)))
        goto done;
    {
        const double *cv = c.view.buf, *px = p.view.buf, *req = r.view.buf;
        for (Py_ssize_t ci = 0; ci < count && want > 0; ci++) {
            double low = INFINITY;
            int full = have == want, out_of_reach = 0;
            double bar = full ? topv[want - 1] : -INFINITY;
            Py_ssize_t at;
            segments(cv + ci * n * 2, n, s);
            for (Py_ssize_t j = 0; j < n && !out_of_reach; j++) {
                const double *rj = req + j * m;
                for (Py_ssize_t q = 0; q < m; q++) {
                    double sl = pair_d(&s[j], px[2 * q], px[2 * q + 1]) - rj[q];
                    if (sl < low) {
                        low = sl;
                        if (full && !(low > bar)) {
                            out_of_reach = 1;
                            break;
                        }
                    }
                }
            }
            if (out_of_reach || (full && !(low > bar)))
                continue;
            at = full ? want - 1 : have; /* after every larger or equal one */
            while (at > 0 && low > topv[at - 1]) {
                topv[at] = topv[at - 1];
                topi[at] = topi[at - 1];
                at--;
            }
            topv[at] = low;
            topi[at] = ci;
            if (!full)
                have++;
        }
        out = PyTuple_New(have);
        for (Py_ssize_t i = 0; out && i < have; i++)
            PyTuple_SET_ITEM(out, i, PyLong_FromSsize_t(topi[i]));
    }
done:
    seg_free(s, stack);
    PyMem_Free(topv);
    PyMem_Free(topi);
    release(&c);
    release(&p);
    release(&r);
    return out;
}

/* -- the follower's pursued point (core.runtime.pursued_point), float32 ---------------------- */

/* numpy's minimum / maximum of two float32 (a NaN in either wins) and clip(x, 0, 1). */
static float np_min(float a, float b) { return (a <= b || isnan(a)) ? a : b; }
static float np_max(float a, float b) { return (a >= b || isnan(a)) ? a : b; }
static float np_clip01(float x)
{
    float m = isnan(x) ? x : (x > 0.0f ? x : 0.0f);
    return isnan(m) ? m : (m < 1.0f ? m : 1.0f);
}

/* float32 arrays, or bool with `boolean` (the follower's and the APF's). */
static int take32(PyObject *obj, Buf *b, int ndim, int writable, int boolean, const char *name)
{
    return take_kind(obj, b, ndim, writable, boolean ? '?' : 'f', name);
}

PyDoc_STRVAR(pursue_doc,
"pursue(path, look, points, mask, required, out)\n\n"
"runtime.pursued_point with obstacles, per row: the points at the arc lengths look (K+1,)\n"
"(points_along), the farthest of the first K whose chord from the origin keeps `required`\n"
"from every masked point (chord_clearance >= 0), else the last; out (B, 3) = (x, y, path\n"
"length). path (B, n, 2), points (B, M, 2), required (B, M) float32, mask (B, M) bool.");

static PyObject *py_pursue(PyObject *self, PyObject *args)
{
    PyObject *opath, *olook, *opts, *omask, *oreq, *oout;
    Buf pa = {0}, lk = {0}, pt = {0}, mk = {0}, rq = {0}, ou = {0};
    PyObject *ret = NULL;
    float *buf = NULL;
    if (!PyArg_ParseTuple(args, "OOOOOO", &opath, &olook, &opts, &omask, &oreq, &oout))
        return NULL;
    if (take32(opath, &pa, 3, 0, 0, "path") < 0 || take32(olook, &lk, 1, 0, 0, "look") < 0
        || take32(opts, &pt, 3, 0, 0, "points") < 0 || take32(omask, &mk, 2, 0, 1, "mask") < 0
        || take32(oreq, &rq, 2, 0, 0, "required") < 0 || take32(oout, &ou, 2, 1, 0, "out") < 0)
        goto done;
    {
        Py_ssize_t b = pa.view.shape[0], n = pa.view.shape[1], k1 = lk.view.shape[0];
        Py_ssize_t m = pt.view.shape[1];
        if (pa.view.shape[2] != 2 || n < 1 || k1 < 2 || pt.view.shape[0] != b
            || pt.view.shape[2] != 2 || mk.view.shape[0] != b || mk.view.shape[1] != m
            || rq.view.shape[0] != b || rq.view.shape[1] != m || ou.view.shape[0] != b
            || ou.view.shape[1] != 3) {
            PyErr_SetString(PyExc_ValueError, "pursue: shapes do not match (path (B, n>=1, 2), "
                            "look (K+1>=2,), points (B, M, 2), mask and required (B, M), "
                            "out (B, 3))");
            goto done;
        }
        /* per row: pts (n+1, 2), seg (n, 2), seg_len (n), cum (n), along (k1, 2) */
        buf = PyMem_Malloc((size_t)(2 * (n + 1) + 4 * n + 2 * k1) * sizeof(float));
        if (!buf) {
            PyErr_NoMemory();
            goto done;
        }
        const float *path = pa.view.buf, *look = lk.view.buf, *pts = pt.view.buf;
        const float *req = rq.view.buf;
        const char *mask = mk.view.buf;
        float *out = ou.view.buf;
        float *p = buf, *seg = p + 2 * (n + 1), *len = seg + 2 * n, *cum = len + n;
        float *along = cum + n;
        for (Py_ssize_t r = 0; r < b; r++) {
            const float *q = path + r * n * 2, *pr = pts + r * m * 2, *rr = req + r * m;
            const char *mr = mask + r * m;
            float total;
            Py_ssize_t first = -1;
            p[0] = 0.0f;
            p[1] = 0.0f;
            memcpy(p + 2, q, (size_t)n * 2 * sizeof(float));
            for (Py_ssize_t i = 0; i < n; i++) { /* points_along: segments, their lengths */
                float sx = p[2 * i + 2] - p[2 * i], sy = p[2 * i + 3] - p[2 * i + 1];
                seg[2 * i] = sx;
                seg[2 * i + 1] = sy;
                len[i] = sqrtf(sx * sx + sy * sy);
                cum[i] = i ? cum[i - 1] + len[i] : len[i];
            }
            total = cum[n - 1];
            for (Py_ssize_t k = 0; k < k1; k++) {
                float sk = np_min(look[k], total), before, t;
                Py_ssize_t idx = 0;
                for (Py_ssize_t i = 0; i < n; i++)
                    idx += cum[i] < sk;
                if (idx > n - 1)
                    idx = n - 1;
                before = idx > 0 ? cum[idx - 1] : 0.0f;
                t = np_clip01((sk - before) / np_max(len[idx], (float)1e-9));
                along[2 * k] = p[2 * idx] + t * seg[2 * idx];
                along[2 * k + 1] = p[2 * idx + 1] + t * seg[2 * idx + 1];
            }
            for (Py_ssize_t k = 0; k < k1 - 1 && first < 0; k++) { /* chord_clearance >= 0 */
                float tx = along[2 * k], ty = along[2 * k + 1];
                float len2 = np_max(tx * tx + ty * ty, (float)1e-12), low = INFINITY;
                for (Py_ssize_t j = 0; j < m; j++) {
                    float px = pr[2 * j], py = pr[2 * j + 1], t, dx, dy, gap;
                    if (!mr[j])
                        continue;
                    t = np_clip01((px * tx + py * ty) / len2);
                    dx = px - t * tx;
                    dy = py - t * ty;
                    gap = sqrtf(dx * dx + dy * dy) - rr[j];
                    if (isnan(gap)) {
                        low = gap;
                        break;
                    }
                    if (gap < low)
                        low = gap;
                }
                if (m == 0 || low >= 0.0f)
                    first = k;
            }
            if (first < 0)
                first = k1 - 1;
            out[3 * r] = along[2 * first];
            out[3 * r + 1] = along[2 * first + 1];
            out[3 * r + 2] = total;
        }
    }
    ret = Py_None;
    Py_INCREF(ret);
done:
    PyMem_Free(buf);
    release(&pa);
    release(&lk);
    release(&pt);
    release(&mk);
    release(&rq);
    release(&ou);
    return ret;
}

/* -- the APF's repulsion (core.runtime.repulsion, Eq. 10), float32 ------------------------- */

PyDoc_STRVAR(repulsion_doc,
"repulsion(path, points, mask, k_rep, margin, moved, r_safe, min_distance, out)\n\n"
"runtime.repulsion: out (B, n, 2) = k_rep x the sum over the masked points within r_safe of\n"
"(1/d - 1/r_safe) / d^2 along (q - p) / |q - p|, d = |q - p| - margin (>= min_distance),\n"
"the points moved by `moved` (B, n, M, 2) when not None; the sum in numpy's order (0, then\n"
"point by point). path (B, n, 2), points (B, M, 2), margin (B, M) or None, k_rep (B,)\n"
"float32; mask (B, M) bool.");

static PyObject *py_repulsion(PyObject *self, PyObject *args)
{
    PyObject *opath, *opts, *omask, *ok, *omargin, *omoved, *oout;
    double r_safe, min_distance;
    Buf pa = {0}, pt = {0}, mk = {0}, kr = {0}, mg = {0}, mv = {0}, ou = {0};
    PyObject *ret = NULL;
    if (!PyArg_ParseTuple(args, "OOOOOOddO", &opath, &opts, &omask, &ok, &omargin, &omoved,
                          &r_safe, &min_distance, &oout))
        return NULL;
    if (take32(opath, &pa, 3, 0, 0, "path") < 0 || take32(opts, &pt, 3, 0, 0, "points") < 0
        || take32(omask, &mk, 2, 0, 1, "mask") < 0 || take32(ok, &kr, 1, 0, 0, "k_rep") < 0
        || (omargin != Py_None && take32(omargin, &mg, 2, 0, 0, "margin") < 0)
        || (omoved != Py_None && take32(omoved, &mv, 4, 0, 0, "moved") < 0)
        || take32(oout, &ou, 3, 1, 0, "out") < 0)
        goto done;
    {
        Py_ssize_t b = pa.view.shape[0], n = pa.view.shape[1], m = pt.view.shape[1];
        if (pa.view.shape[2] != 2 || pt.view.shape[0] != b || pt.view.shape[2] != 2
            || mk.view.shape[0] != b || mk.view.shape[1] != m || kr.view.shape[0] != b
            || (mg.held && (mg.view.shape[0] != b || mg.view.shape[1] != m))
            || (mv.held && (mv.view.shape[0] != b || mv.view.shape[1] != n
                            || mv.view.shape[2] != m || mv.view.shape[3] != 2))
            || ou.view.shape[0] != b || ou.view.shape[1] != n || ou.view.shape[2] != 2) {
            PyErr_SetString(PyExc_ValueError, "repulsion: shapes do not match (path (B, n, 2), "
                            "points (B, M, 2), mask and margin (B, M), k_rep (B,), moved "
                            "(B, n, M, 2), out (B, n, 2))");
            goto done;
        }
        const float *path = pa.view.buf, *pts = pt.view.buf, *k_rep = kr.view.buf;
        const float *margin = mg.held ? mg.view.buf : NULL, *moved = mv.held ? mv.view.buf : NULL;
        const char *mask = mk.view.buf;
        float *out = ou.view.buf;
        /* numpy's scalars: python floats cast to float32 (1 / r_safe computed in double) */
        const float rs = (float)r_safe, inv = (float)(1.0 / r_safe), md = (float)min_distance;
        const float eps = (float)1e-9;
        for (Py_ssize_t r = 0; r < b; r++) {
            for (Py_ssize_t i = 0; i < n; i++) {
                float qx = path[(r * n + i) * 2], qy = path[(r * n + i) * 2 + 1];
                float ax = 0.0f, ay = 0.0f;
                const float *mvi = moved ? moved + (r * n + i) * m * 2 : NULL;
                for (Py_ssize_t j = 0; j < m; j++) {
                    float dx = qx - pts[(r * m + j) * 2], dy = qy - pts[(r * m + j) * 2 + 1];
                    float centre, d, mag, cen;
                    if (mvi) {
                        dx = dx - mvi[2 * j];
                        dy = dy - mvi[2 * j + 1];
                    }
                    centre = sqrtf(dx * dx + dy * dy);
                    d = margin ? centre - margin[r * m + j] : centre;
                    d = np_max(d, md);
                    mag = (mask[r * m + j] && d <= rs) ? (1.0f / d - inv) / (d * d) : 0.0f;
                    cen = np_max(centre, eps);
                    ax = ax + mag * (dx / cen);
                    ay = ay + mag * (dy / cen);
                }
                out[(r * n + i) * 2] = k_rep[r] * ax;
                out[(r * n + i) * 2 + 1] = k_rep[r] * ay;
            }
        }
    }
    ret = Py_None;
    Py_INCREF(ret);
done:
    release(&pa);
    release(&pt);
    release(&mk);
    release(&kr);
    release(&mg);
    release(&mv);
    release(&ou);
    return ret;
}

/* -- the scan's policy bins (core.observation.adapt_scan), float64 in, float32 out ------------ */

PyDoc_STRVAR(bin_scan_doc,
"bin_scan(values, idx, out, range_min, range_max, spec_min, spec_max, plain) -> negatives\n\n"
"adapt_scan's binning: each reading into its policy bin idx (n,) int64, a bin keeps the\n"
"shortest, a bin no reading fell in copies the nearest bin that has one (circularly, the\n"
"lower bin of two as near), out (beams,) float32. plain: values (n,) float64 are the raw\n"
"ranges, judged as adapt_scan does without a mount (a valid reading is finite, > 0, within\n"
"[range_min, range_max] and >= spec_min; it is clipped to spec_max, the rest read spec_max);\n"
"returns the count of negative ranges (then out is not written). Not plain: values are the\n"
"readings already; returns 0.");

static PyObject *py_bin_scan(PyObject *self, PyObject *args)
{
    PyObject *ovals, *oidx, *oout;
    double range_min, range_max, spec_min, spec_max;
    int plain;
    Buf va = {0}, ix = {0}, ou = {0};
    PyObject *ret = NULL;
    double *bins = NULL;
    if (!PyArg_ParseTuple(args, "OOOddddp", &ovals, &oidx, &oout, &range_min, &range_max,
                          &spec_min, &spec_max, &plain))
        return NULL;
    if (take(ovals, &va, 1, 0, 0, "values") < 0 || take(oidx, &ix, 1, 0, 1, "idx") < 0
        || take32(oout, &ou, 1, 1, 0, "out") < 0)
        goto done;
    {
        Py_ssize_t n = va.view.shape[0], beams = ou.view.shape[0], negatives = 0;
        const double *v = va.view.buf;
        const int64_t *idx = ix.view.buf;
        float *out = ou.view.buf;
        if (ix.view.shape[0] != n || n < 1 || beams < 1) {
            PyErr_SetString(PyExc_ValueError, "bin_scan: values and idx must be (n,), n >= 1; "
                            "out (beams,), beams >= 1");
            goto done;
        }
        for (Py_ssize_t i = 0; i < n; i++) {
            if (idx[i] < 0 || idx[i] >= beams) {
                PyErr_SetString(PyExc_ValueError, "bin_scan: a bin index outside [0, beams)");
                goto done;
            }
            if (plain && v[i] < 0.0)
                negatives++;
        }
        if (negatives) {
            ret = PyLong_FromSsize_t(negatives);
            goto done;
        }
        bins = PyMem_Malloc((size_t)beams * sizeof(double));
        if (bins == NULL) {
            PyErr_NoMemory();
            goto done;
        }
        for (Py_ssize_t k = 0; k < beams; k++)
            bins[k] = INFINITY;
        for (Py_ssize_t i = 0; i < n; i++) {
            double r = v[i];
            if (plain) {
                int valid = isfinite(r) && r > 0.0 && r >= range_min && r <= range_max
                            && r >= spec_min;
                r = valid ? (r <= spec_max ? r : spec_max) : spec_max;
            }
            if (r < bins[idx[i]])  /* np.minimum.at (no NaN reaches it) */
                bins[idx[i]] = r;
        }
        for (Py_ssize_t k = 0; k < beams; k++) {
            Py_ssize_t best = -1, best_gap = 0;
            if (isfinite(bins[k])) {
                out[k] = (float)bins[k];
                continue;
            }
            for (Py_ssize_t j = 0; j < beams; j++) {  /* the first nearest, as np.argmin */
                Py_ssize_t gap = k > j ? k - j : j - k;
                if (!isfinite(bins[j]))
                    continue;
                gap = gap < beams - gap ? gap : beams - gap;
                if (best < 0 || gap < best_gap) {
                    best = j;
                    best_gap = gap;
                }
            }
            out[k] = (float)bins[best];  /* (a reading fell somewhere: n >= 1) */
        }
        ret = PyLong_FromLong(0);
    }
done:
    PyMem_Free(bins);
    release(&va);
    release(&ix);
    release(&ou);
    return ret;
}

/* -- the APF's obstacle velocities (core.runtime.obstacle_velocities), float32 --------------- */

PyDoc_STRVAR(obstacle_velocities_doc,
"obstacle_velocities(points, mask, nbr, nbr_mask, max_speed, body, out)\n\n"
"runtime.obstacle_velocities per row: each neighbour's velocity (nbr[..., 2:4]) capped at\n"
"max_speed (zero where nbr_mask is off), and each scan point (the first S = M - K of points)\n"
"moving with its nearest neighbour (the first of two as near) where that one is within body\n"
"of it and the point is masked, else still. points (B, M, 2), nbr (B, K, 4), out (B, M, 2)\n"
"float32; mask (B, M), nbr_mask (B, K) bool; max_speed, body [m/s], [m] as float32.");

static PyObject *py_obstacle_velocities(PyObject *self, PyObject *args)
{
    PyObject *opts, *omask, *onbr, *onmask, *oout;
    double max_speed, body;
    Buf pt = {0}, mk = {0}, nb = {0}, nm = {0}, ou = {0};
    PyObject *ret = NULL;
    if (!PyArg_ParseTuple(args, "OOOOddO", &opts, &omask, &onbr, &onmask, &max_speed, &body,
                          &oout))
        return NULL;
    if (take32(opts, &pt, 3, 0, 0, "points") < 0 || take32(omask, &mk, 2, 0, 1, "mask") < 0
        || take32(onbr, &nb, 3, 0, 0, "nbr") < 0 || take32(onmask, &nm, 2, 0, 1, "nbr_mask") < 0
        || take32(oout, &ou, 3, 1, 0, "out") < 0)
        goto done;
    {
        Py_ssize_t b = pt.view.shape[0], m = pt.view.shape[1], k = nb.view.shape[1];
        if (pt.view.shape[2] != 2 || mk.view.shape[0] != b || mk.view.shape[1] != m
            || nb.view.shape[0] != b || nb.view.shape[2] != 4 || nm.view.shape[0] != b
            || nm.view.shape[1] != k || k > m || ou.view.shape[0] != b || ou.view.shape[1] != m
            || ou.view.shape[2] != 2) {
            PyErr_SetString(PyExc_ValueError, "obstacle_velocities: shapes do not match "
                            "(points (B, M, 2), mask (B, M), nbr (B, K, 4), nbr_mask (B, K), "
                            "K <= M, out (B, M, 2))");
            goto done;
        }
        const float *pts = pt.view.buf, *nbr = nb.view.buf;
        const char *mask = mk.view.buf, *nmask = nm.view.buf;
        float *out = ou.view.buf;
        const float cap = (float)max_speed, reach = (float)body;
        Py_ssize_t sn = m - k;
        for (Py_ssize_t r = 0; r < b; r++) {
            const float *nr = nbr + r * k * 4;
            const char *nmr = nmask + r * k;
            float *vel = out + (r * m + sn) * 2;  /* the neighbours' rows of out */
            for (Py_ssize_t j = 0; j < k; j++) {
                float vx = nr[4 * j + 2], vy = nr[4 * j + 3];
                float speed = sqrtf(vx * vx + vy * vy);
                float f = cap / np_max(speed, cap);
                vel[2 * j] = nmr[j] ? vx * f : 0.0f;
                vel[2 * j + 1] = nmr[j] ? vy * f : 0.0f;
            }
            for (Py_ssize_t i = 0; i < sn; i++) {
                float px = pts[(r * m + i) * 2], py = pts[(r * m + i) * 2 + 1];
                float best = INFINITY;
                Py_ssize_t at = 0;
                int nan = 0;
                for (Py_ssize_t j = 0; j < k; j++) {
                    float dx, dy, d;
                    if (!nmr[j])
                        continue;  /* inf: never the nearest (argmin's first inf is j = 0) */
                    dx = px - nr[4 * j];
                    dy = py - nr[4 * j + 1];
                    d = sqrtf(dx * dx + dy * dy);
                    if (isnan(d))
                        nan = 1;
                    else if (d < best) {
                        best = d;
                        at = j;
                    }
                }
                /* numpy's min is NaN where a NaN is: never within reach */
                int moving = k > 0 && !nan && best <= reach && mask[r * m + i];
                out[(r * m + i) * 2] = moving ? vel[2 * at] : 0.0f;
                out[(r * m + i) * 2 + 1] = moving ? vel[2 * at + 1] : 0.0f;
            }
        }
    }
    ret = Py_None;
    Py_INCREF(ret);
done:
    release(&pt);
    release(&mk);
    release(&nb);
    release(&nm);
    release(&ou);
    return ret;
}

static PyMethodDef methods[] = {
    {"obstacle_velocities", py_obstacle_velocities, METH_VARARGS,
     obstacle_velocities_doc},
    {"bin_scan", py_bin_scan, METH_VARARGS, bin_scan_doc},
    {"repulsion", py_repulsion, METH_VARARGS, repulsion_doc},
    {"pursue", py_pursue, METH_VARARGS, pursue_doc},
    {"min_slack", py_min_slack, METH_VARARGS, min_slack_doc},
    {"violation", py_violation, METH_VARARGS, violation_doc},
    {"linearise", py_linearise, METH_VARARGS, linearise_doc},
    {"first_feasible", py_first_feasible, METH_VARARGS, first_feasible_doc},
    {"largest_slack", py_largest_slack, METH_VARARGS, largest_slack_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_ckernels",
    "The robot's inner loops in C (the sqp refinement's, kernels.py; the follower's "
    "pursued point, the APF's repulsion and obstacle velocities, runtime.py; the scan's policy bins, "
    "observation.py): numpy's values, bit for bit.", -1,
    methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__ckernels(void)
{
    return PyModule_Create(&module);
}
