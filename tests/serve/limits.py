#!/usr/bin/env python3
"""Every served frame costs a bounded amount (tests/serve/limits.sh): a tiny
step and a huge size are refused with 422 and a JSON error naming the limit
and what would fit, and what it says fits is exactly the edge; no rank
aborts; after a large frame and a small one, each rank's private memory is
back to what it was before the large one. Standard library only, 127.0.0.1
only, every wait bounded."""
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from browser import Server, fail, script_args  # noqa: E402  (the server driver, no selenium needed)

MEM_LIMIT = 512 << 20


def refused(s, params, limit):
    status, headers, data = s.frame(params)
    if status != 422:
        fail("%r answered %d (%r), not 422" % (params, status, data[:200]))
    if not headers.get("Content-Type", "").startswith("application/json"):
        fail("the refusal of %r is not JSON: %r" % (params, headers.get("Content-Type")))
    body = json.loads(data)
    if body.get("limit") != limit or "--" + limit not in body.get("error", ""):
        fail("%r: the refusal names %r, not %r: %r" % (params, body.get("limit"), limit, body))
    return body


def ok(s, params, what):
    status, _, data = s.frame(params)
    if status != 200:
        fail("%s: %r answered %d (%r), not 200" % (what, params, status, data[:300]))


def private_bytes(pid):
    """RssAnon: the rank's private resident memory (its heap and buffers)."""
    for line in open("/proc/%d/status" % pid):
        if line.startswith("RssAnon:"):
            return int(line.split()[1]) * 1024
    fail("no RssAnon for %d" % pid)


def ranks(mpirun):
    kids = open("/proc/%d/task/%d/children" % (mpirun, mpirun)).read().split()
    if len(kids) != 2:
        fail("mpirun %d has %d children, not the 2 ranks" % (mpirun, len(kids)))
    return [int(k) for k in kids]


def check_limits(s):
    # A tiny step: over the sample budget; the smallest step it names fits,
    # a step 10 % smaller does not.
    body = refused(s, {"width": 256, "height": 256, "step": 1e-6}, "serve-max-samples")
    step = body["fit"]["step"]
    ok(s, {"width": 256, "height": 256, "step": step}, "the step the refusal named")
    refused(s, {"width": 256, "height": 256, "step": step * 0.9}, "serve-max-samples")
    w, h = body["fit"]["width"], body["fit"]["height"]
    if not (0 < w < 256 and w == h):
        fail("the size fit for step 1e-6 at 256x256 reads %dx%d" % (w, h))
    print("ok: step 1e-6 refused (422, serve-max-samples); step %g fits, %g does not" %
          (step, step * 0.9))
    # A huge size: over --mem-limit; the largest size of that shape it names
    # fits, 5 % larger does not.
    body = refused(s, {"width": 8192, "height": 4096}, "mem-limit")
    w, h = body["fit"]["width"], body["fit"]["height"]
    if not (0 < w < 8192 and abs(w - 2 * h) <= 1):
        fail("the fit for 8192x4096 reads %dx%d" % (w, h))
    ok(s, {"width": w, "height": h, "step": 4}, "the size the refusal named")
    refused(s, {"width": int(w * 1.05), "height": int(h * 1.05), "step": 4}, "mem-limit")
    refused(s, {"width": 8192, "height": 8192}, "mem-limit")
    print("ok: 8192x4096 and 8192x8192 refused (422, mem-limit); %dx%d fits, 5 %% more does not"
          % (w, h))
    status, _, _ = s.request("GET", "/alive")
    if status != 200 or s.proc.poll() is not None:
        fail("the server is gone after the refusals")


def check_memory(s):
    pids = ranks(s.proc.pid)
    ok(s, {"width": 64, "height": 64}, "a small frame")
    before = [private_bytes(p) for p in pids]
    ok(s, {"width": 2048, "height": 2048, "step": 4}, "a large frame")
    large = [private_bytes(p) for p in pids]
    ok(s, {"width": 64, "height": 64}, "a small frame after the large one")
    after = [private_bytes(p) for p in pids]
    mib = lambda xs: ", ".join("%.1f" % (x / 1048576) for x in xs)
    print("private memory per rank (MiB): small %s; large %s; small again %s" %
          (mib(before), mib(large), mib(after)))
    # The large frame's buffers are over 100 MB a rank (24 bytes a pixel for
    # the renderer alone), of which the pages it touched count (about 45 MiB
    # here): the check below could not pass by chance.
    for b, l, a in zip(before, large, after):
        if l - b < 30 << 20:
            fail("the large frame raised a rank's memory by only %.1f MiB" % ((l - b) / 1048576))
        if a - b > 16 << 20:
            fail("after the large frame a rank keeps %.1f MiB more than before it" %
                 ((a - b) / 1048576))
    print("ok: after the large frame every rank is back within 16 MiB of before it")


def main():
    args = script_args()
    s = Server(args.ivr, args.volume, 2,
               ["--size", "64x64", "--mem-limit", str(MEM_LIMIT), "--serve-max-samples", "2e8"],
               os.path.join(args.tmp, "limits-server.log"))
    try:
        check_memory(s)  # first: no earlier large frame has left its buffers
        check_limits(s)
        rc = s.quit()
        if rc != 0:
            fail("after /quit the ranks ended with status %d" % rc)
        log = open(os.path.join(args.tmp, "limits-server.log")).read()
        if "watchdog" in log or "abort" in log.lower():
            fail("a rank aborted: " + log[-500:])
        print("ok: no rank aborted; /quit ended every rank with status 0")
    finally:
        s.kill()
    print("PASS")


if __name__ == "__main__":
    main()
