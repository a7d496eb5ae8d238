#!/bin/bash
# One chunk (at most LIMIT seconds, default 3300) of issue 42's correlation runs: the N = 16384
# chains (xi-n16384.toml, then xi-n16384-fast.toml) on one core and the N = 4096 runs
# (xi-n4096.toml, then xi-n4096-phi.toml) on the other, each a sweep with one worker (the first to
# finish joins the phi plan: the runs' locks keep the two sweeps off each other's chains), then
# xi-n4096-fast.toml, then xi-n4096-low.toml on both cores (it continues the phi plan's 1e-5 end
# states), then both live stores packed into data/xi/
# (store-n16384, store-n4096; samples unthinned, every run's correlation curves and end state kept)
# with their tables. The live stores are /work/campaigns/xi-n*; when one is
# missing (a new machine, a restart) its packed store is copied there first and the chains
# continue from their end states (a run cut by the chunk's end resumes from its last checkpoint
# only on the machine that still has the live store). Commit data/xi right after each chunk.
# Run it in the background: `setsid nohup bash data/xi/chunk.sh 3300 > /tmp/xi-chunk.log 2>&1 &`.
cd "$(dirname "$0")/../.." && . .venv/bin/activate
LIMIT=${1:-3300}
D=data/xi
end=$(( $(date +%s) + LIMIT ))
echo 19 > /proc/$$/autogroup 2>/dev/null
mkdir -p /work/campaigns
for n in 4096 16384; do
  [ -d /work/campaigns/xi-n$n ] || [ ! -d $D/store-n$n ] || cp -r $D/store-n$n /work/campaigns/xi-n$n
done
( timeout -s TERM $LIMIT nice bagnoldwf sweep $D/xi-n16384.toml --workers 1 --no-progress
  left=$(( end - $(date +%s) ))
  [ $left -gt 60 ] && timeout -s TERM $left nice bagnoldwf sweep $D/xi-n16384-fast.toml --workers 1 --no-progress
  left=$(( end - $(date +%s) ))
  # then help with the phi plan: a chain the other sweep holds is skipped (its lock)
  [ $left -gt 60 ] && timeout -s TERM $left nice bagnoldwf sweep $D/xi-n4096-phi.toml --workers 1 --no-progress ) &
big=$!
timeout -s TERM $LIMIT nice bagnoldwf sweep $D/xi-n4096.toml --workers 1 --no-progress
left=$(( end - $(date +%s) ))
[ $left -gt 60 ] && timeout -s TERM $left nice bagnoldwf sweep $D/xi-n4096-phi.toml --workers 1 --no-progress
wait $big
left=$(( end - $(date +%s) ))
[ $left -gt 60 ] && timeout -s TERM $left nice bagnoldwf sweep $D/xi-n4096-fast.toml --workers 1 --no-progress
left=$(( end - $(date +%s) ))
[ $left -gt 60 ] && timeout -s TERM $left nice bagnoldwf sweep $D/xi-n4096-low.toml --workers 2 --no-progress
echo "sweeps ended $(date)"
for n in 4096 16384; do
  rm -rf /tmp/pack-xi-n$n
  nice bagnoldwf pack /work/campaigns/xi-n$n /tmp/pack-xi-n$n --end-states all \
    && rm -rf $D/store-n$n && cp -r /tmp/pack-xi-n$n $D/store-n$n \
    && bagnoldwf table $D/store-n$n --csv $D/table-n$n.csv
done
echo "chunk ended $(date)"
