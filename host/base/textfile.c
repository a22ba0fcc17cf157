/* Reading a small text file whole (textfile.h). */
#include "base/textfile.h"

#include <errno.h>
#include <fcntl.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

/* Reads size bytes, retrying short reads; 0 or -1 (errno set). */
static int textfile_read_all(int fd, char *buf, size_t size) {
    for (size_t done = 0; done < size;) {
        ssize_t got = read(fd, buf + done, size - done);
        if (got < 0 && errno == EINTR)
            continue;
        if (got <= 0) {
            if (got == 0)
                errno = 0;
            return -1;
        }
        done += (size_t)got;
    }
    return 0;
}

textfile_status textfile_read(const char *path, size_t max_bytes, char **text, size_t *length,
                              int *error_number) {
    *text = NULL;
    *error_number = 0;
    /* O_NONBLOCK: opening a FIFO must not wait for a writer. */
    int fd = open(path, O_RDONLY | O_NONBLOCK);
    if (fd < 0) {
        *error_number = errno;
        return TEXTFILE_OPEN;
    }
    struct stat st;
    textfile_status status = TEXTFILE_OK;
    char *buf = NULL;
    if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode))
        status = TEXTFILE_NOT_REGULAR;
    else if ((unsigned long long)st.st_size > max_bytes)
        status = TEXTFILE_TOO_LARGE;
    else if (!(buf = malloc((size_t)st.st_size + 1)))
        status = TEXTFILE_NO_MEMORY;
    else if (textfile_read_all(fd, buf, (size_t)st.st_size) != 0)
        status = TEXTFILE_READ, *error_number = errno;
    else if (memchr(buf, '\0', (size_t)st.st_size))
        status = TEXTFILE_BINARY;
    close(fd);
    if (status != TEXTFILE_OK) {
        free(buf);
        return status;
    }
    buf[st.st_size] = '\0';
    *text = buf;
    if (length)
        *length = (size_t)st.st_size;
    return TEXTFILE_OK;
}

const char *textfile_reason(textfile_status status, int error_number) {
    switch (status) {
    case TEXTFILE_OK:
        return "no error";
    case TEXTFILE_OPEN:
    case TEXTFILE_READ:
        return error_number ? strerror(error_number) : "short read";
    case TEXTFILE_NOT_REGULAR:
        return "not a regular file";
    case TEXTFILE_TOO_LARGE:
        return "larger than the size limit";
    case TEXTFILE_BINARY:
        return "binary data";
    default:
        return "out of memory";
    }
}
