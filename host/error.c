#include "error.h"

#include <stdarg.h>
#include <stdio.h>
#include <string.h>

int ivr_fail(ivr_err *err, const char *fmt, ...) {
    if (err) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(err->msg, sizeof err->msg, fmt, ap);
        va_end(ap);
    }
    return -1;
}

int ivr_fail_prefix(ivr_err *err, const char *fmt, ...) {
    if (err) {
        char prefix[IVR_ERR_LEN], old[IVR_ERR_LEN];
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(prefix, sizeof prefix, fmt, ap);
        va_end(ap);
        memcpy(old, err->msg, sizeof old);
        snprintf(err->msg, sizeof err->msg, "%s: %s", prefix, old);
    }
    return -1;
}
