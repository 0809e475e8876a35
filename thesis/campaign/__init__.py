"""`lpv-campaign`: many runs of the thesis study (scenarios x schemes x plant mismatches x wind
and noise seeds) on Dask, resumable, as one tidy table with summary figures (docs/campaign.md).

Modules: `spec` (a run, its id, grid and Monte Carlo), `watch` (divergence and wall-time checks),
`runner` (one run in process), `sitl_run` (one run as a SITL stack), `table` (columns, rows,
the append-only store), `engine` (Dask), `figures`, `cli`.
"""
