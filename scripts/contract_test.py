#!/usr/bin/env python3
"""The running server against its contract: schemathesis (PyPI) tests every operation of
`openapi.yaml` on a real `lgsf serve` (examples, coverage and fuzzing phases, every check;
configuration in tests/contract/schemathesis.toml). `.ci/run` runs it after the tests.

    python3 scripts/contract_test.py [--bin target/debug/lgsf] [--max-examples 30]

Starts the server (SQLite, `--workers 1`) on a free port with a data directory of its own,
fits one small job first so that the job routes see a real id, then runs
`st run openapi.yaml` against it; exits with schemathesis' status.
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from queue_bench import ROOT, Host, cloud, multipart, request  # noqa: E402


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--bin", default=os.path.join(ROOT, "target", "debug", "lgsf"))
    parser.add_argument("--max-examples", type=int, default=30)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    st = shutil.which("st") or shutil.which("schemathesis")
    if not st:
        sys.exit("schemathesis is not installed (python3 -m pip install schemathesis)")
    scratch = tempfile.mkdtemp(prefix="lgsf-contract-")
    host = Host(args.bin, scratch, ["--workers", "1", "--max-points", "20000"], {})
    try:
        body, content_type = multipart(cloud(n=500), json.dumps({"preset": "tiny", "max_iter": 5, "tasks": ["normals", "denoise", "mesh"]}))
        status, text = request("POST", host.base + "/jobs", body, {"Content-Type": content_type})
        assert status == 202, (status, text)
        job = json.loads(text)["id"]
        deadline = time.time() + 120
        while json.loads(request("GET", f"{host.base}/jobs/{job}")[1])["status"] != "succeeded":
            assert time.time() < deadline, "the first job did not succeed"
            time.sleep(0.2)
        command = [st, "--config-file", os.path.join(ROOT, "tests", "contract", "schemathesis.toml"), "--no-color", "run",
                   os.path.join(ROOT, "openapi.yaml"), "--url", host.base,
                   "--phases", "examples,coverage,fuzzing", "--max-examples", str(args.max_examples),
                   "--seed", str(args.seed), "--workers", "1"]
        result = subprocess.run(command, env={**os.environ, "LGSF_JOB_ID": job})
        return result.returncode
    finally:
        host.stop()
        shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
