/* Movies: frames streamed as raw RGB to ffmpeg (`-o NAME.mp4` or
 * `NAME.webm`), which encodes them to a temporary name that is renamed when
 * the last frame is in, so that a failed run leaves no partial movie, as it
 * leaves no partial image (docs/design.md: Time series). Rank 0 alone. The
 * encoder is `ffmpeg` on PATH, or the program IVR_FFMPEG names. */
#ifndef IVR_MOVIE_H
#define IVR_MOVIE_H

#include <stdint.h>

#include "base/error.h"

typedef struct movie movie;

/* Checks, before any work, that the encoder can be run; the message says
 * how to install it, or to write PNG frames instead. */
int movie_check_encoder(const char *path, ivr_err *err);

/* Starts the encoder for a width x height movie at fps frames a second. */
int movie_open(const char *path, int width, int height, double fps, movie **out, ivr_err *err);

/* Appends one RGB8 frame, rows top first. */
int movie_frame(movie *m, const uint8_t *rgb, ivr_err *err);

/* Ends the stream. keep: waits for the encoder and renames the movie into
 * place (fails if the encoder did); otherwise removes what it wrote. Frees
 * m (NULL: nothing). */
int movie_close(movie *m, int keep, ivr_err *err);

#endif
