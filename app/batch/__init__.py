"""Batch work over a scene library: the executor (in process, or Dask distributed) and the
shader regression tests that run on it (``aostudio regress``; docs/regress.md).

Sits above :mod:`app.frontend` (a task sets up its frame exactly as the CLI does) and below
the commands."""
