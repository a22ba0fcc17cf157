/* Raw dumps in place: a detached header that names the voxels where they
 * already are (docs/formats.md, "Raw dumps in place"), and the check that
 * no output is ever written over an input. */
#define _DEFAULT_SOURCE /* realpath */
#include "cv_write.h"

#include <errno.h>
#include <limits.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#define PLACE_PATH 4096

/* The canonical absolute form of path's folder joined with its file name
 * (the file itself need not be resolved: a link keeps its name). */
static int place_absolute(const char *path, char *out, size_t len) {
    char dir[PLACE_PATH], real[PATH_MAX];
    const char *slash = strrchr(path, '/'), *name = slash ? slash + 1 : path;
    snprintf(dir, sizeof dir, "%.*s", slash ? (int)(slash == path ? 1 : slash - path) : 1,
             slash ? path : ".");
    if (!realpath(dir, real))
        return -1;
    int n = snprintf(out, len, "%s%s%s", real, strcmp(real, "/") == 0 ? "" : "/", name);
    return n < 0 || (size_t)n >= len ? -1 : 0;
}

int cv_write_relative(const char *header_dir, const char *data_path, char *out, size_t len,
                      ivr_err *err) {
    char dir[PATH_MAX], data[PLACE_PATH];
    if (!realpath(header_dir, dir) || place_absolute(data_path, data, sizeof data) != 0)
        return ivr_fail(err, "cannot resolve %s: %s", data_path, strerror(errno));
    /* common: where the folders shared by both end (a '/' of both, or the
     * end of dir when dir holds the data); then one ".." per folder of dir
     * below it. */
    size_t common = 0, i = 0, used = 0;
    for (; dir[i] && dir[i] == data[i]; i++)
        if (dir[i] == '/')
            common = i;
    if (!dir[i] && data[i] == '/')
        common = i;
    if (strcmp(dir, "/") != 0)
        for (size_t k = common; dir[k]; k++)
            if (dir[k] == '/' && used + 4 < len) {
                memcpy(out + used, "../", 3);
                used += 3;
            }
    int n = snprintf(out + used, len - used, "%s", data + common + 1);
    if (n < 0 || (size_t)n >= len - used) {
        n = snprintf(out, len, "%s", data); /* absolute when too long */
        if (n < 0 || (size_t)n >= len)
            return ivr_fail(err, "path %s is too long", data);
    }
    return 0;
}

/* Whole text of a small file (a header), NUL-terminated; NULL on failure. */
static char *place_slurp(const char *path) {
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    char *text = malloc(1 << 16);
    size_t n = text ? fread(text, 1, (1 << 16) - 1, f) : 0;
    int ok = text && !ferror(f) && feof(f);
    fclose(f);
    if (!ok) {
        free(text);
        return NULL;
    }
    text[n] = '\0';
    return text;
}

/* Teem's header with its endian line set to the file's order and its data
 * file line replaced by byte skip and the existing file's name. */
static int place_rewrite(FILE *f, char *text, const cv_write_in_place *place) {
    for (char *line = strtok(text, "\n"); line; line = strtok(NULL, "\n")) {
        if (strncmp(line, "endian: ", 8) == 0) {
            fprintf(f, "endian: %s\n", place->big_endian ? "big" : "little");
        } else if (strncmp(line, "data file: ", 11) == 0) {
            if (place->skip > 0)
                fprintf(f, "byte skip: %lld\n", place->skip);
            fprintf(f, "data file: %s\n", place->data_path);
        } else {
            fprintf(f, "%s\n", line);
        }
    }
    return ferror(f) ? -1 : 0;
}

int cv_write_patch_in_place(const char *header, const cv_write_in_place *place, ivr_err *err) {
    if (strchr(place->data_path, '\n'))
        return ivr_fail(err, "data file name %s holds a newline", place->data_path);
    char *text = place_slurp(header);
    if (!text)
        return ivr_fail(err, "cannot read back %s: %s", header, strerror(errno));
    FILE *f = fopen(header, "wb");
    int rc = f ? place_rewrite(f, text, place) : -1;
    if (f && fclose(f) != 0)
        rc = -1;
    free(text);
    return rc == 0 ? 0 : ivr_fail(err, "cannot write %s: %s", header, strerror(errno));
}

/* Whether a and b name the same existing file. */
static int place_same_file(const char *a, const char *b) {
    struct stat sa, sb;
    return stat(a, &sa) == 0 && stat(b, &sb) == 0 && sa.st_dev == sb.st_dev &&
           sa.st_ino == sb.st_ino;
}

int cv_write_refuse_input(const char *output, int writes_data, int detached, const char *input,
                          ivr_err *err) {
    char data[PLACE_PATH];
    if (!input)
        return 0;
    if (place_same_file(output, input))
        return ivr_fail(err, "%s: the output is the input file; choose another OUTPUT", output);
    if (!writes_data || !cv_write_is_detached(output, detached))
        return 0;
    cv_write_data_name(output, data, sizeof data);
    if (place_same_file(data, input))
        return ivr_fail(err,
                        "%s: its data file %s would be written over the input; choose another "
                        "OUTPUT name",
                        output, data);
    return 0;
}
