/* The access token's check for --serve (docs/design.md: Serving): kept apart
 * from the server so that a unit test can try it on its own. */
#include <string.h>

#include "serve.h"

/* Compares in constant time over the whole token, so the answer's timing
 * tells nothing of how many leading characters were right. */
int serve_token_matches(const char *token, const char *given) {
    if (!given || strlen(given) != SERVE_TOKEN_CHARS)
        return 0;
    unsigned char diff = 0;
    for (int i = 0; i < SERVE_TOKEN_CHARS; i++)
        diff |= (unsigned char)(given[i] ^ token[i]);
    return diff == 0;
}
