#!/usr/bin/env python3
"""Slow sockets cannot lock clients out (tests/serve/slow.sh): 40 sockets
that each send one header byte a second, for 15 s, do not stop a client
with the token from getting /info and a frame, again and again meanwhile;
the server closes every slow socket (the oldest when more than 32 wait, the
rest at their 10 s deadline, which the trickle does not restart) and says
so in its log. Standard library only, 127.0.0.1 only, bounded in count and
time."""
import os
import select
import socket
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from browser import Server, fail, script_args  # noqa: E402  (the server driver, no selenium needed)

SLOW = 40
SECONDS = 15
REQUEST = b"GET /info HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Padding: " + b"x" * 64


def main():
    args = script_args()
    log = os.path.join(args.tmp, "slow-server.log")
    s = Server(args.ivr, args.volume, 2, ["--size", "64x64"], log)
    socks = []
    try:
        for _ in range(SLOW):
            k = socket.create_connection(("127.0.0.1", s.port), timeout=5)
            k.setblocking(False)
            socks.append(k)
        sent = [0] * SLOW
        closed = [None] * SLOW  # when the server closed each slow socket
        served = []
        start = time.time()
        next_client = start + 2
        while time.time() - start < SECONDS:
            now = time.time()
            for i, k in enumerate(socks):
                if closed[i] is not None:
                    continue
                # The server closed it: end of file, or a reset on sending.
                try:
                    r, _, _ = select.select([k], [], [], 0)
                    if r and k.recv(4096) == b"":
                        closed[i] = now - start
                        continue
                    if sent[i] < len(REQUEST) and sent[i] <= now - start:
                        k.send(REQUEST[sent[i]:sent[i] + 1])
                        sent[i] += 1
                except OSError:
                    closed[i] = now - start
            if now >= next_client:
                t0 = time.time()
                try:
                    st_info, _, _ = s.request("GET", "/info", timeout=20)
                    st_frame, _, _ = s.frame({"width": 64, "height": 64,
                                              "azimuth": len(served)}, timeout=20)
                except OSError as e:
                    fail("with %d slow sockets open, the tokened client got no answer: %s"
                         % (SLOW - sum(c is not None for c in closed), e))
                if st_info != 200 or st_frame != 200:
                    fail("with %d slow sockets open, /info answered %d and /frame %d"
                         % (SLOW - sum(c is not None for c in closed), st_info, st_frame))
                served.append(time.time() - t0)
                next_client = time.time() + 2
            time.sleep(0.05)
        still = [i for i in range(SLOW) if closed[i] is None]
        print("tokened client: %d times /info and a frame during the trickle (slowest %.2f s)"
              % (len(served), max(served)))
        print("slow sockets closed by the server at (s): %s"
              % " ".join("%.1f" % c for c in sorted(c for c in closed if c is not None)))
        if len(served) < 3:
            fail("only %d tokened rounds in %d s" % (len(served), SECONDS))
        if still:
            fail("%d slow sockets were still open after %d s" % (len(still), SECONDS))
        early = sum(c < 3 for c in closed)
        if early < SLOW - 32:
            fail("only %d slow sockets were closed at once to make room (want %d)"
                 % (early, SLOW - 32))
        print("ok: 40 slow sockets did not lock out the tokened client; all were closed, "
              "%d at once to make room" % early)
        rc = s.quit()
        if rc != 0:
            fail("after /quit the ranks ended with status %d" % rc)
        text = open(log).read()
        if "ivr: serve: closed" not in text or "no complete request within 10 s" not in text:
            fail("the server log does not say it closed slow connections: " + text[-800:])
        print("ok: the log says: " + [l for l in text.splitlines() if "ivr: serve: closed" in l][-1])
    finally:
        for k in socks:
            k.close()
        s.kill()
    print("PASS")


if __name__ == "__main__":
    main()
