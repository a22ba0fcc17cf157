/* Which files a TIFF stack is: one file, a folder's TIFFs, a printf pattern
 * or a glob, in z order. */
#include "tiff_internal.h"

#include <ctype.h>
#include <dirent.h>
#include <errno.h>
#include <glob.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>

#include "cv_read.h"
#include "input/step_path.h"

int tiff_name_is_tiff(const char *name) {
    size_t n = strlen(name);
    return (n >= 4 && strcasecmp(name + n - 4, ".tif") == 0) ||
           (n >= 5 && strcasecmp(name + n - 5, ".tiff") == 0);
}

static int tiff_is_folder(const char *path) {
    struct stat st;
    return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

static int tiff_has_glob(const char *path) {
    return strpbrk(path, "*?[") != NULL;
}

int cv_tiff_is_stack(const char *path) {
    if (tiff_is_folder(path)) {
        DIR *d = opendir(path);
        struct dirent *e;
        int found = 0;
        while (d && !found && (e = readdir(d)))
            found = e->d_name[0] != '.' && tiff_name_is_tiff(e->d_name);
        if (d)
            closedir(d);
        return found;
    }
    struct stat st;
    return stat(path, &st) != 0 && tiff_name_is_tiff(path) &&
           (step_pattern_has_conversion(path) || tiff_has_glob(path));
}

/* Natural order: runs of digits compare as numbers, so slice_2 < slice_10;
 * equal numbers with different zero padding fall back to the bytes. */
static int tiff_natural_cmp(const char *a, const char *b) {
    while (*a && *b) {
        if (isdigit((unsigned char)*a) && isdigit((unsigned char)*b)) {
            while (*a == '0' && isdigit((unsigned char)a[1]))
                a++;
            while (*b == '0' && isdigit((unsigned char)b[1]))
                b++;
            size_t la = 0, lb = 0;
            while (isdigit((unsigned char)a[la]))
                la++;
            while (isdigit((unsigned char)b[lb]))
                lb++;
            if (la != lb)
                return la < lb ? -1 : 1;
            int c = strncmp(a, b, la);
            if (c)
                return c;
            a += la, b += lb;
            continue;
        }
        if (*a != *b)
            return (unsigned char)*a < (unsigned char)*b ? -1 : 1;
        a++, b++;
    }
    return (unsigned char)*a - (unsigned char)*b;
}

static int tiff_natural_qsort(const void *a, const void *b) {
    int c = tiff_natural_cmp(*(char *const *)a, *(char *const *)b);
    return c ? c : strcmp(*(char *const *)a, *(char *const *)b);
}

static int tiff_files_add(tiff_files *files, const char *name, ivr_err *err) {
    if (files->count == TIFF_MAX_FILES)
        return ivr_fail(err, "more than %d TIFF files in the stack", TIFF_MAX_FILES);
    char **grown = realloc(files->names, (files->count + 1) * sizeof *grown);
    char *copy = strdup(name);
    if (grown)
        files->names = grown;
    if (!grown || !copy) {
        free(copy);
        return ivr_fail(err, "out of memory listing the TIFF files");
    }
    files->names[files->count++] = copy;
    return 0;
}

void tiff_files_free(tiff_files *files) {
    for (size_t i = 0; i < files->count; i++)
        free(files->names[i]);
    free(files->names);
    files->names = NULL;
    files->count = 0;
}

static int tiff_list_folder(const char *path, tiff_files *files, ivr_err *err) {
    DIR *d = opendir(path);
    if (!d)
        return ivr_fail(err, "cannot open the folder: %s", strerror(errno));
    struct dirent *e;
    int rc = 0;
    while (rc == 0 && (e = readdir(d))) {
        if (e->d_name[0] == '.' || !tiff_name_is_tiff(e->d_name))
            continue;
        char full[4096];
        if (snprintf(full, sizeof full, "%s/%s", path, e->d_name) >= (int)sizeof full)
            rc = ivr_fail(err, "path too long: %s/%s", path, e->d_name);
        else
            rc = tiff_files_add(files, full, err);
    }
    closedir(d);
    if (rc == 0 && files->count == 0)
        return ivr_fail(err, "the folder holds no .tif or .tiff files");
    return rc;
}

/* Numbers from 0, or from 1 when there is no 0, up to the first gap. */
static int tiff_list_pattern(const char *path, tiff_files *files, ivr_err *err) {
    if (step_pattern_check(path, err) != 0)
        return -1;
    char name[4096];
    struct stat st;
    long first = 0;
    if (step_pattern_format(path, 0, name, sizeof name) != 0)
        return ivr_fail(err, "the pattern makes too long a path");
    if (stat(name, &st) != 0)
        first = 1;
    for (long n = first; n < first + TIFF_MAX_FILES; n++) {
        if (step_pattern_format(path, n, name, sizeof name) != 0)
            return ivr_fail(err, "the pattern makes too long a path");
        if (stat(name, &st) != 0)
            break;
        if (tiff_files_add(files, name, err) != 0)
            return -1;
    }
    if (files->count == 0)
        return ivr_fail(err, "no file matches the pattern (tried numbers 0 and 1)");
    return 0;
}

static int tiff_list_glob(const char *path, tiff_files *files, ivr_err *err) {
    glob_t g;
    int rc = glob(path, 0, NULL, &g);
    if (rc == GLOB_NOMATCH)
        return ivr_fail(err, "no file matches the glob");
    if (rc != 0)
        return ivr_fail(err, "cannot expand the glob");
    for (size_t i = 0; rc == 0 && i < g.gl_pathc; i++)
        rc = tiff_files_add(files, g.gl_pathv[i], err);
    globfree(&g);
    return rc;
}

int tiff_files_list(const char *path, tiff_files *files, ivr_err *err) {
    files->names = NULL;
    files->count = 0;
    int rc, sort = 0;
    struct stat st;
    if (tiff_is_folder(path))
        rc = tiff_list_folder(path, files, err), sort = 1;
    else if (stat(path, &st) == 0)
        rc = tiff_files_add(files, path, err);
    else if (step_pattern_has_conversion(path))
        rc = tiff_list_pattern(path, files, err);
    else if (tiff_has_glob(path))
        rc = tiff_list_glob(path, files, err), sort = 1;
    else
        rc = ivr_fail(err, "cannot open: %s", strerror(ENOENT));
    if (rc != 0) {
        tiff_files_free(files);
        return -1;
    }
    if (sort)
        qsort(files->names, files->count, sizeof *files->names, tiff_natural_qsort);
    return 0;
}
