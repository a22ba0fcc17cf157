#!/usr/bin/env python3
"""A long served frame can be stopped (tests/serve/cancel.sh). A frame of
many seconds (2048x2048 at step 0.02, some 40 s on two loaded cores if it
ran to the end) is started; POST /cancel, and in a second round a newer
small frame, stop it between two pieces of its render on every rank
(docs/design.md: Serving): it is answered 409 {"error": "cancelled"} with
the reason, the newer frame is answered 200, no rank aborts, the server
keeps serving. A frame large enough to be rendered in pieces equals the
batch image of the same parameters pixel for pixel, and so does a panned
frame ("center") the batch image with --center. Standard library only,
127.0.0.1 only, every wait bounded."""
import json
import os
import subprocess
import sys
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from browser import MPI, Server, fail, script_args  # noqa: E402  (the server driver, no selenium needed)

LONG = {"width": 2048, "height": 2048, "step": 0.02, "format": "jpeg"}
STARTED_S = 2.0  # the long frame is rendering by then (it is taken within 0.1 s)


def long_frame(s, out):
    t0 = time.time()
    out["answer"] = s.frame(LONG, timeout=120)
    out["seconds"] = time.time() - t0


def start_long(s):
    out = {}
    t = threading.Thread(target=long_frame, args=(s, out), daemon=True)
    t.start()
    time.sleep(STARTED_S)
    if "answer" in out:
        fail("the long frame ended within %.1f s: %r" % (STARTED_S, out["answer"][:2]))
    return t, out


def expect_cancelled(t, out, reason):
    t.join(130)
    if "answer" not in out:
        fail("the long frame was not answered")
    status, headers, data = out["answer"]
    if status != 409 or not headers.get("Content-Type", "").startswith("application/json"):
        fail("the stopped frame answered %d %r (%r), not a 409 JSON" %
             (status, headers.get("Content-Type"), data[:200]))
    body = json.loads(data)
    if body.get("error") != "cancelled" or body.get("reason") != reason:
        fail("the stopped frame's answer reads %r, not cancelled by %r" % (body, reason))
    return out["seconds"]


def alive(s, what):
    status, _, _ = s.request("GET", "/alive", timeout=30)
    if status != 200 or s.proc.poll() is not None:
        fail("%s: the server stopped answering" % what)
    status, _, data = s.frame({"width": 64, "height": 64, "step": 1, "format": "png"})
    if status != 200:
        fail("%s: a small frame then answered %d (%r)" % (what, status, data[:200]))


def check_cancel_request(s):
    t, out = start_long(s)
    status, _, data = s.request("POST", "/cancel", headers={"Content-Type": "application/json"})
    if status != 200 or json.loads(data) != {"cancelled": True}:
        fail("POST /cancel during the long frame answered %d %r" % (status, data))
    took = expect_cancelled(t, out, "POST /cancel")
    alive(s, "after POST /cancel")
    status, _, data = s.request("POST", "/cancel", headers={"Content-Type": "application/json"})
    if status != 200 or json.loads(data) != {"cancelled": False}:
        fail("POST /cancel with nothing to stop answered %d %r" % (status, data))
    print("ok: POST /cancel stopped the 2048x2048 frame (409 cancelled, %.1f s after it was "
          "sent); the server serves on; a cancel with nothing running says so" % took)


def check_newer_frame(s):
    t, out = start_long(s)
    status, headers, data = s.frame({"width": 96, "height": 80, "step": 1, "format": "png"})
    if status != 200 or headers.get("Content-Type") != "image/png":
        fail("the newer frame answered %d (%r)" % (status, data[:200]))
    took = expect_cancelled(t, out, "a newer frame")
    alive(s, "after a newer frame")
    print("ok: a newer frame stopped the long one (409 cancelled, %.1f s) and was served" % took)


def check_pieces_equal_batch(s, args):
    """600x560 is rendered in 8 pieces (host/driver/run_serve.c): the same image."""
    params = {"azimuth": 30, "elevation": 20, "zoom": 1.3, "width": 600, "height": 560,
              "preset": "hot", "step": 0.7, "shade": True, "format": "png"}
    status, headers, png = s.frame(params)
    if status != 200 or headers.get("Content-Type") != "image/png":
        fail("the fixed frame answered %d %s" % (status, headers.get("Content-Type")))
    served = os.path.join(args.tmp, "served.png")
    open(served, "wb").write(png)
    batch = os.path.join(args.tmp, "batch.png")
    cmd = MPI + ["-np", "2", args.ivr, args.volume, "--view", "30,20", "--zoom", "1.3",
                 "--size", "600x560", "--tf", "hot", "--step", "0.7", "--shade", "-o", batch]
    subprocess.run(cmd, check=True, timeout=120, stdout=subprocess.DEVNULL)
    r = subprocess.run([args.compare, served, batch, "--max-diff", "0"], capture_output=True,
                       text=True)
    if r.returncode != 0:
        fail("the served frame rendered in pieces differs from the batch image: " +
             r.stdout + r.stderr)
    print("ok: a 600x560 frame rendered in pieces == the batch PNG pixel for pixel")


def check_pan_equal_batch(s, args):
    """The pan: "center" is --center; X-Ivr-Camera tells the page the frame's
    camera. One voxel of pan away is another image."""
    params = {"azimuth": -40, "elevation": 10, "zoom": 2, "width": 200, "height": 120,
              "preset": "hot", "step": 0.7, "shade": False, "format": "png",
              "center": [20.5, 14, 20]}
    status, headers, png = s.frame(params)
    if status != 200:
        fail("the panned frame answered %d (%r)" % (status, png[:200]))
    cam = dict(part.split("=") for part in headers.get("X-Ivr-Camera", "").split(";") if part)
    if [float(x) for x in cam.get("center", "").split(",")] != [20.5, 14, 20]:
        fail("X-Ivr-Camera does not give the centre asked for: %r" % cam)
    served = os.path.join(args.tmp, "panned.png")
    open(served, "wb").write(png)
    batch = os.path.join(args.tmp, "panned-batch.png")
    cmd = MPI + ["-np", "2", args.ivr, args.volume, "--view", "-40,10", "--zoom", "2",
                 "--center", "20.5,14,20", "--size", "200x120", "--tf", "hot", "--step", "0.7",
                 "--no-shade", "-o", batch]
    subprocess.run(cmd, check=True, timeout=120, stdout=subprocess.DEVNULL)
    r = subprocess.run([args.compare, served, batch, "--max-diff", "0"], capture_output=True,
                       text=True)
    if r.returncode != 0:
        fail("the panned frame differs from the batch image with --center: " + r.stdout + r.stderr)
    status, _, other = s.frame(dict(params, center=[21.5, 14, 20]))
    open(os.path.join(args.tmp, "panned-other.png"), "wb").write(other)
    r = subprocess.run([args.compare, os.path.join(args.tmp, "panned-other.png"), batch,
                        "--max-diff", "0"], capture_output=True, text=True)
    if r.returncode == 0:
        fail("a frame panned one unit away compared equal to the batch image")
    status, _, _ = s.frame({"center": None, "width": 64, "height": 64})
    if status != 200:
        fail("\"center\": null answered %d" % status)
    print("ok: a frame with \"center\" == the batch PNG with --center pixel for pixel")


def check_failure_in_pieces(args):
    """A rank that fails before its render still joins the pieces'
    agreement: a frame rendered in pieces with rank 1's render failing is
    answered 500 (another rank failed), rank 0's stderr has rank 1's
    message, and every rank ends, non-zero."""
    env = dict(os.environ, IVR_INJECT_FAILURE="render:1")
    s = Server(args.ivr, args.volume, 2, ["--size", "64x64"],
               os.path.join(args.tmp, "cancel-failure.log"), env=env)
    try:
        status, _, data = s.frame({"width": 600, "height": 560, "step": 1}, timeout=60)
        if status != 500 or "another rank" not in json.loads(data).get("error", ""):
            fail("a frame in pieces with rank 1 failing answered %d %r" % (status, data[:200]))
        try:
            rc = s.proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            fail("the ranks did not end after a failure in a frame rendered in pieces")
        if rc == 0:
            fail("the job ended with status 0 after a failed frame")
        log = open(s.log.name).read()
        if log.count("injected failure at render on rank 1") != 1:
            fail("rank 1's message is not in the log once (log %s)" % s.log.name)
    finally:
        s.kill()
    print("ok: rank 1 failing in a frame rendered in pieces: 500, its message once on stderr, "
          "every rank ended (status %d)" % rc)


def main():
    args = script_args(compare=True)
    s = Server(args.ivr, args.volume, 2, ["--size", "64x64", "--serve-max-samples", "1e11"],
               os.path.join(args.tmp, "cancel-server.log"))
    try:
        check_pieces_equal_batch(s, args)
        check_pan_equal_batch(s, args)
        check_cancel_request(s)
        check_newer_frame(s)
        rc = s.quit()
        if rc != 0:
            fail("after /quit the ranks ended with status %d" % rc)
        log = open(s.log.name).read()
        if "watchdog" in log or "abort" in log.lower():
            fail("a rank reported a watchdog or an abort (log %s)" % s.log.name)
        print("ok: /quit ended every rank with status 0; no watchdog, no abort")
    finally:
        s.kill()
    check_failure_in_pieces(args)
    print("PASS")


if __name__ == "__main__":
    main()
