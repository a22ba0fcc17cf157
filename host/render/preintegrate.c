#include "render/preintegrate.h"

#include <math.h>
#include <stdlib.h>

int preint_side(int entries) {
    return entries < PREINT_MAX_SIDE ? entries : PREINT_MAX_SIDE;
}

int preint_margin(int entries, int side) {
    return (int)ceil((entries - 1) / (double)(side - 1)) + 1;
}

size_t preint_bytes(int side) {
    return (size_t)side * side * 4 * sizeof(float);
}

/* Running integrals over the render table in entry units: t[e] of sigma,
 * k[3e + c] of sigma times colour c, from entry 0 to entry e. */
typedef struct {
    const tf_table *table;
    double *sigma, *t, *k;
} preint_sums;

static double preint_sigma(float alpha) {
    /* An opaque entry keeps a finite (very large) extinction. */
    double a = alpha < 1.0f ? (double)alpha : 1.0 - 1e-12;
    return a > 0.0 ? -log1p(-a) : 0.0;
}

static double preint_colour(const tf_table *tb, int e, int c) {
    return tb->rgba[4 * e + c];
}

/* The integrals over [e, e + f] of sigma and of sigma * colour, both linear
 * in the entry, in closed form. */
static void preint_partial(const preint_sums *s, int e, double f, double *t, double k[3]) {
    double s0 = s->sigma[e], ds = s->sigma[e + 1] - s0;
    *t = s0 * f + ds * f * f / 2;
    for (int c = 0; c < 3; c++) {
        double c0 = preint_colour(s->table, e, c), dc = preint_colour(s->table, e + 1, c) - c0;
        k[c] = s0 * c0 * f + (s0 * dc + c0 * ds) * f * f / 2 + ds * dc * f * f * f / 3;
    }
}

static int preint_sums_make(const tf_table *tb, preint_sums *s) {
    int n = tb->entries;
    s->table = tb;
    s->sigma = malloc(sizeof(double) * n);
    s->t = malloc(sizeof(double) * n);
    s->k = malloc(sizeof(double) * 3 * n);
    if (!s->sigma || !s->t || !s->k)
        return -1;
    for (int e = 0; e < n; e++)
        s->sigma[e] = preint_sigma(tb->rgba[4 * e + 3]);
    s->t[0] = s->k[0] = s->k[1] = s->k[2] = 0.0;
    for (int e = 0; e + 1 < n; e++) {
        double t, k[3];
        preint_partial(s, e, 1.0, &t, k);
        s->t[e + 1] = s->t[e] + t;
        for (int c = 0; c < 3; c++)
            s->k[3 * (e + 1) + c] = s->k[3 * e + c] + k[c];
    }
    return 0;
}

static void preint_sums_free(preint_sums *s) {
    free(s->sigma);
    free(s->t);
    free(s->k);
}

/* The running integrals at x (entry units, 0 <= x <= entries - 1). */
static void preint_at(const preint_sums *s, double x, double *t, double k[3]) {
    int n = s->table->entries, e = (int)x;
    e = e < n - 2 ? e : n - 2;
    double pt, pk[3];
    preint_partial(s, e, x - e, &pt, pk);
    *t = s->t[e] + pt;
    for (int c = 0; c < 3; c++)
        k[c] = s->k[3 * e + c] + pk[c];
}

/* The render table at x, interpolated as the kernels do (in float). */
static void preint_lookup(const tf_table *tb, double x, float out[4]) {
    int n = tb->entries, e = (int)x;
    e = e < n - 2 ? e : n - 2;
    float f = (float)(x - e);
    for (int c = 0; c < 4; c++) {
        float v0 = tb->rgba[4 * e + c], v1 = tb->rgba[4 * (e + 1) + c];
        out[c] = v0 + f * (v1 - v0);
    }
}

static float preint_clamp01(double v) {
    return (float)(v < 0.0 ? 0.0 : v > 1.0 ? 1.0 : v);
}

/* Node (i, j) from the running integrals at both ends (x: entry units). */
static void preint_segment(const preint_sums *s, double xi, double xj, const double ti,
                           const double ki[3], double tj, const double kj[3], float out[4]) {
    double depth = (tj - ti) / (xj - xi); /* mean sigma over the segment: one step's */
    out[3] = preint_clamp01(-expm1(-depth));
    double dt = tj - ti;
    float ci[4], cj[4];
    if (dt != 0.0) {
        for (int c = 0; c < 3; c++)
            out[c] = preint_clamp01((kj[c] - ki[c]) / dt);
        return;
    }
    /* Transparent: any colour; the mean of the ends keeps interpolation smooth. */
    preint_lookup(s->table, xi, ci);
    preint_lookup(s->table, xj, cj);
    for (int c = 0; c < 3; c++)
        out[c] = 0.5f * (ci[c] + cj[c]);
}

int preint_build(const tf_table *table, int side, preint_table *out, ivr_err *err) {
    out->side = 0;
    out->rgba = NULL;
    if (table->entries < 2 || side < 2)
        return ivr_fail(err, "pre-integration: %d table entries, %d nodes (need 2 or more)",
                        table->entries, side);
    int n = table->entries;
    preint_sums s;
    double *t = malloc(sizeof(double) * side), *k = malloc(sizeof(double) * 3 * side);
    float *rgba = malloc(preint_bytes(side));
    if (preint_sums_make(table, &s) || !t || !k || !rgba) {
        preint_sums_free(&s);
        free(t);
        free(k);
        free(rgba);
        return ivr_fail(err, "pre-integration: out of memory (%d nodes a side)", side);
    }
    double dx = (n - 1) / (double)(side - 1);
    for (int i = 0; i < side; i++)
        preint_at(&s, i == side - 1 ? n - 1 : i * dx, &t[i], &k[3 * i]);
    for (int i = 0; i < side; i++) {
        double xi = i == side - 1 ? n - 1 : i * dx;
        for (int j = 0; j < side; j++) {
            float *o = rgba + 4 * ((size_t)i * side + j);
            double xj = j == side - 1 ? n - 1 : j * dx;
            if (i == j) /* a segment of one value: post-classification's sample */
                preint_lookup(table, xi, o);
            else
                preint_segment(&s, xi, xj, t[i], &k[3 * i], t[j], &k[3 * j], o);
        }
    }
    preint_sums_free(&s);
    free(t);
    free(k);
    out->side = side;
    out->lo = table->lo;
    out->hi = table->hi;
    out->rgba = rgba;
    return 0;
}

void preint_free(preint_table *t) {
    if (t) {
        free(t->rgba);
        t->rgba = NULL;
        t->side = 0;
    }
}
