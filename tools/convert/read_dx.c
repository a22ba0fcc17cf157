/* OpenDX regular grids (.dx), as APBS writes its potentials:
 *
 *   # comment
 *   object 1 class gridpositions counts NX NY NZ
 *   origin X0 Y0 Z0
 *   delta DX 0 0
 *   delta 0 DY 0
 *   delta 0 0 DZ
 *   object 2 class gridconnections counts NX NY NZ
 *   object 3 class array type double rank 0 items N data follows
 *   v v v ...   (ASCII, the last grid index fastest)
 *
 * Each delta line is the step of one grid index; it must run along one
 * world axis (positively), so the grid is put in x,y,z order here. */
#include "cv_read.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "cv_io.h"
#include "cv_reorder.h"

#define DX_LINE 4096
#define DX_MAX_WORDS 32

typedef struct {
    int counts[3]; /* grid indices, slowest first (as the file lists them) */
    int has_counts;
    double origin[3];   /* 0,0,0 when the file has no origin line */
    double delta[3][3]; /* delta[k]: world step of grid index k */
    int deltas;
    cv_type type;
    long long items;
} dx_header;

typedef struct {
    char *word[DX_MAX_WORDS];
    int n;
} dx_words;

/* Splits line in place at blanks. */
static void dx_split(char *line, dx_words *w) {
    char *save = NULL;
    w->n = 0;
    for (char *tok = strtok_r(line, " \t\r\n", &save); tok && w->n < DX_MAX_WORDS;
         tok = strtok_r(NULL, " \t\r\n", &save))
        w->word[w->n++] = tok;
}

/* The word after `key`, or NULL. */
static const char *dx_after(const dx_words *w, const char *key) {
    for (int i = 0; i + 1 < w->n; i++)
        if (strcasecmp(w->word[i], key) == 0)
            return w->word[i + 1];
    return NULL;
}

static int dx_numbers(const dx_words *w, int first, int n, double *out) {
    if (w->n != first + n)
        return -1;
    for (int i = 0; i < n; i++) {
        char *end;
        out[i] = strtod(w->word[first + i], &end);
        if (end == w->word[first + i] || *end || !isfinite(out[i]))
            return -1;
    }
    return 0;
}

static int dx_counts(const dx_words *w, int counts[3], ivr_err *err) {
    int at = -1;
    for (int i = 0; i < w->n; i++)
        if (strcasecmp(w->word[i], "counts") == 0)
            at = i + 1;
    double v[3];
    if (at < 0 || w->n - at != 3)
        return ivr_fail(err, "DX grid counts must be three sizes (a 3-D grid), got %d",
                        at < 0 ? 0 : w->n - at);
    if (dx_numbers(w, at, 3, v) != 0)
        return ivr_fail(err, "bad DX grid counts");
    for (int k = 0; k < 3; k++) {
        if (!(v[k] >= 1 && v[k] <= 1e9) || v[k] != floor(v[k]))
            return ivr_fail(err, "bad DX grid count %g", v[k]);
        counts[k] = (int)v[k];
    }
    return 0;
}

static int dx_type(const char *name, cv_type *type, ivr_err *err) {
    static const struct {
        const char *name;
        cv_type type;
    } map[] = {
        {"double", CV_DOUBLE}, {"float", CV_FLOAT},   {"int", CV_INT32}, {"uint", CV_UINT32},
        {"short", CV_INT16},   {"ushort", CV_UINT16}, {"byte", CV_INT8}, {"ubyte", CV_UINT8},
    };
    for (size_t i = 0; name && i < sizeof map / sizeof map[0]; i++) {
        if (strcasecmp(name, map[i].name) == 0) {
            *type = map[i].type;
            return 0;
        }
    }
    return ivr_fail(err, "unsupported DX array type %s", name ? name : "(none)");
}

/* "object N class array type T rank 0 items N data follows". */
static int dx_array(const dx_words *w, dx_header *h, ivr_err *err) {
    if (dx_type(dx_after(w, "type"), &h->type, err) != 0)
        return -1;
    const char *rank = dx_after(w, "rank");
    if (rank && strcmp(rank, "0") != 0)
        return ivr_fail(err, "DX array of rank %s (vectors): need rank 0 scalars", rank);
    const char *items = dx_after(w, "items");
    char *end = NULL;
    h->items = items ? strtoll(items, &end, 10) : -1;
    if (!items || end == items || *end || h->items < 1)
        return ivr_fail(err, "DX array needs an item count (items N)");
    for (int i = 0; i < w->n; i++)
        if (strcasecmp(w->word[i], "binary") == 0)
            return ivr_fail(err, "binary DX data is not supported: need ASCII (data follows)");
    const char *data = dx_after(w, "data");
    if (!data || strcasecmp(data, "follows") != 0)
        return ivr_fail(err,
                        "DX array must be followed by its values (\"data follows\"), got "
                        "data %s",
                        data ? data : "(none)");
    return 0;
}

/* One "object" line; returns 1 once the data array is reached. */
static int dx_object(const dx_words *w, dx_header *h, ivr_err *err) {
    const char *cls = dx_after(w, "class");
    if (!cls)
        return ivr_fail(err, "DX object without a class");
    if (strcasecmp(cls, "gridpositions") == 0) {
        h->has_counts = 1;
        return dx_counts(w, h->counts, err);
    }
    if (strcasecmp(cls, "gridconnections") == 0) {
        int c[3];
        if (dx_counts(w, c, err) != 0)
            return -1;
        if (h->has_counts && memcmp(c, h->counts, sizeof c) != 0)
            return ivr_fail(err,
                            "DX gridconnections counts %d %d %d differ from the "
                            "gridpositions counts %d %d %d",
                            c[0], c[1], c[2], h->counts[0], h->counts[1], h->counts[2]);
        return 0;
    }
    if (strcasecmp(cls, "array") == 0)
        return dx_array(w, h, err) == 0 ? 1 : -1;
    return 0; /* fields and other objects after the data do not matter */
}

/* Header lines up to the one that ends in "data follows". */
static int dx_parse(FILE *f, dx_header *h, ivr_err *err) {
    char line[DX_LINE];
    while (fgets(line, sizeof line, f)) {
        if (!strchr(line, '\n') && !feof(f))
            return ivr_fail(err, "DX header line longer than %d characters", DX_LINE - 1);
        dx_words w;
        dx_split(line, &w);
        if (w.n == 0 || w.word[0][0] == '#')
            continue;
        int rc = 0;
        if (strcasecmp(w.word[0], "object") == 0) {
            rc = dx_object(&w, h, err);
            if (rc == 1)
                return 0;
        } else if (strcasecmp(w.word[0], "origin") == 0) {
            if (dx_numbers(&w, 1, 3, h->origin) != 0)
                rc = ivr_fail(err, "DX origin needs three numbers");
        } else if (strcasecmp(w.word[0], "delta") == 0) {
            if (h->deltas == 3)
                rc = ivr_fail(err, "more than three DX delta lines");
            else if (dx_numbers(&w, 1, 3, h->delta[h->deltas++]) != 0)
                rc = ivr_fail(err, "DX delta needs three numbers");
        } else {
            rc = ivr_fail(err, "unexpected DX line starting with \"%.40s\"", w.word[0]);
        }
        if (rc != 0)
            return -1;
    }
    return ivr_fail(err, "DX file has no data array (object ... class array ... data follows)");
}

/* World axis of each grid index, from its delta: along one axis, positive,
 * each axis once. */
static int dx_axes(const dx_header *h, int world_of[3], double spacing[3], ivr_err *err) {
    int used[3] = {0, 0, 0};
    for (int k = 0; k < 3; k++) {
        const double *d = h->delta[k];
        int w = 0;
        for (int i = 1; i < 3; i++)
            if (fabs(d[i]) > fabs(d[w]))
                w = i;
        for (int i = 0; i < 3; i++)
            if (i != w && fabs(d[i]) > 1e-6 * fabs(d[w]))
                return ivr_fail(err,
                                "DX delta %d (%g %g %g) runs obliquely: ivr renders axis-aligned "
                                "grids only; resample it in another tool first",
                                k + 1, d[0], d[1], d[2]);
        if (!(d[w] > 0))
            return ivr_fail(err, "DX delta %d (%g %g %g) must be a positive step", k + 1, d[0],
                            d[1], d[2]);
        if (used[w]++)
            return ivr_fail(err, "two DX delta lines run along world %c", "xyz"[w]);
        world_of[k] = w;
        spacing[w] = d[w];
    }
    return 0;
}

static int dx_check(const dx_header *h, ivr_err *err) {
    if (!h->has_counts)
        return ivr_fail(err, "DX file has no gridpositions counts before its data");
    if (h->deltas != 3)
        return ivr_fail(err, "DX file has %d delta lines before its data, needs 3", h->deltas);
    size_t n = cv_voxel_count(h->counts, sizeof(float));
    if (n == 0)
        return ivr_fail(err, "DX grid %dx%dx%d is too large", h->counts[0], h->counts[1],
                        h->counts[2]);
    if ((unsigned long long)h->items != n)
        return ivr_fail(err, "DX array has %lld items, the %dx%dx%d grid needs %zu", h->items,
                        h->counts[0], h->counts[1], h->counts[2], n);
    return 0;
}

/* n ASCII numbers; a word where a number should be is named, since after
 * too few values comes the file's "attribute" trailer. */
static int dx_values(FILE *f, float *dst, size_t n, ivr_err *err) {
    for (size_t i = 0; i < n; i++) {
        double v;
        int got = fscanf(f, "%lf", &v);
        if (got == 1) {
            dst[i] = (float)v;
            continue;
        }
        char word[41] = "";
        if (got == EOF || fscanf(f, "%40s", word) != 1)
            return ivr_fail(err, "DX data ends after %zu of %zu values (truncated file?)", i, n);
        return ivr_fail(err, "DX data holds %zu of %zu values, then \"%s\"", i, n, word);
    }
    return 0;
}

/* Values with the last grid index fastest, put in x,y,z order. */
static int dx_read_values(FILE *f, const dx_header *h, const int world_of[3], cv_volume *vol,
                          ivr_err *err) {
    size_t n = (size_t)h->items;
    if (cv_check_data_left(f, CV_DATA_ASCII, n, 0, -1, err) != 0)
        return -1;
    float *values = malloc(n * sizeof *values);
    if (!values)
        return ivr_fail(err, "out of memory for %zu values", n);
    const int file_dims[3] = {h->counts[2], h->counts[1], h->counts[0]};
    const int axis_of[3] = {world_of[2], world_of[1], world_of[0]};
    int rc = dx_values(f, values, n, err);
    if (rc == 0)
        rc = cv_reorder_into(values, file_dims, axis_of, vol, err);
    free(values);
    return rc;
}

int cv_read_dx(const char *path, cv_volume *vol, ivr_err *err) {
    FILE *f = fopen(path, "rb");
    if (!f)
        return ivr_fail(err, "cannot open: %s", strerror(errno));
    dx_header h;
    memset(&h, 0, sizeof h);
    int world_of[3];
    double spacing[3];
    int rc = dx_parse(f, &h, err);
    if (rc == 0)
        rc = dx_check(&h, err);
    if (rc == 0)
        rc = dx_axes(&h, world_of, spacing, err);
    if (rc == 0)
        rc = dx_read_values(f, &h, world_of, vol, err);
    fclose(f);
    if (rc != 0)
        return -1;
    vol->type = h.type;
    memcpy(vol->spacing, spacing, sizeof vol->spacing);
    memcpy(vol->origin, h.origin, sizeof vol->origin);
    return 0;
}
