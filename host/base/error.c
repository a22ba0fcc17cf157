#include "base/error.h"

#include <stdarg.h>
#include <stdio.h>
#include <string.h>

int ivr_fail(ivr_err *err, const char *fmt, ...) {
    if (err) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(err->msg, sizeof err->msg, fmt, ap);
        va_end(ap);
        err->echo = 0;
    }
    return -1;
}

int ivr_fail_prefix(ivr_err *err, const char *fmt, ...) {
    if (err) {
        char old[IVR_ERR_LEN];
        memcpy(old, err->msg, sizeof old);
        va_list ap;
        va_start(ap, fmt);
        int n = vsnprintf(err->msg, sizeof err->msg, fmt, ap);
        va_end(ap);
        size_t used = n < 0 ? 0 : (size_t)n < sizeof err->msg ? (size_t)n : sizeof err->msg - 1;
        /* Append ": old" in whatever room is left. */
        size_t room = sizeof err->msg - used;
        if (room > 3) {
            memcpy(err->msg + used, ": ", 2);
            size_t keep = strnlen(old, room - 3);
            memcpy(err->msg + used + 2, old, keep);
            err->msg[used + 2 + keep] = 0;
        }
    }
    return -1;
}

const char *ivr_shell_word(const char *s, char *out, size_t len) {
    static const char safe[] =
        "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_./+,:=@%-";
    size_t n = 0;
    int quote = *s == '\0' || strspn(s, safe) != strlen(s);
    if (quote && n + 1 < len)
        out[n++] = '\'';
    for (; *s && n + 5 < len; s++) {
        if (*s == '\'') {
            memcpy(out + n, "'\\''", 4);
            n += 4;
        } else {
            out[n++] = *s;
        }
    }
    if (quote && n + 1 < len)
        out[n++] = '\'';
    if (len > 0)
        out[n < len ? n : len - 1] = '\0';
    return out;
}

const char *ivr_teem_message(char *chain, const char *fallback) {
    if (!chain)
        return fallback;
    size_t len = strlen(chain);
    while (len > 0 && (chain[len - 1] == '\n' || chain[len - 1] == ' '))
        chain[--len] = '\0';
    char *line = strrchr(chain, '\n');
    line = line ? line + 1 : chain;
    char *colon = strstr(line, ": ");
    if (line[0] == '[' && colon)
        line = colon + 2;
    return *line ? line : fallback;
}
