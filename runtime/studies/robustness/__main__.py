"""``python -m runtime.studies.robustness --out out/robustness [--quick]`` (``make robustness``)."""

from runtime.studies.robustness._campaign import main

# The guard matters: the campaign's spawned worker processes re-import this module.
if __name__ == "__main__":
    raise SystemExit(main())
