"""``python -m derive``: the same as the ``derive`` command."""

from derive.cli import main

# Guarded so worker processes that re-import the main module (multiprocessing's spawn, Dask's
# LocalCluster) do not run the command line again.
if __name__ == "__main__":
    raise SystemExit(main())
