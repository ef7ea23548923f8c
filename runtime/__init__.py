"""Runtime of nhtrack: the generated controller called from Python, and what runs it.

numpy + casadi + the compiled artifact of ``generated/``; never SymPy.  One
subpackage per job, imports one way (``studies -> sim -> control -> generated``;
``export -> generated``), checked by ``tests/test_layout.py``:

- :mod:`runtime.control` -- the controller runtime (compiled law, parameters,
  errors, build cache, artifacts); its public names are re-exported here;
- :mod:`runtime.sim` -- the simulator (plant, paths, scenarios, the Python loop
  and the compiled rollout, results, figures, ``python -m runtime.sim``);
- :mod:`runtime.studies` -- campaigns over the simulator (Monte Carlo, robustness);
- :mod:`runtime.export` -- the embedded C bundle (``python -m runtime.export``).

>>> from runtime import Controller, ControllerParams
>>> ctrl = Controller(ControllerParams.paper())
>>> out = ctrl.evaluate(q=(0, 1, -0.7328, -0.041), v=(0, 0), est=(0.91, 2),
...                     ref=(3, 0), path=(0.2, 0, 0, 0))
>>> out.tau  # doctest: +SKIP

The flat module paths from before the subpackages still import, with a
DeprecationWarning naming the new module (the map is :data:`runtime._moved.MOVED`).
"""

from runtime import _moved
from runtime.control import (
    Backend,
    BatchOutput,
    Controller,
    ControllerError,
    ControllerParams,
    ControlOutput,
    CurvatureError,
    DomainError,
    EstimateOutOfBoundsError,
    HeadingError,
    HFunction,
    Kernel,
    LambdaForm,
    LawVariant,
    MarginError,
    NonFiniteInputError,
    NonFiniteOutputError,
    OutsideTubeError,
    SamplePeriodError,
    SpeedReferenceError,
    Status,
    SteeringError,
    random_inputs,
)

_moved.install()

__all__ = [
    "Backend", "BatchOutput", "ControlOutput", "Controller", "ControllerError",
    "ControllerParams", "CurvatureError", "DomainError", "EstimateOutOfBoundsError",
    "HFunction", "HeadingError", "Kernel", "LambdaForm", "LawVariant", "MarginError",
    "NonFiniteInputError", "NonFiniteOutputError", "OutsideTubeError", "SamplePeriodError",
    "SpeedReferenceError",
    "Status", "SteeringError", "random_inputs",
]


def __getattr__(name: str):
    # ``runtime.<old module>`` after a bare ``import runtime`` (deprecated, warns).
    return _moved.attribute(name)
