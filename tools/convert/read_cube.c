/* Gaussian cube files (.cube), the grids of quantum chemistry codes:
 *
 *   comment line
 *   comment line
 *   NATOMS X0 Y0 Z0 [NVAL]    the origin (the centre of voxel 0,0,0)
 *   N1 X1 Y1 Z1               count and step vector of grid index 1
 *   N2 X2 Y2 Z2               ... index 2
 *   N3 X3 Y3 Z3               ... index 3
 *   Z CHARGE X Y Z            one line per atom (skipped)
 *   [M ID1 ... IDM]           when NATOMS < 0: the orbitals' numbers
 *   v v v ...                 ASCII, index 1 slowest, index 3 fastest
 *
 * Lengths are in Bohr when the counts are positive, in Angstrom when they
 * are negative (Gaussian's convention); they are kept in the file's unit and
 * a note says which. Index k becomes volume axis k (the values are put in
 * x-fastest order); its step vector is the axis's world step, so rotated or
 * sheared grids go through cv_orient like any affine (cv_orient.h). */
#include "cv_read.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cv_io.h"
#include "cv_note.h"
#include "cv_orient.h"
#include "cv_reorder.h"

#define CUBE_LINE 4096
#define CUBE_MAX_ATOMS 1000000

typedef struct {
    long natoms;
    double origin[3];
    long nval; /* values per grid point (NVAL, or M orbitals) */
    int counts[3];
    double step[3][3];
    int angstrom;
} cube_header;

/* One line into buf; a longer line than buf holds is an error, except for
 * the two comment lines, whose rest is skipped. */
static int cube_line(FILE *f, char *buf, int is_comment, const char *what, ivr_err *err) {
    if (!fgets(buf, CUBE_LINE, f))
        return ivr_fail(err, "cube file ends before its %s line", what);
    size_t len = strcspn(buf, "\r\n");
    int whole = buf[len] != '\0' || feof(f);
    buf[len] = '\0'; /* messages quote the line without its end */
    if (whole)
        return 0;
    if (!is_comment)
        return ivr_fail(err, "cube %s line longer than %d characters", what, CUBE_LINE - 1);
    int c;
    while ((c = fgetc(f)) != EOF && c != '\n')
        ;
    return 0;
}

/* Up to max numbers from line; returns how many were read (stops at the
 * first word that is not a finite number). */
static int cube_numbers(const char *line, double *out, int max, int *trailing) {
    int n = 0;
    const char *p = line;
    while (n < max) {
        char *end;
        double v = strtod(p, &end);
        if (end == p || !isfinite(v))
            break;
        out[n++] = v;
        p = end;
    }
    while (*p == ' ' || *p == '\t' || *p == '\r' || *p == '\n')
        p++;
    *trailing = *p != '\0';
    return n;
}

static int cube_integer(double v, double lo, double hi) {
    return v == floor(v) && v >= lo && v <= hi;
}

/* NATOMS X0 Y0 Z0 [NVAL]. */
static int cube_origin_line(const char *line, cube_header *h, ivr_err *err) {
    double v[5];
    int trailing, n = cube_numbers(line, v, 5, &trailing);
    if (n < 4 || trailing || !cube_integer(v[0], -CUBE_MAX_ATOMS, CUBE_MAX_ATOMS) ||
        (n == 5 && !cube_integer(v[4], 1, 1e6)))
        return ivr_fail(err,
                        "bad cube header: line 3 must be NATOMS X0 Y0 Z0 [NVAL] (integers and "
                        "numbers), got \"%.60s\"",
                        line);
    h->natoms = (long)v[0];
    memcpy(h->origin, v + 1, sizeof h->origin);
    h->nval = n == 5 ? (long)v[4] : 1;
    return 0;
}

/* N X Y Z of index k; the sign of N gives the unit, which must agree. */
static int cube_axis_line(const char *line, int k, cube_header *h, ivr_err *err) {
    double v[4];
    int trailing, n = cube_numbers(line, v, 4, &trailing);
    if (n != 4 || trailing || !cube_integer(v[0], -1e9, 1e9) || v[0] == 0)
        return ivr_fail(err,
                        "bad cube header: line %d must be N X Y Z (a non-zero voxel count and "
                        "the step vector), got \"%.60s\"",
                        4 + k, line);
    int angstrom = v[0] < 0;
    if (k > 0 && angstrom != h->angstrom)
        return ivr_fail(err, "bad cube header: the voxel counts' signs differ (a negative count "
                             "means Angstrom, a positive one Bohr; all three must agree)");
    h->angstrom = angstrom;
    h->counts[k] = (int)fabs(v[0]);
    memcpy(h->step[k], v + 1, sizeof h->step[k]);
    return 0;
}

/* The atom lines, then (NATOMS < 0) the orbital count and numbers, which
 * may run over several lines. */
static int cube_skip_atoms(FILE *f, cube_header *h, char *line, ivr_err *err) {
    long atoms = labs(h->natoms);
    for (long a = 0; a < atoms; a++) {
        char what[64];
        snprintf(what, sizeof what, "atom %ld", a + 1);
        if (cube_line(f, line, 0, what, err) != 0)
            return -1;
        double v[5];
        int trailing;
        if (cube_numbers(line, v, 5, &trailing) != 5 || trailing)
            return ivr_fail(err,
                            "bad cube atom line %ld of %ld: need Z CHARGE X Y Z, got \"%.60s\" "
                            "(is NATOMS right?)",
                            a + 1, atoms, line);
    }
    if (h->natoms >= 0)
        return 0;
    long m;
    if (fscanf(f, "%ld", &m) != 1 || m < 1 || m > 1000000)
        return ivr_fail(err, "bad cube file: NATOMS < 0 needs the orbital count and numbers "
                             "after the atoms");
    for (long i = 0; i < m; i++) {
        long id;
        if (fscanf(f, "%ld", &id) != 1)
            return ivr_fail(err, "bad cube file: %ld orbital numbers announced, %ld found", m, i);
    }
    h->nval = m;
    return 0;
}

static int cube_parse(FILE *f, cube_header *h, ivr_err *err) {
    char line[CUBE_LINE];
    if (cube_line(f, line, 1, "first comment", err) != 0 ||
        cube_line(f, line, 1, "second comment", err) != 0 ||
        cube_line(f, line, 0, "NATOMS and origin", err) != 0 || cube_origin_line(line, h, err))
        return -1;
    static const char *axis_what[3] = {"first axis", "second axis", "third axis"};
    for (int k = 0; k < 3; k++)
        if (cube_line(f, line, 0, axis_what[k], err) != 0 || cube_axis_line(line, k, h, err) != 0)
            return -1;
    if (cube_skip_atoms(f, h, line, err) != 0)
        return -1;
    if (h->nval != 1)
        return ivr_fail(err,
                        "the cube file holds %ld values per grid point (several orbitals or "
                        "fields): ivr-convert reads files with one; write one orbital per file",
                        h->nval);
    return 0;
}

/* The values (index 3 fastest) in x-fastest order; a number after the last
 * one means the header's counts are wrong. */
static int cube_read_values(FILE *f, const cube_header *h, cv_volume *vol, ivr_err *err) {
    size_t n = cv_voxel_count(h->counts, sizeof(float));
    if (n == 0)
        return ivr_fail(err, "cube grid %dx%dx%d is too large", h->counts[0], h->counts[1],
                        h->counts[2]);
    if (cv_check_data_left(f, CV_DATA_ASCII, n, 0, -1, err) != 0)
        return -1;
    float *values = malloc(n * sizeof *values);
    if (!values)
        return ivr_fail(err, "out of memory for %zu values", n);
    const int file_dims[3] = {h->counts[2], h->counts[1], h->counts[0]};
    static const int axis_of[3] = {2, 1, 0};
    int rc = cv_read_ascii_values(f, values, n, err);
    double extra;
    if (rc == 0 && fscanf(f, "%lf", &extra) == 1)
        rc = ivr_fail(err, "cube data holds more than the %dx%dx%d = %zu values of the grid",
                      h->counts[0], h->counts[1], h->counts[2], n);
    if (rc == 0)
        rc = cv_reorder_into(values, file_dims, axis_of, vol, err);
    free(values);
    return rc;
}

int cv_read_cube(const char *path, cv_volume *vol, ivr_err *err) {
    FILE *f = fopen(path, "rb");
    if (!f)
        return ivr_fail(err, "cannot open: %s", strerror(errno));
    cube_header h;
    memset(&h, 0, sizeof h);
    int rc = cube_parse(f, &h, err);
    if (rc == 0)
        rc = cube_read_values(f, &h, vol, err);
    fclose(f);
    if (rc == 0 && cv_set_affine(vol, h.step, h.origin, err) != 0)
        rc = ivr_fail_prefix(err, "cube axis vectors");
    if (rc != 0)
        return -1;
    vol->type = CV_FLOAT;
    cv_note("cube lengths (spacing, origin) are in %s, the file's unit%s",
            h.angstrom ? "Angstrom" : "Bohr", h.angstrom ? "" : " (1 Bohr = 0.529177 Angstrom)");
    return 0;
}
