/* Step names of a time series (step_path.h). */
#include "input/step_path.h"

#include <errno.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* A non-negative integer up to INT_MAX that runs to `end` exactly. */
static int step_number(const char *text, const char *end, long *out) {
    char *stop;
    errno = 0;
    if (text == end || *text < '0' || *text > '9')
        return -1;
    long v = strtol(text, &stop, 10);
    if (stop != end || errno || v > INT_MAX)
        return -1;
    *out = v;
    return 0;
}

int step_range_parse(const char *flag, const char *text, step_range *r, ivr_err *err) {
    const char *c1 = strchr(text, ':'), *c2 = c1 ? strchr(c1 + 1, ':') : NULL;
    const char *end = text + strlen(text);
    r->stride = 1;
    if (!c1 || step_number(text, c1, &r->first) || step_number(c1 + 1, c2 ? c2 : end, &r->last) ||
        (c2 && step_number(c2 + 1, end, &r->stride)))
        return ivr_fail(err, "%s: '%s' is not FIRST:LAST or FIRST:LAST:STRIDE (e.g. 0:99, 0:99:5)",
                        flag, text);
    if (r->last < r->first)
        return ivr_fail(err, "%s %s: LAST is below FIRST", flag, text);
    if (r->stride < 1)
        return ivr_fail(err, "%s %s: STRIDE must be 1 or more", flag, text);
    if (step_range_count(r) > STEP_MAX_COUNT)
        return ivr_fail(err, "%s %s: %ld steps, more than the %ld a series may have", flag, text,
                        step_range_count(r), STEP_MAX_COUNT);
    return 0;
}

long step_range_count(const step_range *r) {
    return (r->last - r->first) / r->stride + 1;
}

long step_range_at(const step_range *r, long k) {
    return r->first + k * r->stride;
}

/* The length of the conversion at p (p[0] == '%', not %%), or 0 when it is
 * not one this file accepts. */
static size_t step_conversion(const char *p) {
    size_t n = 1;
    n += strspn(p + n, "0-+ ");
    n += strspn(p + n, "0123456789");
    return p[n] == 'd' || p[n] == 'i' || p[n] == 'u' ? n + 1 : 0;
}

int step_pattern_has_conversion(const char *text) {
    for (const char *p = strchr(text, '%'); p; p = strchr(p, '%')) {
        if (p[1] != '%')
            return 1;
        p += 2;
    }
    return 0;
}

int step_pattern_check(const char *pattern, ivr_err *err) {
    int conversions = 0;
    for (const char *p = strchr(pattern, '%'); p; p = strchr(p, '%')) {
        if (p[1] == '%') {
            p += 2;
            continue;
        }
        size_t n = step_conversion(p);
        if (!n)
            return ivr_fail(err,
                            "'%s': the step pattern's conversions are %%d, %%i or %%u with flags "
                            "and a width (e.g. run_%%04d.nrrd; %%%% for a literal %%)",
                            pattern);
        conversions++;
        p += n;
    }
    if (conversions != 1)
        return ivr_fail(err,
                        "'%s': a step pattern needs exactly one step number such as %%04d "
                        "(e.g. run_%%04d.nrrd), it has %d",
                        pattern, conversions);
    return 0;
}

int step_pattern_format(const char *pattern, long n, char *out, size_t len) {
    if (step_pattern_check(pattern, NULL) || n < 0 || n > INT_MAX)
        return -1;
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wformat-nonliteral"
    int w = snprintf(out, len, pattern, (int)n); /* checked: one integer conversion */
#pragma GCC diagnostic pop
    return w < 0 || (size_t)w >= len ? -1 : 0;
}
