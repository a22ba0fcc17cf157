/* Small text files read whole: transfer functions, --args files, kernel
 * sources from IVR_KERNEL_DIR. One reader, so that every one of them
 * refuses the same things (a FIFO or device that could block, a file over
 * its size limit, binary data) and callers only word the message. Pure:
 * neither MPI nor OpenCL. */
#ifndef IVR_TEXTFILE_H
#define IVR_TEXTFILE_H

#include <stddef.h>

typedef enum {
    TEXTFILE_OK,
    TEXTFILE_OPEN,        /* cannot open (errno says why) */
    TEXTFILE_NOT_REGULAR, /* a folder, FIFO or device */
    TEXTFILE_TOO_LARGE,   /* more than max_bytes */
    TEXTFILE_READ,        /* a read error (errno says why) or a short read */
    TEXTFILE_BINARY,      /* holds a NUL byte */
    TEXTFILE_NO_MEMORY
} textfile_status;

/* Reads the regular file path, at most max_bytes, into a new NUL-terminated
 * *text (free() it) of *length bytes (length may be NULL). On failure *text
 * is NULL and *error_number holds errno for OPEN and READ (else 0). */
textfile_status textfile_read(const char *path, size_t max_bytes, char **text, size_t *length,
                              int *error_number);

/* Why a read failed, in words for a message ("not a regular file", errno's
 * text, ...). */
const char *textfile_reason(textfile_status status, int error_number);

#endif
