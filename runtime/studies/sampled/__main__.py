"""``python -m runtime.studies.sampled {table,campaign} --out out/sampled`` (``make sampled``)."""

from runtime.studies.sampled._cli import main

# The guard matters: the spawned worker processes re-import this module.
if __name__ == "__main__":
    raise SystemExit(main())
