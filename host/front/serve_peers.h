/* The connections of --serve and their deadlines (docs/design.md: Serving).
 * libmicrohttpd's own timeout restarts on every byte, so a client sending
 * one header byte a second would hold its connection for ever, and a few
 * dozen such clients would fill the connection limit. Here each connection
 * has a deadline that does not move while bytes trickle in: its request,
 * headers and body, must be complete within receive_s of connecting (or of
 * the previous answer), and an answer must leave within send_s. At most
 * waiting_max connections may be waiting for their request at once: a new
 * one closes the oldest waiting one, so a client that sends its request at
 * once (the page, with its token) always gets in. A connection is closed
 * with shutdown(2), which wakes libmicrohttpd's thread on it; a background
 * thread looks at the deadlines a few times a second and says on stderr,
 * at most every few seconds, how many connections it closed and why. */
#ifndef IVR_SERVE_PEERS_H
#define IVR_SERVE_PEERS_H

typedef struct serve_peers serve_peers;
typedef struct serve_peer serve_peer;

/* Starts the deadline thread; NULL when out of memory or threads. */
serve_peers *serve_peers_start(int waiting_max, double receive_s, double send_s);

/* Stops the thread and frees (NULL: no-op). Every peer must be closed. */
void serve_peers_stop(serve_peers *peers);

/* A new connection on socket fd; NULL when out of memory (the connection
 * then has no deadline but libmicrohttpd's). */
serve_peer *serve_peers_open(serve_peers *peers, int fd);

/* The connection is gone; its socket is still open (libmicrohttpd closes it
 * after this), so a deadline never shuts another connection's socket. */
void serve_peers_close(serve_peers *peers, serve_peer *peer);

/* The request line of a request arrived (an idle keep-alive connection
 * closed at its deadline is not worth a word; one that began a request
 * is). */
void serve_peers_began(serve_peers *peers, serve_peer *peer);

/* The whole request arrived: no deadline while the frame is made. */
void serve_peers_received(serve_peers *peers, serve_peer *peer);

/* The answer is queued: it must leave within send_s. */
void serve_peers_sending(serve_peers *peers, serve_peer *peer);

/* The answer left: the next request's deadline starts now. */
void serve_peers_answered(serve_peers *peers, serve_peer *peer);

#endif
