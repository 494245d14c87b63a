#!/bin/bash
# Alternating side-by-side: modlat pointmap (default) vs pyFM fig7_pyfm.py, whole processes.
cd "$(dirname "$0")/../.."
PY=${PY:-target/venv/bin/python}   # a venv with pyfmaps (pip install pyfmaps)
D=../shared/data/faust_5k
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
head -3 $D/test_pairs.txt | while read s t; do
  for rep in 1; do
    /usr/bin/time -f "modlat $s $t wall %e user %U sys %S" ./target/release/modlat pointmap $D/$s.off $D/$t.off --out /tmp/pm_${s}_${t}.txt 2>&1 >/dev/null | grep "^modlat $s"
    rm -rf /tmp/pyfm_out; printf "faust_5k\t$s\t$t\n" > /tmp/pair.tsv
    /usr/bin/time -f "pyfm $s $t wall %e user %U sys %S" $PY benches/python/fig7_pyfm.py /tmp/pair.tsv ../shared/data /tmp/pyfm_out 2>&1 >/dev/null | grep "^pyfm"
  done
done
