#!/usr/bin/env python3
"""Upload load on `lgsf serve`: many concurrent 5 MB uploads against 2 workers, and what
`GET /jobs` costs meanwhile. After `cargo build --release`:

    python3 scripts/upload_load.py [--uploads 50] [--mb 5] [--max-queued N]

Starts the release binary (SQLite, local store, `--workers 2`) on a free port, posts the
uploads all at once from as many threads (an XYZ cloud of about `--mb` MB, `tiny` preset),
while one more thread lists jobs (`GET /jobs?limit=20`) back to back. Every upload must be
answered 202, or 503 with `Retry-After` (queue full); a 5xx other than that, another
status or a dropped connection is a failure. Prints the answers, the upload times and the
`GET /jobs` latency percentiles; exits 1 on any failure. Accepted jobs are cancelled at
the end.
"""
import argparse
import json
import os
import statistics
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from queue_bench import ROOT, Host, cloud, multipart, request  # noqa: E402

PARAMS = json.dumps({"preset": "tiny", "max_iter": 200, "tasks": ["normals"]})


def upload(base, body, content_type):
    """POST /jobs; (status, Retry-After or None, seconds), status 0 for a dropped connection."""
    started = time.time()
    req = urllib.request.Request(base + "/jobs", data=body, method="POST", headers={"Content-Type": content_type})
    try:
        with urllib.request.urlopen(req, timeout=300) as response:
            response.read()
            return response.status, response.headers.get("Retry-After"), time.time() - started
    except urllib.error.HTTPError as e:
        e.read()
        return e.code, e.headers.get("Retry-After"), time.time() - started
    except OSError as e:
        return 0, str(e), time.time() - started


def percentile(values, p):
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(p / 100 * (len(ordered) - 1))))]


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--uploads", type=int, default=50)
    parser.add_argument("--mb", type=float, default=5.0)
    parser.add_argument("--max-queued", type=int, default=None)
    args = parser.parse_args()
    lgsf = os.path.join(ROOT, "target", "release", "lgsf")
    data = cloud(n=int(args.mb * 1e6 / 25), seed=1)
    body, content_type = multipart(data, PARAMS)
    extra = ["--workers", "2", "--threads-per-job", "1"]
    if args.max_queued is not None:
        extra += ["--max-queued", str(args.max_queued)]
    scratch = tempfile.mkdtemp(prefix="lgsf-load-")
    host = Host(lgsf, scratch, extra, {})
    answers, listing, stop = [], [], threading.Event()

    def lister():
        while not stop.is_set():
            started = time.time()
            status, _ = request("GET", host.base + "/jobs?limit=20")
            listing.append((status, time.time() - started))

    def one():
        answers.append(upload(host.base, body, content_type))

    poll = threading.Thread(target=lister)
    poll.start()
    time.sleep(0.5)
    idle = len(listing)
    threads = [threading.Thread(target=one) for _ in range(args.uploads)]
    started = time.time()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    elapsed = time.time() - started
    stop.set()
    poll.join()
    loaded = [s for _, s in listing[idle:]]

    failures = [a for a in answers if not (a[0] == 202 or (a[0] == 503 and a[1]))]
    failures += [f"GET /jobs answered {s}" for s, _ in listing if s != 200]
    counts = {}
    for status, _, _ in answers:
        counts[status] = counts.get(status, 0) + 1
    print(f"{args.uploads} uploads of {len(body) / 1e6:.1f} MB at once, 2 workers"
          f"{'' if args.max_queued is None else f', --max-queued {args.max_queued}'}: answers {counts}, "
          f"all answered in {elapsed:.1f} s; upload time p50 {statistics.median(a[2] for a in answers):.2f} s, "
          f"max {max(a[2] for a in answers):.2f} s")
    print(f"GET /jobs?limit=20 during the uploads: {len(loaded)} requests, p50 {percentile(loaded, 50) * 1e3:.1f} ms, "
          f"p95 {percentile(loaded, 95) * 1e3:.1f} ms, p99 {percentile(loaded, 99) * 1e3:.1f} ms, "
          f"max {max(loaded) * 1e3:.1f} ms")
    status, text = request("GET", host.base + "/jobs?limit=1000")
    for job in json.loads(text)["jobs"]:
        request("POST", f"{host.base}/jobs/{job['id']}/cancel")
    host.stop()
    staging = os.path.join(host.dir, "staging")
    left = os.listdir(staging) if os.path.isdir(staging) else []
    if left:
        failures.append(f"staging/ holds {len(left)} files after the run")
    if failures:
        print("FAILURES:", failures[:10])
        sys.exit(1)


if __name__ == "__main__":
    main()
