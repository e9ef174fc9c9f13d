#!/bin/sh
# All pours of the heap-for-heap table for one engine or both, one after another, at low
# priority; a pour whose run.json exists is skipped, so the queue resumes where it stopped:
#   sh benchmarks/cross_lammps/queue.sh lammps          (from the repository root)
#   sh benchmarks/cross_lammps/queue.sh demcal          (scene files, [contact] preset = "lammps_jkr")
#   sh benchmarks/cross_lammps/queue.sh lammps demcal   (both, LAMMPS first)
# PYTHON overrides the interpreter (default .venv/bin/python).
[ $# -gt 0 ] || { echo "usage: sh benchmarks/cross_lammps/queue.sh lammps|demcal [...]" >&2; exit 2; }
for engine in "$@"; do
  case "$engine" in lammps|demcal) ;; *) echo "queue.sh: unknown engine '$engine' (lammps or demcal)" >&2; exit 2 ;; esac
  for seed in 1 2 3; do
    for g in 0 0.05 0.1 0.3; do
      if [ ! -f benchmarks/cross_lammps/runs/${engine}_g${g}_s${seed}/run.json ]; then
        nice -n 10 "${PYTHON:-.venv/bin/python}" benchmarks/cross_lammps/heap_for_heap.py "$engine" --gamma $g --seed $seed
      fi
    done
  done
done
