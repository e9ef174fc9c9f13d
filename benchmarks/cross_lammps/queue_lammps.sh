#!/bin/sh
# All LAMMPS pours of the heap-for-heap table, one after another, at low priority:
#   sh benchmarks/cross_lammps/queue_lammps.sh  (from the repository root)
for seed in 1 2 3; do
  for g in 0 0.05 0.1 0.3; do
    if [ ! -f benchmarks/cross_lammps/runs/lammps_g${g}_s${seed}/run.json ]; then
      nice -n 10 .venv/bin/python benchmarks/cross_lammps/heap_for_heap.py lammps --gamma $g --seed $seed
    fi
  done
done
