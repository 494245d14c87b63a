#!/bin/sh
# Runs every fuzz target for SECONDS (default 600) one after the other, one process each (no -jobs: the machine has 2 shared cores), and
# prints libFuzzer's final statistics line per target. Usage: fuzz/run-all.sh [SECONDS] [TARGETS...]
cd "$(dirname "$0")" || exit 1
secs=${1:-600}
[ $# -gt 0 ] && shift
targets=${*:-off obj ply npy mlsm spec}
for t in $targets; do
    mkdir -p "corpus/$t" "logs"
    cargo +nightly fuzz run -O "$t" "corpus/$t" "seeds/$t" -- \
        -max_total_time="$secs" -rss_limit_mb=2048 -malloc_limit_mb=1024 -max_len=65536 \
        -print_final_stats=1 > "logs/$t.log" 2>&1
    echo "$t: exit $? $(grep -E '^stat::number_of_executed_units' "logs/$t.log") $(grep -c 'SUMMARY\|panicked' "logs/$t.log") crash lines"
done
