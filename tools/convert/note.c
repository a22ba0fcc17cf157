#include "cv_note.h"

#include <stdarg.h>
#include <string.h>

static char note_text[CV_NOTE_MAX][512];
static int note_count;
static char note_last[512];

void cv_note(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(note_last, sizeof note_last, fmt, ap);
    va_end(ap);
    for (int i = 0; i < note_count; i++)
        if (strcmp(note_text[i], note_last) == 0)
            return;
    if (note_count < CV_NOTE_MAX)
        memcpy(note_text[note_count++], note_last, sizeof note_last);
}

const char *cv_note_last(void) {
    return note_last;
}

void cv_note_clear(void) {
    note_last[0] = '\0';
    note_count = 0;
}

void cv_note_flush(FILE *out) {
    for (int i = 0; i < note_count; i++)
        fprintf(out, "ivr-convert: note: %s\n", note_text[i]);
    note_count = 0;
}
