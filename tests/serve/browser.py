#!/usr/bin/env python3
"""Drives `mpirun -np 2 ivr VOLUME --serve 0` from headless chromium and from
plain HTTP: the checks of tests/serve/browser.sh, or with --bench the timings
of tools/bench-serve.sh. Every wait is bounded; the server is stopped on the
way out whatever happens."""
import argparse
import hashlib
import http.client
import json
import math
import os
import re
import statistics
import struct
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request

MPI = ["mpirun", "--oversubscribe", "--mca", "btl", "self,vader"]


def fail(msg):
    print("FAIL: " + msg)
    sys.exit(1)


def script_args(compare=False):
    """The arguments every tests/serve/*.sh gives its script: the ivr binary,
    the volume and the scratch folder (and ivr-compare where it is needed)."""
    p = argparse.ArgumentParser()
    p.add_argument("--ivr", required=True)
    if compare:
        p.add_argument("--compare", required=True)
    p.add_argument("--volume", required=True)
    p.add_argument("--tmp", required=True)
    return p.parse_args()


class Server:
    """One ivr --serve job on 127.0.0.1; rank 0 prints the URL with its token."""

    def __init__(self, ivr, volume, ranks, flags, log, token=None, env=None):
        """token: the token given by --serve-token-file or $IVR_SERVE_TOKEN
        (the URL then shows TOKEN in its place)."""
        self.log = open(log, "w")
        cmd = MPI + ["-np", str(ranks), ivr, volume, "--serve", "0"] + flags
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=self.log, text=True,
                                     env=env)
        deadline = time.time() + 100
        self.url = None
        while time.time() < deadline and self.url is None:
            line = self.proc.stdout.readline()
            if not line:
                break
            self.log.write(line)
            m = re.search(r"(http://127\.0\.0\.1:(\d+)/\?token=([A-Za-z0-9._~-]+))", line)
            if m:
                self.url, self.port, self.token = m.group(1), int(m.group(2)), m.group(3)
                if token:
                    self.token = token
                    self.url = self.url.replace("token=TOKEN", "token=" + token)
        if self.url is None:
            self.kill()
            fail("ivr --serve printed no URL (log: %s)" % log)
        # Keep draining stdout so that rank 0 never blocks on a full pipe.
        threading.Thread(target=self._drain, daemon=True).start()

    def _drain(self):
        for line in self.proc.stdout:
            self.log.write(line)
            self.log.flush()

    def request(self, method, path, body=None, token=True, headers=None, timeout=90):
        """(status, headers, bytes) of one request; the path goes out as is."""
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=timeout)
        h = dict(headers or {})
        if token is True:
            h["X-Ivr-Token"] = self.token
        elif token:
            h["X-Ivr-Token"] = token
        if isinstance(body, (dict, list)):
            body = json.dumps(body)
        conn.request(method, path, body=body, headers=h)
        r = conn.getresponse()
        data = r.read()
        conn.close()
        return r.status, dict(r.getheaders()), data

    def frame(self, params, timeout=90):
        return self.request("POST", "/frame", params, timeout=timeout)

    def quit(self, timeout=60):
        status, _, _ = self.request("POST", "/quit")
        if status != 200:
            fail("POST /quit answered %d" % status)
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            fail("the ranks did not end within %d s of /quit" % timeout)

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    for a in ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
              "--window-size=1400,1200", "--no-first-run", "--disable-extensions",
              "--disable-background-networking", "--disable-component-update"]:
        opts.add_argument(a)
    opts.binary_location = "/usr/bin/chromium"
    return webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=opts)


def wait_for(what, test, timeout=60, step=0.05):
    deadline = time.time() + timeout
    while time.time() < deadline:
        v = test()
        if v:
            return v
        time.sleep(step)
    fail("timed out waiting for " + what)


def frames(d):
    return d.execute_script("return window.ivr.frames")


def last_frame(d):
    return d.execute_script("return window.ivr.last")


def wait_rest_frame(d, after):
    """Waits for the full-size frame at rest (the refinement's last) drawn
    after frame count `after`."""
    wait_for("a frame at rest", lambda: frames(d) > after and last_frame(d)["final"]
             and not d.execute_script("return inflight || wanted !== null"))
    return frames(d)


def canvas_digest(d):
    url = d.execute_script("return document.getElementById('image').toDataURL('image/png')")
    return hashlib.sha256(url.encode()).hexdigest()


def drag(d, steps, dx, pause):
    from selenium.webdriver.common.action_chains import ActionChains

    canvas = d.find_element("id", "image")
    chain = ActionChains(d, duration=10).move_to_element(canvas).click_and_hold()
    for _ in range(steps):
        chain = chain.move_by_offset(dx, 0).pause(pause)
    chain.release().perform()


# ---- the test ----


def check_access(s):
    for path, token in [("/info", False), ("/info", "0" * 32), ("/alive", False),
                        ("/info?token=" + "f" * 32, False)]:
        status, _, _ = s.request("GET", path, token=token)
        if status != 403:
            fail("GET %s with token %r answered %d, not 403" % (path, token, status))
    # The page holds no data: it loads without the token (after a reload
    # it finds the token in sessionStorage).
    status, _, page = s.request("GET", "/", token=False)
    if status != 200 or b"sessionStorage" not in page:
        fail("GET / without the token answered %d" % status)
    status, _, _ = s.request("POST", "/frame", {"width": 64}, token=False)
    if status != 403:
        fail("POST /frame without the token answered %d, not 403" % status)
    status, _, _ = s.request("POST", "/quit", token=False)
    if status != 403:
        fail("POST /quit without the token answered %d, not 403" % status)
    print("ok: no token, wrong token: 403")


def check_bad_requests(s):
    bad = [
        ("POST", "/frame", "{not json", 400),
        ("POST", "/frame", "[1, 2]", 400),
        ("POST", "/frame", {"colour": 1}, 400),
        ("POST", "/frame", {"width": 9000}, 400),
        ("POST", "/frame", {"width": 8192, "height": 8193}, 400),
        ("POST", "/frame", {"step": 0}, 400),
        ("POST", "/frame", {"step": -1}, 400),
        ("POST", "/frame", {"width": "64"}, 400),
        ("POST", "/frame", {"preset": "../../etc/passwd"}, 400),
        ("POST", "/frame", {"points": [[0, 0, 0, 0, 0], [0, 1, 1, 1, 1]]}, 400),
        ("POST", "/frame", {"preset": "hot", "points": [[0, 0, 0, 0, 0]]}, 400),
        ("POST", "/frame", json.dumps({"zoom": 1, "pad": "x" * 70000}), 413),
        ("GET", "/../../etc/passwd", None, 404),
        ("GET", "/frame/../info/..%2f..%2fetc/passwd", None, 404),
        ("GET", "/web/index.html", None, 404),
        ("GET", "/frame", None, 405),
        ("DELETE", "/info", None, 405),
    ]
    for method, path, body, want in bad:
        status, _, data = s.request(method, path, body)
        if status != want:
            fail("%s %s %.60r answered %d (%r), not %d" % (method, path, body, status, data[:80], want))
        status, _, _ = s.request("GET", "/alive")
        if status != 200:
            fail("the server stopped answering after %s %s" % (method, path))
    print("ok: %d bad requests refused with 4xx, the server kept answering" % len(bad))


def check_two_clients(s):
    statuses = []

    def client(k):
        # As the page does: a request that another client's newer one
        # superseded in the queue (409) is sent again.
        for i in range(3):
            for attempt in range(10):
                st, _, _ = s.frame({"azimuth": 10 * k + i, "width": 96, "height": 96})
                if st != 409:
                    break
            statuses.append(st)

    threads = [threading.Thread(target=client, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    if statuses != [200] * 6:
        fail("two clients at once got %r" % statuses)
    print("ok: two clients at once, frames serialized")


def check_batch_equal(s, args):
    params = {"azimuth": 30, "elevation": 20, "zoom": 1.3, "width": 200, "height": 160,
              "preset": "hot", "step": 0.7, "shade": False}
    status, headers, png = s.frame(params)
    if status != 200 or headers.get("Content-Type") != "image/png":
        fail("the fixed frame answered %d %s" % (status, headers.get("Content-Type")))
    served = os.path.join(args.tmp, "served.png")
    open(served, "wb").write(png)
    batch = os.path.join(args.tmp, "batch.png")
    cmd = MPI + ["-np", "2", args.ivr, args.volume, "--view", "30,20", "--zoom", "1.3",
                 "--size", "200x160", "--tf", "hot", "--step", "0.7", "--no-shade", "-o", batch]
    subprocess.run(cmd, check=True, timeout=120, stdout=subprocess.DEVNULL)
    r = subprocess.run([args.compare, served, batch, "--max-diff", "0"], capture_output=True,
                       text=True)
    if r.returncode != 0:
        fail("served and batch images differ: " + r.stdout + r.stderr)
    # The comparison can fail: one degree of azimuth away is another image.
    status, _, other = s.frame(dict(params, azimuth=31))
    open(os.path.join(args.tmp, "other.png"), "wb").write(other)
    r = subprocess.run([args.compare, os.path.join(args.tmp, "other.png"), batch, "--max-diff",
                        "0"], capture_output=True, text=True)
    if r.returncode == 0:
        fail("a frame one degree away compared equal to the batch image")
    print("ok: served frame == batch PNG pixel for pixel (ivr-compare --max-diff 0)")


def check_page(s):
    d = browser()
    try:
        d.set_script_timeout(30)
        d.get(s.url)
        n = wait_rest_frame(d, 0)
        if d.execute_script("return location.search") != "" or d.execute_script(
                "return sessionStorage.getItem('ivr-token')") != s.token:
            fail("after the first load the address bar still reads %r"
                 % d.execute_script("return location.href"))
        d.refresh()
        n = wait_rest_frame(d, 0)
        if "token" in d.current_url:
            fail("the reloaded page's address has the token: %r" % d.current_url)
        print("ok: the page moved the token out of the address bar; a reload still draws")
        first = canvas_digest(d)
        if first == canvas_digest_blank(d):
            fail("the first frame is blank")
        drag(d, 8, 12, 0.06)
        n = wait_rest_frame(d, n)
        moved = canvas_digest(d)
        if moved == first:
            fail("dragging did not change the image")
        lat = d.execute_script("return window.ivr.latencies")
        small = [r for r in lat if r["moving"]]
        if not small or any(r["timing"]["width"] >= 128 for r in small):
            fail("no reduced-size frames while dragging: %r" % [r["timing"]["width"] for r in lat])
        print("ok: a drag changed the image (%d reduced-size frames while moving)" % len(small))
        render = d.find_element("id", "t-render").text
        size = d.find_element("id", "f-size").text
        image_bytes = d.find_element("id", "b-image").text.replace(",", "")
        # The full frame: the longer side the command line's 128, the shape
        # the view box's (fills the window at its aspect ratio).
        w, h = [int(x) for x in size.split("\u00d7")] if "\u00d7" in size else (0, 0)
        bw, bh = d.execute_script("const r = document.getElementById('image')"
                                  ".getBoundingClientRect(); return [r.width, r.height]")
        if not re.fullmatch(r"\d+\.\d ms", render) or max(w, h) != 128 or int(image_bytes) <= 0 \
                or abs(w / h - bw / bh) > 0.02:
            fail("the timing panel reads render=%r size=%r bytes=%r (view box %gx%g)"
                 % (render, size, image_bytes, bw, bh))
        print("ok: timing panel: render %s, %s bytes, %s" % (render, image_bytes, size))
        d.find_element("id", "tint").click()
        n = wait_rest_frame(d, n)
        tinted = canvas_digest(d)
        d.find_element("id", "tint").click()
        n = wait_rest_frame(d, n)
        if tinted == moved or canvas_digest(d) != moved:
            fail("the rank tint did not change the image, or did not go away")
        print("ok: the rank tint changes the image and goes away")
        check_page_limits(d)
        return d
    except BaseException:
        d.quit()
        raise


def set_downloads(d, folder):
    for cmd in ["Browser.setDownloadBehavior", "Page.setDownloadBehavior"]:
        try:
            d.execute_cdp_cmd(cmd, {"behavior": "allow", "downloadPath": folder})
            return
        except Exception:  # the older command where the newer is missing
            continue
    fail("chromium takes no download folder")


def axes_drawn(d):
    return d.execute_script(
        "const c = document.getElementById('axes'); const p = c.getContext('2d')"
        ".getImageData(0, 0, c.width, c.height).data; let n = 0;"
        "for (let i = 3; i < p.length; i += 4) if (p[i]) n++; return n")


def check_viewer(s, d, tmp):
    """The viewer's controls: pan, the axes, the keys, the screenshot, the
    refinement, a resize, the tint's legend."""
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.keys import Keys

    n = frames(d)
    before = canvas_digest(d)
    canvas = d.find_element("id", "image")
    ActionChains(d, duration=10).move_to_element(canvas).key_down(Keys.SHIFT).click_and_hold() \
        .move_by_offset(30, 0).pause(0.05).move_by_offset(30, 10).pause(0.05).release() \
        .key_up(Keys.SHIFT).perform()
    n = wait_rest_frame(d, n)
    center = d.execute_script("return state.center")
    if not center or canvas_digest(d) == before:
        fail("a shift-drag did not pan (center %r)" % center)
    print("ok: shift-drag pans (center %s) and changes the image" % ["%.2f" % c for c in center])
    if axes_drawn(d) < 20:
        fail("the orientation axes are not drawn")
    print("ok: the orientation axes are drawn")
    body = d.find_element("tag name", "body")
    body.send_keys("?")
    if not d.find_element("id", "help").is_displayed():
        fail("? did not show the help")
    body.send_keys(Keys.ESCAPE)
    if d.find_element("id", "help").is_displayed():
        fail("Esc did not close the help")
    zoom = d.execute_script("return state.zoom")
    body.send_keys("+")
    n = wait_rest_frame(d, n)
    shade = d.execute_script("return state.shade")
    body.send_keys("s")
    n = wait_rest_frame(d, n)
    if d.execute_script("return state.zoom") <= zoom or d.execute_script("return state.shade") == shade:
        fail("+ or s did nothing")
    body.send_keys("r")
    n = wait_rest_frame(d, n)
    if d.execute_script("return state.center") is not None or d.execute_script(
            "return state.zoom") != zoom:
        fail("r did not reset zoom and pan")
    print("ok: keys ? Esc + s r (help, zoom, shading, reset)")
    # The refinement: at rest 256, 512, then the full 768 (longer sides);
    # with no estimate yet of how long the full frame takes (the page skips
    # the steps for a frame it expects within 0.4 s).
    d.execute_script("window.ivr.sizes = []; samplesPerSecond = 0; state.size = 768; sizeCanvas();"
                     "moving = false; want()")
    n = wait_rest_frame(d, n)
    sides = [max(w, h) for w, h, _ in d.execute_script("return window.ivr.sizes")]
    if sides != [256, 512, 768]:
        fail("the refinement drew longer sides %r, not [256, 512, 768]" % sides)
    print("ok: refinement at rest: longer sides %r, each drawn" % sides)
    # The screenshot: the full-resolution PNG as a file.
    folder = os.path.join(tmp, "downloads")
    os.makedirs(folder, exist_ok=True)
    set_downloads(d, folder)
    d.find_element("id", "screenshot").click()
    w, h = last_frame(d)["timing"]["width"], last_frame(d)["timing"]["height"]
    path = os.path.join(folder, "ivr-%dx%d.png" % (w, h))
    wait_for("the screenshot file", lambda: os.path.exists(path) and os.path.getsize(path) > 0,
             timeout=20)
    data = open(path, "rb").read()
    if data[:8] != b"\x89PNG\r\n\x1a\n" or struct.unpack(">II", data[16:24]) != (w, h):
        fail("the screenshot %s is not a %dx%d PNG" % (path, w, h))
    print("ok: the screenshot saved %s (%dx%d PNG)" % (os.path.basename(path), w, h))
    # A resize: the full frame follows the window's shape.
    d.execute_script("state.size = 'window'; sizeCanvas(); want()")
    d.set_window_size(1920, 1080)
    wait_for("a frame after the resize", lambda: frames(d) > n and last_frame(d)["final"] and
             last_frame(d)["timing"]["width"] > 1.2 * last_frame(d)["timing"]["height"] and
             not d.execute_script("return inflight || wanted !== null"), timeout=60)
    n = frames(d)
    t = last_frame(d)["timing"]
    print("ok: at 1920x1080 the full frame is %dx%d (non-square, the view box's shape)"
          % (t["width"], t["height"]))
    d.set_window_size(1400, 1200)
    d.execute_script("state.size = 128; sizeCanvas(); moving = false; want()")
    n = wait_rest_frame(d, n)
    # The tint's legend, by rank and by group.
    d.find_element("id", "tint").click()
    n = wait_rest_frame(d, n)
    rows = len(d.find_elements("css selector", "#legend div"))
    by_rank = canvas_digest(d)
    d.execute_script("const b = document.getElementById('tint-by'); b.value = 'member';"
                     "b.dispatchEvent(new Event('change'))")
    n = wait_rest_frame(d, n)
    members = len(d.find_elements("css selector", "#legend div"))
    info = json.loads(s.request("GET", "/info")[2])
    if rows != info["ranks"] or members != info["members"]:
        fail("the legend has %d rows by rank, %d by member (ranks %d, members %d)"
             % (rows, members, info["ranks"], info["members"]))
    if info["members"] > 1 and canvas_digest(d) == by_rank:
        fail("tint by member looks like tint by rank")
    d.execute_script("const b = document.getElementById('tint-by'); b.value = 'rank';"
                     "b.dispatchEvent(new Event('change'))")
    d.find_element("id", "tint").click()
    n = wait_rest_frame(d, n)
    print("ok: the tint's legend: %d rows by rank, %d by member" % (rows, members))


def check_page_limits(d):
    """A step out of the field's bounds is not sent; a frame the server
    refuses (422) shows the server's message."""
    before = d.execute_script("return window.ivr.frames + window.ivr.errors.length")
    step = d.find_element("id", "step")
    step.clear()
    step.send_keys("0.001")
    d.execute_script("document.getElementById('step').dispatchEvent(new Event('change'))")
    message = d.find_element("id", "message").text
    if "step must be a number from 0.05 to 8" not in message:
        fail("step 0.001 in the field: the page says %r" % message)
    if d.execute_script("return inflight || wanted !== null") or d.execute_script(
            "return window.ivr.frames + window.ivr.errors.length") != before:
        fail("step 0.001 in the field was sent")
    d.execute_script("wanted = {params: Object.assign(frameParams(), {step: 1e-6}),"
                     " event: performance.now(), moving: false}; send();")
    wait_for("the refusal of step 1e-6", lambda: d.execute_script("return window.ivr.errors.length"))
    message = d.find_element("id", "message").text
    errors = d.execute_script("return window.ivr.errors")
    if not errors[0].startswith("422 ") or "--serve-max-samples" not in message:
        fail("a frame at step 1e-6: errors %r, the page says %r" % (errors, message))
    print("ok: step 0.001 in the field is not sent; the server's refusal of step 1e-6 is shown")


def check_backoff(s, d):
    """Three clients asking at once do not busy-loop on 409: the page and
    two scripted clients that, as the page once did, ask again at once on
    409, each wanting a new slow frame all the time for 4 s. The page is
    superseded again and again (the check could fail), yet sends a bounded
    number of requests (without its backoff, hundreds a second)."""
    params = {"width": 384, "height": 384, "step": 0.2}
    stop = time.time() + 4
    sent = [0, 0]

    def client(k):
        while time.time() < stop and sent[k] < 3000:  # bounded in count and time
            sent[k] += 1
            s.frame(dict(params, azimuth=sent[k]))

    d.execute_script("window.ivr.requests = 0; window.ivr.conflicts = 0; state.size = 384;"
                     "state.step = 0.2; sizeCanvas(); window.keep = setInterval(() => {"
                     "moving = false; state.azimuth += 1; want(); }, 50);")
    threads = [threading.Thread(target=client, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    requests, conflicts = d.execute_script("clearInterval(window.keep); state.size = 128;"
                                           "state.step = 0.5; sizeCanvas();"
                                           "return [window.ivr.requests, window.ivr.conflicts]")
    wait_for("the page to settle", lambda: not d.execute_script("return inflight || wanted !== null"))
    print("4 s against two clients that re-ask at once (%d and %d requests): the page sent %d "
          "requests, %d answered 409" % (sent[0], sent[1], requests, conflicts))
    if conflicts < 3:
        fail("the page was superseded only %d times: the check below proves nothing" % conflicts)
    if requests > 100:
        fail("the page busy-loops on 409: %d requests in 4 s" % requests)
    print("ok: the page backs off on 409")


def canvas_digest_blank(d):
    return hashlib.sha256(d.execute_script(
        "const c = document.createElement('canvas'); const i = document.getElementById('image');"
        "c.width = i.width; c.height = i.height; return c.toDataURL('image/png')").encode()).hexdigest()


def run_test(args):
    s = Server(args.ivr, args.volume, 2, ["--size", "128x128", "--tf", "hot"],
               os.path.join(args.tmp, "server.log"))
    d = None
    try:
        check_access(s)
        d = check_page(s)
        check_viewer(s, d, args.tmp)
        check_backoff(s, d)
        check_bad_requests(s)
        check_two_clients(s)
        check_batch_equal(s, args)
        rc = s.quit()
        if rc != 0:
            fail("after /quit the ranks ended with status %d" % rc)
        wait_for("the page to say the server is gone",
                 lambda: d.find_element("id", "gone").is_displayed(), timeout=10)
        print("ok: /quit ended every rank with status 0; the page says the server is gone")
    finally:
        if d:
            d.quit()
        s.kill()
    check_series_play(args)
    # Ctrl-C in a terminal sends SIGINT to rank 0 too: it ends every rank
    # cleanly. (mpirun itself answers SIGINT by killing the job, status 1.)
    s = Server(args.ivr, args.volume, 2, ["--size", "64x64"], os.path.join(args.tmp, "sigint.log"))
    try:
        if s.frame({"width": 64})[0] != 200:
            fail("no frame before SIGINT")
        os.kill(rank_zero_pid(s.proc.pid), 2)
        rc = s.proc.wait(timeout=60)
        if rc != 0:
            fail("after SIGINT mpirun ended with status %d (log %s)" % (rc, s.log.name))
        print("ok: SIGINT ended every rank with status 0")
    finally:
        s.kill()
    print("PASS")


def check_series_play(args):
    """A time series (--steps): Play walks the steps at the frame rate,
    each drawn (a step's image differs from the last), Pause stops."""
    for k, scene in enumerate(["default", "plate", "plate"]):
        subprocess.run([sys.executable, "tests/mpi/make_volume.py",
                        os.path.join(args.tmp, "step_%d.nrrd" % k), "48", "40", "36"] +
                       (["--scene", "plate"] if scene == "plate" else []), check=True,
                       stdout=subprocess.DEVNULL, timeout=60)
    s = Server(args.ivr, os.path.join(args.tmp, "step_%d.nrrd"), 2,
               ["--steps", "0:2", "--size", "96x96"], os.path.join(args.tmp, "series.log"))
    d = browser()
    try:
        d.set_script_timeout(30)
        d.get(s.url)
        n = wait_rest_frame(d, 0)
        if not d.find_element("id", "play").is_displayed():
            fail("a series has no Play button")
        first = canvas_digest(d)
        d.execute_script("document.getElementById('fps').value = '10'")
        d.find_element("id", "play").click()
        seen = set()
        wait_for("Play to show steps 1 and 2", lambda: seen.add(
            d.execute_script("return state.time")) or {1, 2} <= seen, timeout=60, step=0.02)
        d.find_element("id", "play").click()
        wait_for("the last step drawn", lambda: not d.execute_script(
            "return inflight || wanted !== null") and last_frame(d)["final"], timeout=30)
        stopped = d.execute_script("return state.time")
        time.sleep(0.5)
        if d.execute_script("return state.time") != stopped or frames(d) <= n:
            fail("Pause did not stop the series, or Play drew nothing")
        # Steps 1 and 2 are another volume than step 0.
        if (canvas_digest(d) == first) != (stopped == 0):
            fail("stopped on step %d, the image is %s step 0's" %
                 (stopped, "still" if stopped else "not"))
        print("ok: Play walked the series' steps (%s), Pause stopped on step %d"
              % (sorted(seen), stopped))
        check_step_histograms(s, d, args, stopped)
        rc = s.quit()
        if rc != 0:
            fail("the series server ended with status %d" % rc)
    finally:
        d.quit()
        s.kill()


def nrrd_u8_voxels(path):
    """(nx, ny, nz) and the voxels of an attached raw uint8 NRRD (make_volume.py's)."""
    with open(path, "rb") as f:
        head, _, body = f.read().partition(b"\n\n")
    sizes = [l for l in head.decode().splitlines() if l.startswith("sizes: ")][0]
    return [int(v) for v in sizes.split()[1:]], body


def expected_histogram(path, lo, hi, bins=128):
    """The editor's histogram as docs/browser.md states it: the values in
    [lo, hi] of up to 32 evenly spaced z-planes, in equal bins."""
    (nx, ny, nz), v = nrrd_u8_voxels(path)
    planes = min(nz, 32)
    counts = [0] * bins
    scale = bins / (hi - lo)
    for k in range(planes):
        z = k * nz // planes
        for x in v[z * nx * ny:(z + 1) * nx * ny]:
            if lo <= x <= hi:
                counts[min(int((x - lo) * scale), bins - 1)] += 1
    return counts


def check_step_histograms(s, d, args, stopped):
    """Each step's frame carries that step's histogram (X-Ivr-Histogram) over
    the first step's range; step 0's equals GET /info's; the page draws the
    shown step's."""
    _, _, body = s.request("GET", "/info")
    info = json.loads(body)
    lo, hi = info["data_range"]
    want = [expected_histogram(os.path.join(args.tmp, "step_%d.nrrd" % k), lo, hi)
            for k in range(3)]
    if [round(n) for n in info["histogram"]] != want[0]:
        fail("GET /info's histogram is not step 0's")
    for k in (2, 0, 1):
        status, headers, _ = s.frame({"width": 64, "height": 64, "time": k})
        got = dict(p.split("=", 1) for p in headers.get("X-Ivr-Histogram", "").split(";") if p)
        if status != 200 or got.get("time") != str(k) or \
                [int(n) for n in got.get("bins", "").split(",") if n] != want[k]:
            fail("step %d's frame (status %d) carries X-Ivr-Histogram %r, not its histogram"
                 % (k, status, headers.get("X-Ivr-Histogram", "")[:80]))
    if want[1] == want[0]:
        fail("steps 0 and 1 have the same histogram: the check above proves nothing")
    shown = d.execute_script("return [window.ivr.histogramTime || 0, info.histogram]")
    if stopped and (shown[0] != stopped or [round(n) for n in shown[1]] != want[stopped]):
        fail("the page shows step %s's histogram on step %d" % (shown[0], stopped))
    print("ok: every step's frame carries its own histogram (step 0's equals /info's); "
          "the page draws the shown step's")
    note = d.find_element("id", "interleave").text
    want_note = "interleaving factor i = %d (2 ranks allow 0, 1)" % round(math.log2(info["members"]))
    if not note.startswith(want_note) or "restart ivr with -i K" not in note:
        fail("the interleaving note reads %r" % note)
    print("ok: the page states the interleaving factor and why it is fixed")


def rank_zero_pid(mpirun):
    """The child of this test's own mpirun that is rank 0."""
    children = open("/proc/%d/task/%d/children" % (mpirun, mpirun)).read().split()
    for pid in children:
        env = open("/proc/%s/environ" % pid, "rb").read().split(b"\0")
        if b"OMPI_COMM_WORLD_RANK=0" in env:
            return int(pid)
    fail("rank 0 is not a child of mpirun %d" % mpirun)


# ---- the benchmark ----


def percentile(xs, p):
    xs = sorted(xs)
    k = (len(xs) - 1) * p / 100
    lo = int(k)
    return xs[lo] + (xs[min(lo + 1, len(xs) - 1)] - xs[lo]) * (k - lo)


def batch_frame_seconds(args, side):
    out = os.path.join(args.tmp, "bench-batch.png")
    cmd = MPI + ["-np", str(args.ranks), args.ivr, args.volume, "--args", args.flags, "--size",
                 "%dx%d" % (side, side), "--frames", "6", "--orbit", "10", "-o", out]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=True)
    times = [float(m) for m in re.findall(r"frame \d+/\d+: ([0-9.]+) s", r.stdout)]
    return statistics.median(times[1:])


def cpu_name():
    for line in open("/proc/cpuinfo"):
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return "unknown"


def load_average():
    return "%.2f %.2f %.2f" % os.getloadavg()


def run_bench(args):
    """Input to drawn while dragging (median, worst, frames/s) and the time
    from the release of a drag to the full frame drawn (the refinement's
    last step), in a square view box of SIDE x SIDE pixels."""
    side = args.size
    print("cpu: %s, %d cores; %d ranks; %s; load average at start %s"
          % (cpu_name(), os.cpu_count(), args.ranks, os.path.basename(args.volume), load_average()))
    batch = batch_frame_seconds(args, side)
    s = Server(args.ivr, args.volume, args.ranks, ["--args", args.flags, "--size",
                                                   "%dx%d" % (side, side)],
               os.path.join(args.tmp, "bench-server.log"))
    d = browser()
    try:
        d.set_script_timeout(60)
        d.get(s.url)
        # A square view box: the full frame is SIDE x SIDE.
        d.execute_script("image.style.width = image.style.height = '900px'")
        wait_for("a square full frame", lambda: frames(d) > 0 and last_frame(d)["final"] and
                 last_frame(d)["timing"]["width"] == side == last_frame(d)["timing"]["height"] and
                 not d.execute_script("return inflight || wanted !== null"), timeout=120)
        n = frames(d)
        d.execute_script("window.ivr.latencies = []")
        t0 = time.time()
        drag(d, args.drag_steps, 4, 0.03)
        drag_s = time.time() - t0
        n = wait_rest_frame(d, n)
        moving = [r for r in d.execute_script("return window.ivr.latencies") if r["moving"]]
        release, waits = [], []
        for _ in range(args.rest_frames):
            drag(d, 6, 5, 0.03)
            n = wait_rest_frame(d, n)
            release.append(d.execute_script("return window.ivr.last.drawn - window.ivr.lastInput"))
            waits.append(d.execute_script("return window.ivr.last.drawn - window.ivr.last.latency"
                                          " - window.ivr.lastInput"))
        last = last_frame(d)
        span = (moving[-1]["drawn"] - moving[0]["drawn"]) / 1000 if len(moving) > 1 else 0
        ml = [r["latency"] for r in moving]
        fps = (len(moving) - 1) / span if span else 0
        print("dragging: %d frames of %dx%d JPEG over %.2f s: %.1f frames/s; input to drawn "
              "median %.1f ms, worst %.1f ms" % (len(moving), moving[0]["timing"]["width"],
                                                 moving[0]["timing"]["height"], span, fps,
                                                 statistics.median(ml), max(ml)))
        full_s = statistics.median(release) / 1000
        print("release to the full %dx%d PNG drawn (refinement 256, 512, %d; the 150 ms rest "
              "included): median %.0f ms, worst %.0f ms over %d drags (render %.1f ms of the "
              "last)" % (side, side, side, 1000 * full_s, max(release), len(release),
                         1000 * last["timing"]["render"]))
        t = last["timing"]
        print("the last full frame: render %.0f ms, composite %.0f ms, gather %.0f ms, encode "
              "%.0f ms, server %.0f ms, network %.0f ms, %d bytes" %
              (1000 * t["render"], 1000 * t["composite"], 1000 * t["gather"], 1000 * t["encode"],
               1000 * t["server"], 1000 * last["network"], t["bytes"]))
        steps = d.execute_script("return window.ivr.latencies.slice(-3).map(r => "
                                 "[r.timing.width, r.timing.server])")
        print("of which from the last input to the view's rest (the 150 ms pause, a drag frame "
              "in flight): median %.0f ms" % statistics.median(waits))
        print("the last refinement's steps (side, server ms): %s"
              % ", ".join("%d %.0f" % (w, 1000 * sv) for w, sv in steps))
        print("batch frame %dx%d (median of --frames 6): %.1f ms" % (side, side, 1000 * batch))
        print("goal >= 15 frames/s dragging: %s; full frame <= 1 s after release: %s"
              % ("met" if fps >= 15 else "NOT met", "met" if full_s <= 1 else "NOT met"))
        print("(drag input lasted %.2f s; load average at end %s)" % (drag_s, load_average()))
    finally:
        d.quit()
        try:
            s.quit()
        finally:
            s.kill()


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--ivr", required=True)
    p.add_argument("--compare")
    p.add_argument("--volume", required=True)
    p.add_argument("--tmp", required=True)
    p.add_argument("--bench", action="store_true")
    p.add_argument("--flags", help="--args file for the benchmark")
    p.add_argument("--size", type=int, default=1024)
    p.add_argument("--ranks", type=int, default=2)
    p.add_argument("--drag-steps", type=int, default=60)
    p.add_argument("--rest-frames", type=int, default=10)
    args = p.parse_args()
    if args.bench:
        run_bench(args)
    else:
        run_test(args)


if __name__ == "__main__":
    main()
