#include "base/inject.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

int inject_failure(const char *stage, int rank, ivr_err *err) {
    const char *spec = getenv("IVR_INJECT_FAILURE");
    if (!spec || !*spec)
        return 0;
    char name[32] = "", mode[16] = "";
    int who = -1, after = 0;
    static int passed; /* calls at the stage that went by (":AFTER") */
    if (sscanf(spec, "%31[a-z]:%d:%15[a-z]:%d", name, &who, mode, &after) < 2 ||
        strcmp(name, stage) != 0 || who != rank || passed++ < after)
        return 0;
    if (strcmp(mode, "exit") == 0)
        _exit(3);
    for (int s = 0; strcmp(mode, "hang") == 0 && s < 3600; s++)
        sleep(1); /* a rank that stops answering without dying */
    return ivr_fail(err, "injected failure at %s on rank %d (IVR_INJECT_FAILURE)", stage, rank);
}
