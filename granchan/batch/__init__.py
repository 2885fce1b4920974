"""Many runs: executors (local processes, Dask), parameter sweeps, the run cache.

- :mod:`~granchan.batch.executor`: one interface over a process pool and a
  Dask cluster;
- :mod:`~granchan.batch.sweep`: ``granchan sweep`` grids and their index;
- :mod:`~granchan.batch.cache`: the content-addressed run cache of the figures;
- :mod:`~granchan.batch.code_files`: which source files a run's numbers
  depend on (the cache key and the Makefile share it).
"""
