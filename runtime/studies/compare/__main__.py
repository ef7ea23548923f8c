"""``python -m runtime.studies.compare``: see :mod:`runtime.studies.compare.runner`."""

from runtime.studies.compare.runner import main

if __name__ == "__main__":
    raise SystemExit(main())
