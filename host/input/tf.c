/* Transfer functions (docs/design.md: Transfer functions): parsing
 * the text format and ParaView JSON presets, built-in presets, piecewise
 * linear evaluation and the opacity-corrected table the kernels sample.
 *
 * Control points are non-decreasing in value. Two points at the same value
 * make a step: evaluation is right-continuous (at the shared value it takes
 * the later point), so "0.5 0 0 0 0" followed by "0.5 1 1 1 1" switches from
 * black to white at 0.5 without a ramp. */
#include "input/tf.h"

#include "base/textfile.h"

#include <cjson/cJSON.h>

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

/* Larger files are refused: a transfer function is at most TF_MAX_POINTS
 * lines, so anything this big is the wrong file (a volume, say). */
#define TF_MAX_FILE_BYTES ((size_t)16 << 20)
/* Longest number token in a text file; longer ones are refused. */
#define TF_TOKEN_MAX 64
/* Most table entries tf_table_build accepts (keeps entries*4 floats sane). */
#define TF_MAX_TABLE_ENTRIES (1 << 24)

static const char *tf_name(const char *name) {
    return name ? name : "<transfer function>";
}

/* ---- evaluation ---- */

/* Index of the first point whose value is > v (right) or >= v (!right). */
static int tf_bound(const tf_point *p, int n, double v, int right) {
    int lo = 0, hi = n;
    while (lo < hi) {
        int mid = lo + (hi - lo) / 2;
        int after = right ? p[mid].value > v : p[mid].value >= v;
        if (after) {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    return lo;
}

/* Linear interpolation kept inside [min(a,b), max(a,b)] so rounding never
 * pushes a component in [0,1] out of it. */
static double tf_lerp(double a, double b, double t) {
    double v = a + t * (b - a);
    double mn = a < b ? a : b, mx = a < b ? b : a;
    return v < mn ? mn : (v > mx ? mx : v);
}

/* Evaluates points p[0..n) at v; `right` picks the right limit at a step
 * (the usual rule), otherwise the left limit (used when merging). */
static void tf_eval_side(const tf_point *p, int n, double v, int right, double rgba[4]) {
    if (n <= 0) {
        rgba[0] = rgba[1] = rgba[2] = rgba[3] = 0.0;
        return;
    }
    int i = tf_bound(p, n, v, right);
    if (i == 0 || i == n) {
        memcpy(rgba, p[i == 0 ? 0 : n - 1].rgba, 4 * sizeof(double));
        return;
    }
    const tf_point *a = &p[i - 1], *b = &p[i];
    if (v == b->value || v == a->value) { /* exact at points, so merging sees no false steps */
        memcpy(rgba, (v == b->value ? b : a)->rgba, 4 * sizeof(double));
        return;
    }
    double t = (v - a->value) / (b->value - a->value); /* denominator > 0 by tf_bound */
    for (int c = 0; c < 4; c++) {
        rgba[c] = tf_lerp(a->rgba[c], b->rgba[c], t);
    }
}

void tf_evaluate(const tf_function *tf, double value, double rgba[4]) {
    tf_eval_side(tf->points, tf->count, value, 1, rgba);
}

/* Written as -expm1(log1p(-a) * r) rather than 1 - pow(1 - a, r) so small
 * opacities keep their precision; the ends are exact by construction. */
double tf_correct_opacity(double alpha, double step, double unit) {
    if (!(alpha > 0.0)) {
        return 0.0;
    }
    if (alpha >= 1.0) {
        return 1.0;
    }
    double ratio = step / unit;
    if (ratio == 1.0) {
        return alpha;
    }
    double corrected = -expm1(log1p(-alpha) * ratio);
    return corrected < 0.0 ? 0.0 : (corrected > 1.0 ? 1.0 : corrected);
}

/* ---- validation shared by every source ---- */

static int tf_check_range(double lo, double hi, const char *what, ivr_err *err) {
    if (!isfinite(lo) || !isfinite(hi) || !(hi > lo)) {
        return ivr_fail(err, "%s: data range [%g, %g] is empty or not finite", what, lo, hi);
    }
    return 0;
}

static int tf_in_unit(double v) {
    return v >= 0.0 && v <= 1.0;
}

/* Maps x from [x0, x1] onto [lo, hi], hitting both ends exactly; a
 * degenerate source range maps everything to lo. */
static double tf_rescale(double x, double x0, double x1, double lo, double hi) {
    if (!(x1 > x0) || x <= x0) {
        return lo;
    }
    if (x >= x1) {
        return hi;
    }
    return lo + (x - x0) / (x1 - x0) * (hi - lo);
}

/* ---- text format ---- */

static int tf_is_blank(char c) {
    return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f';
}

/* Parses one number token; the whole token must be consumed. */
static int tf_parse_number(const char *tok, size_t len, double *out) {
    char buf[TF_TOKEN_MAX];
    if (len >= sizeof buf) {
        return -1;
    }
    memcpy(buf, tok, len);
    buf[len] = '\0';
    char *end = NULL;
    *out = strtod(buf, &end);
    return end == buf + len ? 0 : -1;
}

/* Splits line [s, e) (comment already cut off) into numbers: up to 5 are
 * stored, *nfields counts them all. */
static int tf_split_line(const char *s, const char *e, const char *name, int lineno, double f[5],
                         int *nfields, ivr_err *err) {
    *nfields = 0;
    while (s < e) {
        while (s < e && tf_is_blank(*s)) {
            s++;
        }
        const char *tok = s;
        while (s < e && !tf_is_blank(*s)) {
            s++;
        }
        if (s == tok) {
            break;
        }
        double v;
        if (tf_parse_number(tok, (size_t)(s - tok), &v) != 0) {
            int shown = s - tok > 32 ? 32 : (int)(s - tok);
            return ivr_fail(err, "%s:%d: cannot parse '%.*s%s' as a number", name, lineno, shown,
                            tok, s - tok > 32 ? "..." : "");
        }
        if (*nfields < 5) {
            f[*nfields] = v;
        }
        (*nfields)++;
    }
    return 0;
}

/* Checks one parsed control point and appends it. */
static int tf_add_point(tf_function *tf, const double f[5], const char *name, int lineno,
                        ivr_err *err) {
    static const char *const field[5] = {"value", "r", "g", "b", "a"};
    for (int i = 0; i < 5; i++) {
        if (!isfinite(f[i])) {
            return ivr_fail(err, "%s:%d: %s is %g (must be a finite number)", name, lineno,
                            field[i], f[i]);
        }
    }
    for (int i = 1; i < 5; i++) {
        if (!tf_in_unit(f[i])) {
            return ivr_fail(err, "%s:%d: %s = %g is outside [0, 1]", name, lineno, field[i], f[i]);
        }
    }
    if (tf->count > 0 && f[0] < tf->points[tf->count - 1].value) {
        return ivr_fail(err, "%s:%d: value %g is below the previous value %g (values must ascend)",
                        name, lineno, f[0], tf->points[tf->count - 1].value);
    }
    if (tf->count >= TF_MAX_POINTS) {
        return ivr_fail(err, "%s:%d: more than %d control points", name, lineno, TF_MAX_POINTS);
    }
    tf_point *p = &tf->points[tf->count++];
    p->value = f[0];
    memcpy(p->rgba, f + 1, 4 * sizeof(double));
    return 0;
}

/* Handles line [s, e): cuts the comment, skips blank lines, adds the point. */
static int tf_text_line(tf_function *tf, const char *s, const char *e, const char *name, int lineno,
                        ivr_err *err) {
    const char *hash = memchr(s, '#', (size_t)(e - s));
    if (hash) {
        e = hash;
    }
    double f[5];
    int n;
    if (tf_split_line(s, e, name, lineno, f, &n, err) != 0) {
        return -1;
    }
    if (n == 0) {
        return 0;
    }
    if (n != 5) {
        return ivr_fail(err, "%s:%d: expected 5 fields 'value r g b a', found %d", name, lineno, n);
    }
    return tf_add_point(tf, f, name, lineno, err);
}

int tf_parse_text(const char *text, const char *name, tf_function *tf, ivr_err *err) {
    name = tf_name(name);
    tf->count = 0;
    int lineno = 1;
    for (const char *s = text; *s; lineno++) {
        const char *e = strchr(s, '\n');
        if (!e) {
            e = s + strlen(s);
        }
        if (tf_text_line(tf, s, e, name, lineno, err) != 0) {
            tf->count = 0;
            return -1;
        }
        s = *e ? e + 1 : e;
    }
    if (tf->count == 0) {
        return ivr_fail(err, "%s: no control points", name);
    }
    return 0;
}

/* ---- presets, defined on [0,1] ---- */

typedef struct {
    const char *name;
    int count;
    const tf_point *points;
} tf_preset_def;

/* Plain ramp: black and transparent at the low end, white at the high end;
 * a neutral default for any data. Opacity tops out at 0.5 per unit distance. */
static const tf_point tf_grey[] = {
    {0.0, {0.0, 0.0, 0.0, 0.0}},
    {1.0, {1.0, 1.0, 1.0, 0.5}},
};

/* CT bone and skin (a CT scan normalised so air is low and bone high):
 * air and noise transparent; soft tissue a faint skin-coloured shell (the
 * opacity peaks at the air/skin boundary and falls inside, so the body reads
 * as a translucent surface); bone an opaque ivory ramping up at the top. */
static const tf_point tf_ct_bone[] = {
    {0.00, {0.00, 0.00, 0.00, 0.00}},  {0.12, {0.00, 0.00, 0.00, 0.00}},
    {0.20, {0.85, 0.55, 0.45, 0.00}},  {0.27, {0.93, 0.68, 0.56, 0.05}},
    {0.34, {0.90, 0.62, 0.52, 0.015}}, {0.42, {0.88, 0.60, 0.50, 0.015}},
    {0.48, {0.92, 0.86, 0.72, 0.15}},  {0.58, {0.96, 0.92, 0.80, 0.45}},
    {0.80, {1.00, 0.97, 0.90, 0.55}},  {1.00, {1.00, 1.00, 0.96, 0.60}},
};

/* MRI T1 brain: background and CSF (dark in T1) transparent; grey matter a
 * translucent warm grey; white matter (brighter in T1) a light, more opaque
 * cream, so the white-matter core shows through a veil of cortex. Scalp fat
 * is as bright as white matter in T1, so unstripped heads show the scalp as
 * the outer surface; skull-stripped data shows the brain itself. */
static const tf_point tf_mri_brain[] = {
    {0.00, {0.00, 0.00, 0.00, 0.00}}, {0.15, {0.00, 0.00, 0.00, 0.00}},
    {0.28, {0.40, 0.30, 0.30, 0.00}}, {0.40, {0.62, 0.50, 0.48, 0.04}},
    {0.52, {0.70, 0.60, 0.57, 0.05}}, {0.62, {0.92, 0.88, 0.80, 0.25}},
    {0.80, {1.00, 0.98, 0.92, 0.35}}, {1.00, {1.00, 1.00, 1.00, 0.40}},
};

/* Black-body "hot": black, red, yellow, white with an opacity ramp; good for
 * simulation scalars (temperature, density) where high means interesting. */
static const tf_point tf_hot[] = {
    {0.000, {0.0, 0.0, 0.0, 0.00}},
    {0.375, {1.0, 0.0, 0.0, 0.15}},
    {0.750, {1.0, 1.0, 0.0, 0.35}},
    {1.000, {1.0, 1.0, 1.0, 0.50}},
};

/* ParaView's default diverging "Cool to Warm" (Moreland): blue, grey, red,
 * for signed data. The two tails are the opaque part and the neutral middle
 * is clear; the outer 5 % at each end are clear too, because unsigned data
 * keeps its background and noise at the bottom of the range (MRI, CT air)
 * and would otherwise fill the box with blue fog. Signed data shows shells
 * around its extremes, whose cores (beyond 95 % of the way out) stay clear. */
static const tf_point tf_cool_warm[] = {
    {0.00, {0.2298, 0.2987, 0.7537, 0.00}}, {0.05, {0.2298, 0.2987, 0.7537, 0.00}},
    {0.12, {0.3300, 0.4200, 0.8500, 0.35}}, {0.30, {0.6200, 0.7400, 0.9900, 0.08}},
    {0.50, {0.8654, 0.8654, 0.8654, 0.00}}, {0.70, {0.9500, 0.6500, 0.5400, 0.08}},
    {0.88, {0.8000, 0.2000, 0.2200, 0.35}}, {0.95, {0.7057, 0.0156, 0.1502, 0.00}},
    {1.00, {0.7057, 0.0156, 0.1502, 0.00}},
};

/* The one list of presets: the table and the names of tf_preset_names both
 * come from it, so --help and the error messages cannot miss one. */
#define TF_PRESET_LIST(X)                                                                          \
    X("auto", tf_grey) /* built by tf_auto; the entry names it */                                  \
    X("grey", tf_grey)                                                                             \
    X("ct-bone", tf_ct_bone)                                                                       \
    X("mri-brain", tf_mri_brain)                                                                   \
    X("hot", tf_hot)                                                                               \
    X("cool-warm", tf_cool_warm)
#define TF_PRESET_DEF(n, a) {n, (int)(sizeof(a) / sizeof(a[0])), a},
#define TF_PRESET_NAME(n, a) n,
static const tf_preset_def tf_presets[] = {TF_PRESET_LIST(TF_PRESET_DEF)};
#define TF_NPRESETS ((int)(sizeof tf_presets / sizeof tf_presets[0]))
static const char *const tf_names[] = {TF_PRESET_LIST(TF_PRESET_NAME) NULL};

const char *const *tf_preset_names(void) {
    return tf_names;
}

const char *tf_preset_list(char *buf, size_t size) {
    size_t used = 0;
    if (size)
        buf[0] = '\0';
    for (int i = 0; tf_names[i] && used < size; i++)
        used += (size_t)snprintf(buf + used, size - used, "%s%s", i ? ", " : "", tf_names[i]);
    return buf;
}

static const tf_preset_def *tf_find_preset(const char *name) {
    for (int i = 0; name && i < TF_NPRESETS; i++) {
        if (strcmp(tf_presets[i].name, name) == 0) {
            return &tf_presets[i];
        }
    }
    return NULL;
}

/* The auto preset's brightness and opacity (in units of the spec's
 * opacity) at its marks, rising (falling specs take them in reverse). */
static const double tf_auto_grey[TF_AUTO_MARKS] = {0.40, 0.60, 0.75, 0.88, 1.00};
static const double tf_auto_alpha[TF_AUTO_MARKS] = {0.00, 0.50, 1.00, 1.50, 2.00};

double tf_auto_opacity(double depth) {
    double a = depth > 0 && isfinite(depth) ? -expm1(log(0.5) * 8 / depth) : TF_AUTO_OPACITY_MAX;
    return a < TF_AUTO_OPACITY_MAX ? a : TF_AUTO_OPACITY_MAX;
}

int tf_auto(const tf_auto_spec *spec, tf_function *tf, ivr_err *err) {
    tf->count = 0;
    for (int k = 0; k < TF_AUTO_MARKS; k++)
        if (!isfinite(spec->at[k]) || (k > 0 && spec->at[k] < spec->at[k - 1]))
            return ivr_fail(err, "auto: mark %d (%g) is not finite and ascending", k, spec->at[k]);
    if (!(spec->opacity > 0 && spec->opacity < 1))
        return ivr_fail(err, "auto: opacity %g is outside (0, 1)", spec->opacity);
    for (int k = 0; k < TF_AUTO_MARKS; k++) {
        int j = spec->falling ? TF_AUTO_MARKS - 1 - k : k;
        double g = tf_auto_grey[j], a = tf_auto_alpha[j] * spec->opacity;
        tf->points[k] = (tf_point){spec->at[k], {g, g, g, a < 1 ? a : 1}};
    }
    tf->count = TF_AUTO_MARKS;
    return 0;
}

/* Without a histogram: marks dividing lo..hi evenly. */
static int tf_auto_even(double lo, double hi, tf_function *tf, ivr_err *err) {
    if (tf_check_range(lo, hi, "auto", err) != 0)
        return -1;
    tf_auto_spec even = {.opacity = 0.1};
    for (int k = 0; k < TF_AUTO_MARKS; k++)
        even.at[k] = k == TF_AUTO_MARKS - 1 ? hi : lo + (hi - lo) * k / (TF_AUTO_MARKS - 1);
    return tf_auto(&even, tf, err);
}

int tf_preset(const char *name, double lo, double hi, tf_function *tf, ivr_err *err) {
    return tf_preset_with(name, lo, hi, NULL, tf, err);
}

int tf_preset_with(const char *name, double lo, double hi, const tf_auto_spec *autos,
                   tf_function *tf, ivr_err *err) {
    const tf_preset_def *d = tf_find_preset(name);
    if (d && !strcmp(d->name, "auto")) {
        tf->count = 0;
        return autos ? tf_auto(autos, tf, err) : tf_auto_even(lo, hi, tf, err);
    }
    tf->count = 0;
    if (!d) {
        char list[256];
        return ivr_fail(err, "unknown transfer function preset '%s' (presets: %s)", tf_name(name),
                        tf_preset_list(list, sizeof list));
    }
    if (tf_check_range(lo, hi, d->name, err) != 0) {
        return -1;
    }
    for (int i = 0; i < d->count; i++) {
        tf->points[i] = d->points[i];
        tf->points[i].value = tf_rescale(d->points[i].value, 0.0, 1.0, lo, hi);
    }
    tf->count = d->count;
    return 0;
}

/* ---- ParaView JSON ---- */

/* Reads key as a flat array of finite numbers whose length is a multiple of
 * 4 (groups of x,r,g,b or x,alpha,midpoint,sharpness). *out is malloc'd. */
static int tf_json_quads(const cJSON *obj, const char *key, const char *name, double **out,
                         int *ngroups, ivr_err *err) {
    const cJSON *arr = cJSON_GetObjectItemCaseSensitive(obj, key);
    *out = NULL;
    if (!cJSON_IsArray(arr)) {
        return ivr_fail(err, "%s: \"%s\" is not an array", name, key);
    }
    int n = cJSON_GetArraySize(arr);
    if (n == 0 || n % 4 != 0) {
        return ivr_fail(err, "%s: \"%s\" has %d numbers, expected a non-zero multiple of 4", name,
                        key, n);
    }
    if (n / 4 > TF_MAX_POINTS) {
        return ivr_fail(err, "%s: \"%s\" has more than %d points", name, key, TF_MAX_POINTS);
    }
    double *v = malloc((size_t)n * sizeof *v);
    if (!v) {
        return ivr_fail(err, "%s: out of memory", name);
    }
    int i = 0;
    const cJSON *item;
    cJSON_ArrayForEach(item, arr) {
        if (!cJSON_IsNumber(item) || !isfinite(item->valuedouble)) {
            free(v);
            return ivr_fail(err, "%s: \"%s\"[%d] is not a finite number", name, key, i);
        }
        v[i++] = item->valuedouble;
    }
    *out = v;
    *ngroups = n / 4;
    return 0;
}

/* Checks a quad array: x non-decreasing, the `nunit` values after x in
 * [0,1]. */
static int tf_json_check(const double *v, int ngroups, int nunit, const char *key, const char *name,
                         ivr_err *err) {
    for (int g = 0; g < ngroups; g++) {
        const double *q = v + 4 * g;
        if (g > 0 && q[0] < q[-4]) {
            return ivr_fail(err, "%s: \"%s\" x = %g at point %d is below the previous x = %g", name,
                            key, q[0], g, q[-4]);
        }
        for (int c = 1; c <= nunit; c++) {
            if (!tf_in_unit(q[c])) {
                return ivr_fail(err, "%s: \"%s\"[%d] = %g (point %d) is outside [0, 1]", name, key,
                                4 * g + c, q[c], g);
            }
        }
    }
    return 0;
}

/* Converts quads to points with x rescaled onto [lo, hi]; `rgb` picks colour
 * (components 1..3 into r,g,b) or opacity (component 1 into a). */
static void tf_json_points(const double *v, int ngroups, int rgb, double lo, double hi,
                           tf_point *p) {
    double x0 = v[0], x1 = v[4 * (ngroups - 1)];
    for (int g = 0; g < ngroups; g++) {
        const double *q = v + 4 * g;
        p[g].value = tf_rescale(q[0], x0, x1, lo, hi);
        p[g].rgba[0] = rgb ? q[1] : 0.0;
        p[g].rgba[1] = rgb ? q[2] : 0.0;
        p[g].rgba[2] = rgb ? q[3] : 0.0;
        p[g].rgba[3] = rgb ? 0.0 : q[1];
    }
}

/* Emits the merged point(s) at x: one point, or two when either function
 * has a step there (left limit, then right limit). */
static int tf_merge_at(const tf_point *c, int nc, const tf_point *o, int no, double x,
                       tf_function *tf, const char *name, ivr_err *err) {
    double cl[4], cr[4], al[4], ar[4]; /* colour and alpha, left and right limits */
    tf_eval_side(c, nc, x, 0, cl);
    tf_eval_side(c, nc, x, 1, cr);
    tf_eval_side(o, no, x, 0, al);
    tf_eval_side(o, no, x, 1, ar);
    int step = memcmp(cl, cr, sizeof cl) != 0 || al[3] != ar[3];
    if (tf->count + 1 + step > TF_MAX_POINTS) {
        return ivr_fail(err, "%s: more than %d control points after merging colour and opacity",
                        name, TF_MAX_POINTS);
    }
    if (step) {
        tf->points[tf->count++] = (tf_point){x, {cl[0], cl[1], cl[2], al[3]}};
    }
    tf->points[tf->count++] = (tf_point){x, {cr[0], cr[1], cr[2], ar[3]}};
    return 0;
}

/* Merges the colour and opacity functions at the union of their positions
 * (both are sorted, so a two-way merge visits each distinct x once). */
static int tf_merge(const tf_point *c, int nc, const tf_point *o, int no, tf_function *tf,
                    const char *name, ivr_err *err) {
    int i = 0, j = 0;
    tf->count = 0;
    while (i < nc || j < no) {
        double x = j >= no || (i < nc && c[i].value <= o[j].value) ? c[i].value : o[j].value;
        if (tf_merge_at(c, nc, o, no, x, tf, name, err) != 0) {
            return -1;
        }
        while (i < nc && c[i].value == x) {
            i++;
        }
        while (j < no && o[j].value == x) {
            j++;
        }
    }
    return 0;
}

/* The preset object: the object itself, or the first element of an array
 * of presets (ParaView exports presets as an array). */
static const cJSON *tf_json_preset(const cJSON *root, const char *name, ivr_err *err) {
    if (cJSON_IsArray(root)) {
        if (cJSON_GetArraySize(root) == 0) {
            ivr_fail(err, "%s: empty array, expected ParaView preset objects", name);
            return NULL;
        }
        root = cJSON_GetArrayItem(root, 0);
    }
    if (!cJSON_IsObject(root)) {
        ivr_fail(err, "%s: expected a ParaView preset object (or an array of them)", name);
        return NULL;
    }
    if (!cJSON_GetObjectItemCaseSensitive(root, "RGBPoints")) {
        ivr_fail(err, "%s: the preset has no \"RGBPoints\"", name);
        return NULL;
    }
    return root;
}

/* Builds colour and opacity point lists from the preset object. Without
 * "Points" opacity ramps 0 -> 1 over the (rescaled) colour range. ParaView's
 * midpoint and sharpness are ignored: every opacity segment is linear. */
static int tf_json_curves(const cJSON *obj, const char *name, double lo, double hi, tf_point *c,
                          int *nc, tf_point *o, int *no, ivr_err *err) {
    double *v = NULL;
    int n = 0;
    if (tf_json_quads(obj, "RGBPoints", name, &v, &n, err) != 0 ||
        tf_json_check(v, n, 3, "RGBPoints", name, err) != 0) {
        free(v);
        return -1;
    }
    tf_json_points(v, n, 1, lo, hi, c);
    *nc = n;
    free(v);
    v = NULL;
    if (!cJSON_GetObjectItemCaseSensitive(obj, "Points")) {
        o[0] = (tf_point){lo, {0.0, 0.0, 0.0, 0.0}};
        o[1] = (tf_point){hi, {0.0, 0.0, 0.0, 1.0}};
        *no = 2;
        return 0;
    }
    if (tf_json_quads(obj, "Points", name, &v, &n, err) != 0 ||
        tf_json_check(v, n, 1, "Points", name, err) != 0) {
        free(v);
        return -1;
    }
    tf_json_points(v, n, 0, lo, hi, o);
    *no = n;
    free(v);
    return 0;
}

/* Line of the byte at `at` in text, for JSON syntax errors. */
static int tf_line_of(const char *text, const char *at) {
    int line = 1;
    for (const char *s = text; s < at && *s; s++) {
        line += *s == '\n';
    }
    return line;
}

/* Parses the JSON text and builds tf from the preset it holds. */
static int tf_json_build(const char *text, const char *name, double lo, double hi, tf_point *c,
                         tf_point *o, tf_function *tf, ivr_err *err) {
    const char *end = NULL;
    cJSON *root = cJSON_ParseWithOpts(text, &end, 1);
    if (!root) {
        return ivr_fail(err, "%s:%d: not valid JSON", name, tf_line_of(text, end ? end : text));
    }
    int nc = 0, no = 0, rc = -1;
    const cJSON *obj = tf_json_preset(root, name, err);
    if (obj && tf_json_curves(obj, name, lo, hi, c, &nc, o, &no, err) == 0) {
        rc = tf_merge(c, nc, o, no, tf, name, err);
    }
    cJSON_Delete(root);
    return rc;
}

int tf_parse_paraview_json(const char *text, const char *name, double lo, double hi,
                           tf_function *tf, ivr_err *err) {
    name = tf_name(name);
    tf->count = 0;
    if (tf_check_range(lo, hi, name, err) != 0) {
        return -1;
    }
    /* Scratch for the two curves: too big for the stack. */
    tf_point *c = malloc(TF_MAX_POINTS * sizeof *c);
    tf_point *o = malloc(TF_MAX_POINTS * sizeof *o);
    int rc = c && o ? tf_json_build(text, name, lo, hi, c, o, tf, err)
                    : ivr_fail(err, "%s: out of memory", name);
    free(c);
    free(o);
    if (rc != 0) {
        tf->count = 0;
    }
    return rc;
}

/* ---- loading ---- */

/* Reads a whole file into a NUL-terminated buffer (*out, malloc'd). */
static int tf_read_file(const char *path, char **out, ivr_err *err) {
    int error_number;
    textfile_status st = textfile_read(path, TF_MAX_FILE_BYTES, out, NULL, &error_number);
    switch (st) {
    case TEXTFILE_OK:
        return 0;
    case TEXTFILE_OPEN:
        if (error_number == ENOENT && !strchr(path, '/')) {
            /* A bare name may have been meant as a preset (tf_load tried
             * those first); a path with a folder can only be a file. */
            char list[256];
            return ivr_fail(err, "no file or preset named '%s'; presets: %s", path,
                            tf_preset_list(list, sizeof list));
        }
        return ivr_fail(err, "cannot open transfer function '%s': %s", path,
                        strerror(error_number));
    case TEXTFILE_NOT_REGULAR:
        return ivr_fail(err, "cannot read transfer function '%s': not a regular file", path);
    case TEXTFILE_READ:
        return ivr_fail(err, "cannot read transfer function '%s': %s", path,
                        error_number ? strerror(error_number) : "short read");
    case TEXTFILE_NO_MEMORY:
        return ivr_fail(err, "reading '%s': out of memory", path);
    default:
        return ivr_fail(err, "'%s' is not a transfer function (%s)", path,
                        st == TEXTFILE_TOO_LARGE ? "larger than 16 MiB" : "binary data");
    }
}

/* JSON by extension, or by a leading '[' or '{'. */
static int tf_looks_json(const char *path, const char *text) {
    size_t len = strlen(path);
    if (len >= 5 && strcasecmp(path + len - 5, ".json") == 0) {
        return 1;
    }
    while (*text == ' ' || *text == '\t' || *text == '\r' || *text == '\n') {
        text++;
    }
    return *text == '[' || *text == '{';
}

int tf_load(const char *spec, double lo, double hi, tf_function *tf, ivr_err *err) {
    return tf_load_with(spec, lo, hi, NULL, tf, err);
}

int tf_load_with(const char *spec, double lo, double hi, const tf_auto_spec *autos, tf_function *tf,
                 ivr_err *err) {
    tf->count = 0;
    if (!spec || !*spec) {
        return ivr_fail(err, "no transfer function given");
    }
    if (tf_find_preset(spec)) {
        return tf_preset_with(spec, lo, hi, autos, tf, err);
    }
    char *text = NULL;
    if (tf_read_file(spec, &text, err) != 0) {
        return -1;
    }
    int rc = tf_looks_json(spec, text) ? tf_parse_paraview_json(text, spec, lo, hi, tf, err)
                                       : tf_parse_text(text, spec, tf, err);
    free(text);
    return rc;
}

/* ---- table ---- */

void tf_table_span(const tf_function *tf, int eight_bit, double *lo, double *hi, int *entries) {
    *lo = tf->points[0].value, *hi = tf->points[tf->count - 1].value;
    *entries = 4096;
    if (eight_bit)
        *lo = 0, *hi = 255, *entries = 256;
    if (!(*hi > *lo))
        *hi = *lo + 1;
}

int tf_table_build(const tf_function *tf, double lo, double hi, int entries, double step,
                   double unit, tf_table *table, ivr_err *err) {
    table->entries = 0;
    table->rgba = NULL;
    if (tf->count < 1) {
        return ivr_fail(err, "transfer function table: no control points");
    }
    if (entries < 2 || entries > TF_MAX_TABLE_ENTRIES) {
        return ivr_fail(err, "transfer function table: %d entries (need 2 to %d)", entries,
                        TF_MAX_TABLE_ENTRIES);
    }
    if (tf_check_range(lo, hi, "transfer function table", err) != 0) {
        return -1;
    }
    if (!(step > 0.0) || !(unit > 0.0) || !isfinite(step) || !isfinite(unit)) {
        return ivr_fail(err, "transfer function table: step %g and opacity unit %g must be > 0",
                        step, unit);
    }
    float *rgba = malloc((size_t)entries * 4 * sizeof *rgba);
    if (!rgba) {
        return ivr_fail(err, "transfer function table: out of memory (%d entries)", entries);
    }
    for (int e = 0; e < entries; e++) {
        double v = e == entries - 1 ? hi : lo + e * (hi - lo) / (entries - 1);
        double c[4];
        tf_evaluate(tf, v, c);
        c[3] = tf_correct_opacity(c[3], step, unit);
        for (int k = 0; k < 4; k++) {
            rgba[4 * e + k] = (float)c[k];
        }
    }
    table->entries = entries;
    table->lo = (float)lo;
    table->hi = (float)hi;
    table->rgba = rgba;
    return 0;
}

int tf_table_entries(ivr_voxel_type type) {
    return type == IVR_U8 ? 256 : 4096;
}

size_t tf_table_bytes(int entries) {
    return (size_t)entries * 4 * sizeof(float) + sizeof(tf_function);
}

void tf_table_free(tf_table *table) {
    if (table) {
        free(table->rgba);
        table->rgba = NULL;
        table->entries = 0;
    }
}
