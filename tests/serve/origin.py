#!/usr/bin/env python3
"""The server cannot be driven from elsewhere (tests/serve/origin.sh): with
the token, a Host that is not this server's (DNS rebinding) and an Origin
that is not the page's get 403; a POST that a cross-site form could send
(text/plain, the token in the query) gets 415 and stops nothing; two
Content-Lengths get 400 and the connection closes; the answers carry
nosniff, the page frame-ancestors 'none'. Standard library only, 127.0.0.1
only, every wait bounded."""
import json
import os
import socket
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from browser import Server, fail, script_args  # noqa: E402  (the server driver, no selenium needed)


def expect(s, want, method, path, body=None, headers=None, token=True, what=""):
    status, h, data = s.request(method, path, body, token=token, headers=headers, timeout=30)
    if status != want:
        fail("%s: %s %s answered %d (%r), not %d" % (what, method, path, status, data[:200], want))
    if want >= 400 and "error" not in json.loads(data):
        fail("%s: the %d is not a JSON error: %r" % (what, want, data[:200]))
    alive, _, _ = s.request("GET", "/alive", timeout=30)
    if alive != 200 or s.proc.poll() is not None:
        fail("%s: the server stopped answering" % what)
    return h, data


def raw(port, request):
    """The server's whole answer to raw request bytes, until it closes."""
    k = socket.create_connection(("127.0.0.1", port), timeout=20)
    k.sendall(request)
    out = b""
    while True:
        part = k.recv(65536)
        if not part:
            break
        out += part
    k.close()
    return out


def main():
    args = script_args()
    s = Server(args.ivr, args.volume, 2, ["--size", "64x64"],
               os.path.join(args.tmp, "origin-server.log"))
    try:
        own = "127.0.0.1:%d" % s.port
        for host in ["evil.example:%d" % s.port, "127.0.0.1:%d" % (s.port + 1), "127.0.0.1",
                     "127.0.0.1.evil.example:%d" % s.port]:
            expect(s, 403, "GET", "/info", headers={"Host": host}, what="Host " + host)
            expect(s, 403, "POST", "/quit", headers={"Host": host, "Content-Type":
                                                      "application/json"}, what="Host " + host)
        expect(s, 200, "GET", "/info", headers={"Host": "localhost:%d" % s.port},
               what="Host localhost")
        print("ok: a foreign Host (or port) gets 403 with the token; localhost and %s do not" % own)
        for origin in ["http://evil.example", "null", "https://" + own, "http://" + own + ".evil"]:
            expect(s, 403, "POST", "/frame", {"width": 64}, headers={"Origin": origin},
                   what="Origin " + origin)
            expect(s, 403, "POST", "/quit", headers={"Origin": origin}, what="Origin " + origin)
        expect(s, 200, "POST", "/frame", {"width": 64}, headers={"Origin": "http://" + own},
               what="the page's own Origin")
        print("ok: a foreign Origin gets 403 with the token; the page's own does not")
        # What a cross-site form can send: text/plain, the token in the query.
        for ctype in ["text/plain", "application/x-www-form-urlencoded", None]:
            h = {"Content-Type": ctype} if ctype else {}
            expect(s, 415, "POST", "/quit?token=" + s.token, "{}", headers=h, token=False,
                   what="POST /quit as %s" % ctype)
            expect(s, 415, "POST", "/frame?token=" + s.token, '{"width": 64}', headers=h,
                   token=False, what="POST /frame as %s" % ctype)
        expect(s, 200, "POST", "/frame?token=" + s.token, '{"width": 64}',
               headers={"Content-Type": "application/json; charset=utf-8"}, token=False,
               what="POST /frame as JSON")
        print("ok: text/plain, form and untyped POST /quit and /frame get 415; the server goes on")
        # Two Content-Lengths: 400, and the connection closes (nothing after it is read).
        body = b'{"width": 64}'
        answer = raw(s.port, b"POST /frame HTTP/1.1\r\nHost: " + own.encode() +
                     b"\r\nX-Ivr-Token: " + s.token.encode() +
                     b"\r\nContent-Type: application/json\r\nContent-Length: %d\r\n"
                     b"Content-Length: 0\r\n\r\n" % len(body) + body +
                     b"POST /quit HTTP/1.1\r\nHost: " + own.encode() + b"\r\nX-Ivr-Token: " +
                     s.token.encode() + b"\r\nContent-Length: 0\r\n\r\n")
        head = answer.split(b"\r\n", 1)[0]
        if not head.startswith(b"HTTP/1.1 400") or answer.count(b"HTTP/1.1 ") != 1:
            fail("two Content-Lengths answered %r" % answer[:300])
        if s.request("GET", "/alive")[0] != 200:
            fail("the request smuggled after two Content-Lengths stopped the server")
        print("ok: two Content-Lengths get 400 and the connection closes (the /quit behind it "
              "is never read)")
        h, _ = expect(s, 200, "GET", "/", what="the page")
        csp = h.get("Content-Security-Policy", "")
        if h.get("X-Content-Type-Options") != "nosniff" or "frame-ancestors 'none'" not in csp:
            fail("the page's headers: %r" % h)
        h, _ = expect(s, 200, "POST", "/frame", {"width": 64}, what="a frame")
        if h.get("X-Content-Type-Options") != "nosniff" or h.get("Content-Type") != "image/png":
            fail("a frame's headers: %r" % h)
        rc_status, h, data = s.request("POST", "/quit")
        if rc_status != 200 or not h.get("Content-Type", "").startswith("text/plain"):
            fail("POST /quit answered %d with headers %r" % (rc_status, h))
        rc = s.proc.wait(timeout=60)
        if rc != 0:
            fail("after /quit the ranks ended with status %d" % rc)
        print("ok: nosniff on the page and images, frame-ancestors 'none' on the page, a "
              "Content-Type on /quit; /quit ended every rank with status 0")
    finally:
        s.kill()
    print("PASS")


if __name__ == "__main__":
    main()
