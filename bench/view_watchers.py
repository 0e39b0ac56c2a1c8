#!/usr/bin/env python3
"""Benchmark: does watching slow the board or lose samples?

For 0, 1 and 5 server-sent-event clients reading `pneubench view`'s stream (plus one row with
a client that connects and never reads), a fresh `pneubench board --pace realtime` runs a step
of DURATION s started through the view; the row is the board's loop lateness (p50, p99, max,
overruns, from its `stat`), the host's lost samples and queue drops, the batches the view
dropped for slow clients, and the batches each reading client got.

usage: bench/view_watchers.py [PNEUBENCH_BINARY] [DURATION_S]
"""

import json
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request

BINARY = sys.argv[1] if len(sys.argv) > 1 else "target/release/pneubench"
DURATION = float(sys.argv[2]) if len(sys.argv) > 2 else 10.0


def spawn(args, lines):
    child = subprocess.Popen(args, stdout=subprocess.PIPE, text=True)
    return child, [child.stdout.readline().strip() for _ in range(lines)]


def call(base, path, token=None, body=None):
    req = urllib.request.Request(base + path, data=body, method="POST" if body is not None else "GET")
    if token:
        req.add_header("x-pneubench-token", token)
    with urllib.request.urlopen(req, timeout=30) as r:
        return json.load(r)


def reader(host, port, counts, i, stop, read=True):
    s = socket.create_connection((host, port))
    s.sendall(b"GET /api/stream HTTP/1.1\r\nHost: x\r\n\r\n")
    if not read:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        stop.wait()
        s.close()
        return
    s.settimeout(0.5)
    buf = b""
    while not stop.is_set():
        try:
            chunk = s.recv(65536)
        except socket.timeout:
            continue
        if not chunk:
            break
        buf += chunk
        counts[i] += buf.count(b"\ndata: ") + buf.startswith(b"data: ")
        buf = buf[buf.rfind(b"\n") + 1:] if b"\n" in buf else buf
    s.close()


def one(watchers, stalled=False):
    out = tempfile.mkdtemp(prefix="pneubench-view-bench-")
    board, lines = spawn([BINARY, "board", "--listen", "127.0.0.1:0", "--pace", "realtime"], 1)
    url = lines[0].removeprefix("listening on ")
    view, lines = spawn([BINARY, "view", "--listen", "127.0.0.1:0", "--connect", url, "--out", out], 2)
    base = lines[0].removeprefix("view on ").rstrip("/")
    token = lines[1].removeprefix("token: ")
    host, port = base.removeprefix("http://").split(":")
    stop = threading.Event()
    counts = [0] * watchers
    threads = [threading.Thread(target=reader, args=(host, int(port), counts, i, stop, not stalled))
               for i in range(watchers)]
    try:
        for t in threads:
            t.start()
        time.sleep(0.5)
        body = json.dumps({"trajectory": {"kind": "step", "target_mm": 10}, "run": {"duration_s": DURATION}})
        call(base, "/api/start", token, body.encode())
        while True:
            s = call(base, "/api/status")
            if not s["running"] and s["trace"]:
                break
            time.sleep(0.2)
        time.sleep(0.3)
        s = call(base, "/api/status")
        l = s["lateness"]
        kind = "stalled" if stalled else "reading"
        per = f"{min(counts)}-{max(counts)}" if counts and not stalled else "-"
        print(f"| {watchers} {kind:8} | {l['p50_us']:6} | {l['p99_us']:7} | {l['max_us']:7} | {l['overruns']:8} "
              f"| {s['received']:8} | {s['lost']:4} | {s['host_dropped']:12} | {s['view_dropped_batches']:13} | {per:>15} |")
    finally:
        stop.set()
        for t in threads:
            t.join()
        view.kill(); board.kill(); view.wait(); board.wait()


print(f"step of {DURATION} s at 1 kHz; lateness in us (board stat, whole board life)")
print("| watchers | p50 | p99 | max | overruns | received | lost | host dropped | view dropped | batches/client |")
print("|---|---|---|---|---|---|---|---|---|---|")
for n in (0, 1, 5):
    one(n)
one(1, stalled=True)
