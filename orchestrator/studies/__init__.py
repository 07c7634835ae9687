"""Batches of runs: Taguchi analysis and tuning, sweeps on Dask, the main job, the benchmark."""
