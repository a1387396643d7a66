#!/usr/bin/env python3
"""Crash storm: 100 jobs, the server killed with SIGKILL at 5 random moments while fits run.

    cargo build --release && python3 scripts/crash_storm.py [--jobs 100] [--kills 5] [--seed 1] [--shared]

Starts `lgsf serve` (default backend: SQLite and a local directory) with `--workers 2` and
`--max-attempts 10` (kills seconds apart can hit the same job more than the default 3
times; the claim is that no job is lost or finished twice, not that attempts are free),
submits the jobs (2,000-point spheres, `tiny` preset, 300 steps, normals and mesh), and at
5 random moments while fits run kills the server with SIGKILL and restarts it on the same
data directory. Meanwhile a reader downloads `normals.ply` and `summary.json` of every job
it sees succeed, twice at different times, and checks each is whole (the PLY header's
vertex count is the job's point count and the body is a whole number of rows; the summary
parses and names the same count) and identical both times. At the end every job must
have succeeded exactly once: one `succeeded` attempt in its history, the others `lost`.
Prints one summary line; exits non-zero on any violation. With `--shared` the server runs
on a fresh PostgreSQL database and S3 bucket (after `source scripts/test-services.sh`),
where a restarted host rescues the dead one's jobs by their stale heartbeats (`--stale-after
4s`) rather than at start-up.
"""
import argparse
import json
import math
import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from queue_bench import multipart, request, shared_backend  # noqa: E402
PARAMS = json.dumps({"preset": "tiny", "max_iter": 300, "warm_up": 10, "tasks": ["normals", "mesh"]})


def sphere(n, seed):
    rng = random.Random(seed)
    rows = []
    for _ in range(n):
        z = 2 * rng.random() - 1
        phi = 2 * math.pi * rng.random()
        r = math.sqrt(1 - z * z) * rng.uniform(0.995, 1.005)
        rows.append(f"{r * math.cos(phi):.6f} {r * math.sin(phi):.6f} {z:.6f}")
    return ("\n".join(rows) + "\n").encode()


class Server:
    def __init__(self, lgsf, data_dir, port, flags, env):
        self.lgsf, self.data_dir, self.base = lgsf, data_dir, f"http://127.0.0.1:{port}"
        self.port, self.proc, self.starts = port, None, 0
        self.flags, self.env = flags, {**os.environ, **env}

    def start(self):
        log = open(os.path.join(self.data_dir, f"log-{self.starts}.txt"), "w")
        self.proc = subprocess.Popen([self.lgsf, "serve", "--listen", f"127.0.0.1:{self.port}", "--data-dir",
                                      self.data_dir, "--workers", "2", "--threads-per-job", "1",
                                      "--progress-interval", "200ms", "--max-attempts", "10", *self.flags],
                                     stderr=log, stdout=subprocess.DEVNULL, env=self.env)
        self.starts += 1
        deadline = time.time() + 30
        while time.time() < deadline:
            try:
                if request("GET", self.base + "/health", timeout=2)[0] == 200:
                    return
            except OSError:
                pass
            time.sleep(0.05)
        sys.exit("server did not start")

    def kill9(self):
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait()


def submit(base, data, key):
    body, content_type = multipart(data, PARAMS)
    headers = {"Content-Type": content_type, "Idempotency-Key": key}
    while True:  # a kill may land mid-upload: the same key makes the retry safe
        try:
            status, text = request("POST", base + "/jobs", body, headers)
            if status == 202:
                return json.loads(text)["id"]
        except OSError:
            pass
        time.sleep(0.2)


def whole(normals, summary, points):
    head_end = normals.find(b"end_header\n")
    if head_end < 0:
        return "normals.ply has no header end"
    header = normals[:head_end].decode("ascii", "replace")
    count = int(re.search(r"element vertex (\d+)", header).group(1))
    body = len(normals) - head_end - len(b"end_header\n")
    if count != points or body % count:
        return f"normals.ply: {count} vertices, body of {body} bytes, expected {points} rows"
    if json.loads(summary)["input_points"] != points:
        return "summary.json names another count"
    return None


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--lgsf", default=os.path.join(ROOT, "target/release/lgsf"))
    parser.add_argument("--jobs", type=int, default=100)
    parser.add_argument("--kills", type=int, default=5)
    parser.add_argument("--points", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--port", type=int, default=18731)
    parser.add_argument("--shared", action="store_true", help="PostgreSQL + S3 instead of SQLite")
    args = parser.parse_args()
    rng = random.Random(args.seed)
    data_dir = tempfile.mkdtemp(prefix="lgsf-storm-")
    flags, env = shared_backend() if args.shared else ([], {})
    if args.shared:
        flags += ["--heartbeat-interval", "1s", "--stale-after", "4s"]
    server = Server(args.lgsf, data_dir, args.port, flags, env)
    server.start()
    started = time.time()
    ids = [submit(server.base, sphere(args.points, i), f"storm-{args.seed}-{i}") for i in range(args.jobs)]

    problems, seen, stop = [], {}, threading.Event()

    def reader():
        while not stop.is_set():
            try:
                status, text = request("GET", server.base + "/jobs?status=succeeded&limit=1000", timeout=5)
                for job in json.loads(text)["jobs"] if status == 200 else []:
                    status_n, normals = request("GET", f"{server.base}/jobs/{job['id']}/results/normals.ply", timeout=10)
                    status_s, summary = request("GET", f"{server.base}/jobs/{job['id']}/results/summary.json", timeout=10)
                    if status_n != 200 or status_s != 200:
                        problems.append(f"{job['id']}: a succeeded job's results answered {status_n}/{status_s}")
                        continue
                    why = whole(normals, summary, args.points)
                    if why:
                        problems.append(f"{job['id']}: {why}")
                    if job["id"] in seen and seen[job["id"]] != (normals, summary):
                        problems.append(f"{job['id']}: results changed after they were served")
                    seen[job["id"]] = (normals, summary)
            except (OSError, ValueError):
                pass  # the server is down between a kill and its restart
            time.sleep(0.3)

    thread = threading.Thread(target=reader, daemon=True)
    thread.start()
    kills = 0
    while kills < args.kills:
        time.sleep(rng.uniform(1.0, 6.0))
        try:
            health = json.loads(request("GET", server.base + "/health", timeout=5)[1])
        except OSError:
            continue
        if health["busy_workers"] == 0:
            if health["queue_depth"] == 0:
                break  # the batch finished before all kills were spent
            continue
        server.kill9()
        kills += 1
        server.start()

    deadline = time.time() + 900
    while time.time() < deadline:
        status, text = request("GET", server.base + "/jobs?limit=1000")
        if all(job["status"] in ("succeeded", "failed", "canceled") for job in json.loads(text)["jobs"]):
            break
        time.sleep(0.5)
    time.sleep(1)
    stop.set()
    thread.join()
    lost = 0
    for job_id in ids:
        job = json.loads(request("GET", f"{server.base}/jobs/{job_id}")[1])
        outcomes = [a["outcome"] for a in job["attempts"]]
        if job["status"] != "succeeded" or outcomes.count("succeeded") != 1 or set(outcomes) - {"succeeded", "lost"}:
            problems.append(f"{job_id}: {job['status']} with attempts {outcomes}")
        lost += outcomes.count("lost")
    server.kill9()
    print(f"{args.jobs} jobs, {kills} SIGKILLs, {server.starts} server starts, {time.time() - started:.0f} s: "
          f"{sum(1 for i in ids if i in seen)} checked whole by the reader, {lost} attempts lost and re-run, "
          f"{len(problems)} problems")
    for p in problems[:20]:
        print("  " + p)
    sys.exit(1 if problems else 0)


if __name__ == "__main__":
    main()
