/* Notes: what a reader or the orientation decided for the user that the
 * output's header does not say (where the spacing came from, a sheared grid
 * resampled). They are kept until the conversion has succeeded, then
 * printed on stderr as "ivr-convert: note: ..." (a failure prints only its
 * one message); the last one is kept so that tests can check it. */
#ifndef CV_NOTE_H
#define CV_NOTE_H

#include <stdio.h>

#if defined(__GNUC__)
#define CV_NOTE_PRINTF __attribute__((format(printf, 1, 2)))
#else
#define CV_NOTE_PRINTF
#endif

/* Keeps a note (one already kept is not kept twice; past CV_NOTE_MAX the
 * rest are dropped). */
void cv_note(const char *fmt, ...) CV_NOTE_PRINTF;

#define CV_NOTE_MAX 8

/* The last note since cv_note_clear ("" when none). */
const char *cv_note_last(void);
void cv_note_clear(void);

/* Prints the kept notes to out and clears them. */
void cv_note_flush(FILE *out);

#endif
