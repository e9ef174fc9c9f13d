#!/bin/sh
# All demcal pours of the heap-for-heap table (scene files, [contact] preset = "lammps_jkr"):
#   sh benchmarks/cross_lammps/queue_demcal.sh  (from the repository root)
for seed in 1 2 3; do
  for g in 0 0.05 0.1 0.3; do
    if [ ! -f benchmarks/cross_lammps/runs/demcal_g${g}_s${seed}/run.json ]; then
      nice -n 10 .venv/bin/python benchmarks/cross_lammps/heap_for_heap.py demcal --gamma $g --seed $seed
    fi
  done
done
