#!/usr/bin/env python3
"""The token can be given, and stays out of the log (tests/serve/token_source.sh):
--serve-token-file FILE (only its owner may read it) and $IVR_SERVE_TOKEN
give the token, which the job then never prints; a made token is printed
exactly once, in the URL; a file others may read, a token too short or
with a character a URL would change are refused with one clear message and
a non-zero exit. Standard library only, 127.0.0.1 only, bounded."""
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from browser import MPI, Server, fail, script_args  # noqa: E402  (the server driver, no selenium needed)

GIVEN = "Given-token_0123456789.abc~"


def served(s, log, token, what):
    if s.request("GET", "/info")[0] != 200 or s.frame({"width": 64})[0] != 200:
        fail("%s: the given token was not accepted" % what)
    if s.request("GET", "/info", token="0" * 32)[0] != 403:
        fail("%s: another token was accepted" % what)
    rc = s.quit()
    if rc != 0:
        fail("%s: after /quit the ranks ended with status %d" % (what, rc))
    text = open(log).read()
    if token in text or "?token=TOKEN" not in text:
        fail("%s: the log shows the token, or no URL to open: %r" % (what, text[-600:]))
    print("ok: %s: the token works and is not in the log" % what)


def refused(args, flags, env, words, what):
    cmd = MPI + ["-np", "2", args.ivr, args.volume, "--serve", "0"] + flags
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=90, env=env)
    if r.returncode == 0 or words not in r.stderr:
        fail("%s: exit %d, stderr %r lacks %r" % (what, r.returncode, r.stderr[-600:], words))
    print("ok: %s refused: %s" % (what, [l for l in r.stderr.splitlines() if words in l][0]))


def main():
    args = script_args()
    env = dict(os.environ)
    env.pop("IVR_SERVE_TOKEN", None)
    path = os.path.join(args.tmp, "token.txt")
    with open(path, "w") as f:
        f.write(GIVEN + "\n")
    os.chmod(path, 0o600)
    log = os.path.join(args.tmp, "token-file.log")
    s = Server(args.ivr, args.volume, 2, ["--size", "64x64", "--serve-token-file", path], log,
               token=GIVEN, env=env)
    try:
        served(s, log, GIVEN, "--serve-token-file")
    finally:
        s.kill()
    log = os.path.join(args.tmp, "token-env.log")
    s = Server(args.ivr, args.volume, 2, ["--size", "64x64"], log, token=GIVEN,
               env=dict(env, IVR_SERVE_TOKEN=GIVEN))
    try:
        served(s, log, GIVEN, "$IVR_SERVE_TOKEN")
    finally:
        s.kill()
    log = os.path.join(args.tmp, "token-made.log")
    s = Server(args.ivr, args.volume, 2, ["--size", "64x64"], log, env=env)
    try:
        s.frame({"width": 64})
        s.request("POST", "/frame", {"width": 3})
        if s.quit() != 0:
            fail("a made token: /quit did not end every rank with status 0")
        count = open(log).read().count(s.token)
        if count != 1:
            fail("a made token appears %d times in the log, not once" % count)
        print("ok: a made token is printed once, in the URL")
    finally:
        s.kill()
    os.chmod(path, 0o644)
    refused(args, ["--serve-token-file", path], env, "others may read it (mode 0644): chmod 600",
            "a token file others may read")
    os.chmod(path, 0o600)
    with open(path, "w") as f:
        f.write("short\n")
    refused(args, ["--serve-token-file", path], env, "the token has 5 characters; give 16 to 128",
            "a short token")
    refused(args, [], dict(env, IVR_SERVE_TOKEN="a token with spaces in it"),
            "IVR_SERVE_TOKEN: character 2 of the token", "a token with a space")
    refused(args, ["--serve-token-file", os.path.join(args.tmp, "none.txt")], env,
            "none.txt: No such file or directory", "a missing token file")
    print("PASS")


if __name__ == "__main__":
    main()
