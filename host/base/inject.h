/* Failure injection, for the tests of collective error handling only:
 * IVR_INJECT_FAILURE="STAGE:RANK" makes rank RANK fail at STAGE (plan, load,
 * device, render, composite, gather, write) as if that stage had hit an
 * error; "STAGE:RANK:exit" makes it exit abruptly instead, like a peer that
 * dies; "STAGE:RANK:hang" makes it sleep for an hour first, like a peer that
 * stops answering (what --stage-timeout is for); "STAGE:RANK:MODE:AFTER"
 * lets AFTER calls at STAGE go by first (a hang at a later frame). Unset,
 * it costs one getenv
 * per stage and does nothing. */
#ifndef IVR_INJECT_H
#define IVR_INJECT_H

#include "base/error.h"

/* Returns -1 with a message when the failure is injected here. */
int inject_failure(const char *stage, int rank, ivr_err *err);

#endif
