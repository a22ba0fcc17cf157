/* Errors as values: a function that can fail returns 0 on success or -1 and
 * writes one message naming the problem into an ivr_err. Nothing below main()
 * prints or exits, so the parallel driver can agree on failures collectively. */
#ifndef IVR_ERROR_H
#define IVR_ERROR_H

#include <stddef.h>

#define IVR_ERR_LEN 1024

typedef struct {
    char msg[IVR_ERR_LEN];
    int echo; /* 1: this rank failed only because a peer did (the peer's message matters) */
} ivr_err;

/* Formats the message into err (if non-NULL) and returns -1. */
int ivr_fail(ivr_err *err, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

/* Prefixes an existing message with context ("reading x.nrrd: ..."); returns -1. */
int ivr_fail_prefix(ivr_err *err, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

/* The most specific message of a Teem biff chain ("[nrrd] function:
 * message" lines, outermost first): the last line's message, trimmed in
 * place; fallback when the chain is NULL or empty. Pure string work, so the
 * callers that own the chain free it. */
const char *ivr_teem_message(char *chain, const char *fallback);

/* s as one shell word for a command that messages print to be pasted: as
 * is when it is made of safe characters, else in single quotes (a quote
 * inside becomes '\''). Writes into out (truncated to len) and returns out. */
const char *ivr_shell_word(const char *s, char *out, size_t len);

#endif
