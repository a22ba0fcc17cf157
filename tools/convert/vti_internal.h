/* The .vti reader's private parts (read_vti.c): the document the tag
 * tokenizer fills, the grid the header gives, and the calls between the
 * tokenizer, the decoder and the reader. */
#ifndef CV_VTI_INTERNAL_H
#define CV_VTI_INTERNAL_H

#include "cv_read.h"

#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <zlib.h>

#include "cv_io.h"

#include "cv_read.h"

#define VTI_MAX_ARRAYS 64

#define VTI_MAX_DEPTH 32

#define VTI_VALUE 256 /* longest attribute value kept */

typedef struct {
    const char *p;
    size_t n;
} vti_span;

typedef struct {
    vti_span name;
    vti_span attrs; /* between the name and '>' (or "/>") */
    int closing;    /* </name> */
    int empty;      /* <name ... /> */
    size_t start;   /* offset of '<' */
    size_t end;     /* offset just past '>' */
} vti_tag;

typedef struct {
    vti_span attrs;
    vti_span content; /* text before </DataArray> */
    int closed;       /* </DataArray> was seen */
} vti_array;

typedef struct {
    const char *buf; /* the whole file, NUL-terminated */
    size_t len;
    vti_span root, image, piece, point_data; /* attributes of each element */
    int pieces;
    vti_array arrays[VTI_MAX_ARRAYS]; /* in <PointData> */
    int narrays;
    int has_appended;
    vti_span appended_attrs;
    size_t appended_at; /* offset just past the '_' */
} vti_doc;

typedef struct {
    int big_endian;
    int header_bytes; /* 4 (UInt32) or 8 (UInt64) */
    int zlib;
    int dims[3];
    double origin[3]; /* of voxel (0,0,0): Origin + extent start x Spacing */
    double spacing[3];
} vti_grid;

/* Between the reader's files. */
int vti_is_space(char c);
int vti_attr(vti_span attrs, const char *key, char *out, size_t size, ivr_err *err);
int vti_walk(vti_doc *d, ivr_err *err);
int vti_read_array(const vti_doc *d, const vti_array *a, const vti_grid *g, cv_type type,
                   cv_volume *vol, ivr_err *err);

#endif
