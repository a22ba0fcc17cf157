#include "cv_note.h"

#include <stdarg.h>
#include <stdio.h>

static char note_last[512];
static int note_is_quiet;

void cv_note(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(note_last, sizeof note_last, fmt, ap);
    va_end(ap);
    if (!note_is_quiet)
        fprintf(stderr, "ivr-convert: note: %s\n", note_last);
}

const char *cv_note_last(void) {
    return note_last;
}

void cv_note_clear(void) {
    note_last[0] = '\0';
}

void cv_note_quiet(int quiet) {
    note_is_quiet = quiet;
}
