"""`make bench`: speed, memory and accuracy against baselines run in the same process (see run_all)."""
