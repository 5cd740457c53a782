"""Parameter sweeps and Monte Carlo studies of scenarios on a Dask cluster (docs/SWEEP.md)."""
