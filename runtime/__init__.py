"""Runtime of nhtrack: the generated controller called from Python.

numpy + casadi + the compiled artifact of ``generated/``; never SymPy.

>>> from runtime import Controller, ControllerParams
>>> ctrl = Controller(ControllerParams.paper())
>>> out = ctrl.evaluate(q=(0, 1, -0.7328, -0.041), v=(0, 0), est=(0.91, 2),
...                     ref=(3, 0), path=(0.2, 0, 0, 0))
>>> out.tau  # doctest: +SKIP
"""

from runtime.controller import (
    Backend,
    BatchOutput,
    Controller,
    ControlOutput,
    Kernel,
    random_inputs,
)
from runtime.errors import (
    ControllerError,
    CurvatureError,
    DomainError,
    EstimateOutOfBoundsError,
    HeadingError,
    MarginError,
    NonFiniteInputError,
    NonFiniteOutputError,
    OutsideTubeError,
    SamplePeriodError,
    SpeedReferenceError,
    Status,
    SteeringError,
)
from runtime.params import ControllerParams, HFunction, LambdaForm, LawVariant

__all__ = [
    "Backend", "BatchOutput", "ControlOutput", "Controller", "ControllerError",
    "ControllerParams", "CurvatureError", "DomainError", "EstimateOutOfBoundsError",
    "HFunction", "HeadingError", "Kernel", "LambdaForm", "LawVariant", "MarginError", "NonFiniteInputError",
    "NonFiniteOutputError", "OutsideTubeError", "SamplePeriodError", "SpeedReferenceError",
    "Status", "SteeringError", "random_inputs",
]
