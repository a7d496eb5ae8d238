#!/bin/bash
# One chunk (at most LIMIT seconds, default 3500) of the N = 4096 campaign of issue 31, from the
# repository root's venv: the rest of the planner's pass at 3.16e-5 (seeds-3.16e-5.toml), then the
# closed loop toward the floor 5.62e-6. The plans' out is /work/campaigns/vot2016-n4096: on a new
# machine copy the packed store there first (cp -r data/vot2016-n4096/store /work/campaigns/vot2016-n4096).
# The loop's spacing dx = 0.2 in x keeps the grid's chains (phi 0.001 apart, dx 0.17-0.29 at
# 1.78e-5 ... 5.62e-6 with 1/znu about 0.47) without filling their gaps with new chains, each of
# which would cost its whole ladder from 1e-3 (at dx = 0.1 the 1.78e-5 step alone is 73 runs,
# 5.8 CPU-h, against 13 runs, 3.3 CPU-h).
# --budget-cpu 50000: the issue's 16 CPU-h less the N = 16384 chain's (about 2.1), counted over
# every run of this store; each step's proposal is cut to the budget left (the points of
# largest |x| first), so the loop reaches the floor with the points nearest phi_J.
# After the chunk: bagnoldwf pack LIVE /tmp/p --thin 0.5, copy it to data/vot2016-n4096/store, the
# table, facts and report (README.md here), commit. Run it in the background with its scheduler
# priority lowered for its own session (setsid makes one: echo 19 > /proc/PID/autogroup).
cd "$(dirname "$0")/../.." && . .venv/bin/activate
LIMIT=${1:-3500}
end=$(( $(date +%s) + LIMIT ))
echo 19 > /proc/$$/autogroup 2>/dev/null
left=$(( end - $(date +%s) ))
timeout -s TERM $left nice bagnoldwf sweep data/vot2016-n4096/seeds-3.16e-5.toml --out /work/campaigns/vot2016-n4096 \
  --workers 2 --no-progress || exit 0
left=$(( end - $(date +%s) ))
[ $left -gt 60 ] && timeout -s TERM $left nice bagnoldwf sweep data/vot2016-n4096/grid.toml --closed-loop \
  --rate-floor 5.62e-6 --target-err 0.04 --dx 0.2 --budget-cpu 50000 --workers 2 --no-progress
echo "chunk ended $(date)"
