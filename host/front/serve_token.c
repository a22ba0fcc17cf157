/* The access token's check for --serve (docs/design.md: Serving): kept apart
 * from the server so that a unit test can try it on its own. */
#include <string.h>

#include "front/serve.h"

/* Compares in constant time over the whole token, so the answer's timing
 * tells nothing of how many leading characters were right (only whether the
 * length is). */
int serve_token_matches(const char *token, const char *given) {
    size_t n = strlen(token);
    if (!given || strlen(given) != n)
        return 0;
    unsigned char diff = 0;
    for (size_t i = 0; i < n; i++)
        diff |= (unsigned char)(given[i] ^ token[i]);
    return diff == 0;
}
