#!/bin/bash
# One chunk (at most LIMIT seconds, default 1800) of the N = 4096 campaign of issue 31, from the
# repository root's venv: the rest of the planner's pass at 3.16e-5 (seeds-3.16e-5.toml), then the
# closed loop toward the floor 5.62e-6, then a pack of the live store into data/vot2016-n4096/store
# with its table and facts (commit data/vot2016-n4096 right after). The live store is
# /work/campaigns/vot2016-n4096, outside the repository; when it is missing (a new machine, a
# restart) the packed store is copied there first, and its chains continue from their end states.
# A restart loses at most the chunk running: keep chunks short (the live store was lost twice on
# 2026-12-22, see README.md) and commit after each.
# The loop's spacing dx = 0.2 in x keeps the grid's chains (phi 0.001 apart, dx 0.17-0.29 at
# 1.78e-5 ... 5.62e-6 with 1/znu about 0.47) without filling their gaps with new chains, each of
# which would cost its whole ladder from 1e-3 (at dx = 0.1 the 1.78e-5 step alone is 73 runs,
# 5.8 CPU-h, against 13 runs, 3.3 CPU-h).
# --budget-cpu 34800: the issue's 16 CPU-h (57600 s) less the N = 16384 chain's (1.04 CPU-h as
# measured, 3740 s) and less the runs lost with the two live stores (about 5.3 CPU-h, 19000 s;
# they are not in the store, and the budget counts the runs of the store). Each new step's proposal
# is cut to the budget left (the points of largest |x| first); a step already recorded in the store
# (the step at 1e-5, recorded in the packed store) is swept whole, nearest phi_J first, so its
# chunks stop when the budget is spent and the chains farthest from phi_J are the ones left. Run it in the background with its scheduler priority lowered for
# its own session (setsid makes one: echo 19 > /proc/PID/autogroup).
cd "$(dirname "$0")/../.." && . .venv/bin/activate
LIMIT=${1:-1800}
LIVE=/work/campaigns/vot2016-n4096
D=data/vot2016-n4096
end=$(( $(date +%s) + LIMIT ))
echo 19 > /proc/$$/autogroup 2>/dev/null
mkdir -p "$(dirname $LIVE)"
[ -d $LIVE ] || cp -r $D/store $LIVE
left=$(( end - $(date +%s) ))
timeout -s TERM $left nice bagnoldwf sweep $D/seeds-3.16e-5.toml --out $LIVE \
  --workers 2 --no-progress && left=$(( end - $(date +%s) )) || left=0
[ $left -gt 60 ] && timeout -s TERM $left nice bagnoldwf sweep $D/grid.toml --closed-loop \
  --rate-floor 5.62e-6 --target-err 0.04 --dx 0.2 --budget-cpu 34800 --workers 2 --no-progress
echo "sweep ended $(date)"
rm -rf /tmp/pack-n4096 $D/store.old
nice bagnoldwf pack $LIVE /tmp/pack-n4096 --thin 0.5 --end-states chain-ends \
  && mv $D/store $D/store.old && cp -r /tmp/pack-n4096 $D/store && rm -rf $D/store.old \
  && bagnoldwf table $D/store --csv $D/table.csv \
  && bagnoldwf facts $D/store --flat --json $D/facts.json
echo "chunk ended $(date)"
