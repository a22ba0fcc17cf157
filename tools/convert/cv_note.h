/* Notes: what a reader or the orientation decided for the user that the
 * output's header does not say (where the spacing came from, a sheared grid
 * resampled). Printed on stderr as "ivr-convert: note: ..." beside the
 * summary line; the last one is kept so that tests can check it. */
#ifndef CV_NOTE_H
#define CV_NOTE_H

#if defined(__GNUC__)
#define CV_NOTE_PRINTF __attribute__((format(printf, 1, 2)))
#else
#define CV_NOTE_PRINTF
#endif

void cv_note(const char *fmt, ...) CV_NOTE_PRINTF;

/* The last note since cv_note_clear ("" when none). */
const char *cv_note_last(void);
void cv_note_clear(void);

/* 1: keep notes without printing them (tests, fuzzers). */
void cv_note_quiet(int quiet);

#endif
