#!/bin/bash
# A synthetic scan of N points (default 5M; a noisy torus, binary PLY) through POST /jobs
# to a fresh `lgsf serve` (one worker, 2 threads): wall time and the server's peak resident
# memory (VmHWM). Usage: scripts/service_scale.sh [N] from a folder to write into; needs
# numpy, curl and target/release/lgsf.
set -e
N=${1:-5000000}
LGSF=${LGSF:-$(cd "$(dirname "$0")/.." && pwd)/target/release/lgsf}
N=$N python3 - <<'PY'
import numpy as np
import os; rng=np.random.default_rng(1); n=int(os.environ["N"])
u=rng.uniform(0,2*np.pi,2*n); v=rng.uniform(0,2*np.pi,2*n)
keep=rng.uniform(0,4,2*n) < 3+np.cos(v); u,v=u[keep][:n],v[keep][:n]
p=np.stack([(3+np.cos(v))*np.cos(u),(3+np.cos(v))*np.sin(u),np.sin(v)],1)+rng.normal(0,0.005,(n,3))
with open('scan.ply','wb') as f:
    f.write(f"ply\nformat binary_little_endian 1.0\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\nend_header\n".encode())
    f.write(p.astype('<f4').tobytes())
PY
rm -rf svc && mkdir svc
"$LGSF" serve --data-dir svc --listen 127.0.0.1:8765 --workers 1 --threads-per-job 2 --max-upload-bytes 200000000 > svc.log 2>&1 &
PID=$!
sleep 2
START=$(date +%s)
ID=$(curl -s -F file=@scan.ply -F 'params={"preset":"fast","max_iter":300,"tasks":["normals","denoise","mesh"]}' http://127.0.0.1:8765/jobs | python3 -c "import json,sys; print(json.load(sys.stdin)['id'])")
echo "job $ID accepted after $(( $(date +%s) - START )) s"
while true; do
  S=$(curl -s http://127.0.0.1:8765/jobs/$ID | python3 -c "import json,sys; print(json.load(sys.stdin)['status'])")
  [ "$S" = succeeded ] || [ "$S" = failed ] && break
  sleep 5
done
echo "status $S after $(( $(date +%s) - START )) s; server peak $(grep VmHWM /proc/$PID/status)"
curl -s http://127.0.0.1:8765/jobs/$ID/results/summary.json | python3 -c "import json,sys; s=json.load(sys.stdin); print(s['input_points'], s['outlier_points'], [(a,round(b,1)) for a,b in s['stage_seconds']])"
find svc -name normals.ply -exec ls -la {} +
kill $PID
