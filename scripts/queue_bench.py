#!/usr/bin/env python3
"""Queue throughput and claim latency of `lgsf serve` on PostgreSQL + S3, on this machine.

Run after `source scripts/test-services.sh` (PostgreSQL and moto on loopback) and
`cargo build --release`:

    python3 scripts/queue_bench.py [--jobs 60] [--procs 1,2,4] [--idle-workers 32]

Throughput: one API host and N worker processes (`--workers 1 --threads-per-job 1` each,
separate data directories, as separate hosts), a batch of short jobs (300-point cloud,
`tiny` preset, 1 step) submitted at once; jobs per minute from the first upload to the
last success, so that the queue, the store and the hosts are what is timed, not the fit.
The same batch on the default SQLite process (`--workers N`) is the baseline.

Claim latency: 4 worker processes of 8 workers each (32 idle workers polling the queue and
listening for NOTIFY), jobs submitted one at a time; latency is the job's `started_at`
minus its `enqueued_at` as the database recorded them.
"""
import argparse
import datetime
import json
import math
import os
import random
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PARAMS = json.dumps({"preset": "tiny", "max_iter": 1, "warm_up": 1, "tasks": ["normals"]})


def cloud(n=300, seed=0):
    rng = random.Random(seed)
    lines = []
    for _ in range(n):
        z = 2 * rng.random() - 1
        phi = 6.283185307 * rng.random()
        r = math.sqrt(1 - z * z) * rng.uniform(0.99, 1.01)
        lines.append(f"{r * math.cos(phi):.5f} {r * math.sin(phi):.5f} {z:.5f}")
    return ("\n".join(lines) + "\n").encode()


def request(method, url, body=None, headers=None, timeout=60):
    req = urllib.request.Request(url, data=body, method=method, headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=timeout) as response:
            return response.status, response.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()


def multipart(data, params):
    """A `POST /jobs` body of an XYZ file and params, and its Content-Type."""
    boundary = "lgsf" + str(random.random())[2:]
    body = (f"--{boundary}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"c.xyz\"\r\n\r\n").encode() + data
    body += f"\r\n--{boundary}\r\nContent-Disposition: form-data; name=\"params\"\r\n\r\n{params}\r\n--{boundary}--\r\n".encode()
    return body, f"multipart/form-data; boundary={boundary}"


def submit(base, data):
    body, content_type = multipart(data, PARAMS)
    status, text = request("POST", base + "/jobs", body, {"Content-Type": content_type})
    assert status == 202, (status, text)
    return json.loads(text)["id"]


def ms(stamp):
    return datetime.datetime.fromisoformat(stamp).timestamp() * 1000


class Host:
    """One `lgsf serve` process on a free port with its own data directory."""

    def __init__(self, lgsf, scratch, args, env):
        self.dir = tempfile.mkdtemp(dir=scratch)
        self.log = open(os.path.join(self.dir, "log"), "w+")
        self.proc = subprocess.Popen([lgsf, "serve", "--listen", "127.0.0.1:0", "--data-dir", self.dir, *args],
                                     stderr=self.log, stdout=subprocess.DEVNULL, env={**os.environ, **env,
                                                                                       "LGSF_LOG": "warn,lgsf_server=info"})
        deadline = time.time() + 30
        while True:
            self.log.seek(0)
            found = re.search(r"listening addr=(\S+)", self.log.read())
            if found:
                self.base = "http://" + found.group(1)
                return
            assert time.time() < deadline and self.proc.poll() is None, open(self.log.name).read()
            time.sleep(0.05)

    def stop(self):
        self.proc.terminate()
        self.proc.wait(timeout=30)


def shared_backend():
    pg, s3 = os.environ.get("LGSF_TEST_POSTGRES"), os.environ.get("LGSF_TEST_S3")
    if not pg or not s3:
        sys.exit("source scripts/test-services.sh first (LGSF_TEST_POSTGRES, LGSF_TEST_S3)")
    name = f"bench-{os.getpid()}-{int(time.time() * 1000) % 10**8}"
    subprocess.run(["psql", pg, "-qc", f"CREATE DATABASE {name.replace('-', '_')}"], check=True)
    status, _ = request("PUT", f"{s3}/{name}")
    assert status == 200, status
    args = ["--database-url", pg.rsplit("/", 1)[0] + "/" + name.replace("-", "_"), "--store-url", f"s3://{name}/lgsf"]
    env = {"AWS_ENDPOINT_URL": s3, "AWS_ALLOW_HTTP": "true", "AWS_ACCESS_KEY_ID": "bench",
           "AWS_SECRET_ACCESS_KEY": "bench", "AWS_REGION": "us-east-1"}
    return args, env


def run_batch(api, jobs):
    data = [cloud(seed=i) for i in range(jobs)]
    start = time.time()
    ids = [submit(api.base, d) for d in data]
    while True:
        status, text = request("GET", api.base + "/jobs?status=succeeded&limit=1000")
        done = json.loads(text)["jobs"]
        if len(done) == jobs:
            break
        status, text = request("GET", api.base + "/jobs?status=failed&limit=10")
        assert not json.loads(text)["jobs"], text
        time.sleep(0.05)
    elapsed = time.time() - start
    rows = [json.loads(request("GET", f"{api.base}/jobs/{i}")[1]) for i in ids]
    fit = statistics.mean(ms(r["finished_at"]) - ms(r["started_at"]) for r in rows)
    once = all(len(r["attempts"]) == 1 and r["attempts"][0]["outcome"] == "succeeded" for r in rows)
    return jobs / elapsed * 60, fit, once


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--lgsf", default=os.path.join(ROOT, "target/release/lgsf"))
    parser.add_argument("--jobs", type=int, default=60)
    parser.add_argument("--procs", default="1,2,4")
    parser.add_argument("--idle-workers", type=int, default=32)
    parser.add_argument("--latency-jobs", type=int, default=40)
    args = parser.parse_args()
    scratch = tempfile.mkdtemp(prefix="lgsf-queue-bench-")
    try:
        print("| setup | worker processes | jobs | jobs / minute | mean time in a worker (ms) | each finished once |")
        print("|---|---|---|---|---|---|")
        for n in [int(p) for p in args.procs.split(",")]:
            hosts = [Host(args.lgsf, scratch, ["--workers", str(n), "--threads-per-job", "1"], {})]
            rate, fit, once = run_batch(hosts[0], args.jobs)
            print(f"| SQLite, one process (`--workers {n}`) | - | {args.jobs} | {rate:.0f} | {fit:.0f} | {once} |")
            for h in hosts:
                h.stop()
            flags, env = shared_backend()
            hosts = [Host(args.lgsf, scratch, ["--role", "api", *flags], env)]
            hosts += [Host(args.lgsf, scratch, ["--role", "worker", "--workers", "1", "--threads-per-job", "1", *flags], env)
                      for _ in range(n)]
            rate, fit, once = run_batch(hosts[0], args.jobs)
            print(f"| PostgreSQL + S3, 1 API host | {n} | {args.jobs} | {rate:.0f} | {fit:.0f} | {once} |")
            for h in hosts:
                h.stop()
            sys.stdout.flush()

        flags, env = shared_backend()
        per_host = args.idle_workers // 4
        hosts = [Host(args.lgsf, scratch, ["--role", "api", *flags], env)]
        hosts += [Host(args.lgsf, scratch, ["--role", "worker", "--workers", str(per_host), "--threads-per-job", "1", *flags], env)
                  for _ in range(4)]
        time.sleep(3)
        waits = []
        for i in range(args.latency_jobs):
            job = submit(hosts[0].base, cloud(seed=1000 + i))
            while True:
                row = json.loads(request("GET", f"{hosts[0].base}/jobs/{job}")[1])
                if row["status"] == "succeeded":
                    break
                time.sleep(0.02)
            waits.append(ms(row["started_at"]) - ms(row["enqueued_at"]))
            time.sleep(random.uniform(0.1, 0.5))
        waits.sort()
        q = lambda p: waits[min(len(waits) - 1, int(p * len(waits)))]
        print(f"\nclaim latency, {4 * per_host} idle workers on 4 hosts, {len(waits)} jobs one at a time: "
              f"p50 {q(0.5):.0f} ms, p95 {q(0.95):.0f} ms, max {waits[-1]:.0f} ms")
        for h in hosts:
            h.stop()
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main()
