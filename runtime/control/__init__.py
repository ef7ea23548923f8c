"""The controller runtime: the compiled law, its parameters, errors, build cache and artifacts.

What ``from runtime import Controller, ControllerParams`` needs, and nothing else:

- :mod:`.artifacts` -- ``generated/`` as package data: manifest, layout, C sources,
  serialized CasADi functions;
- :mod:`.params` -- :class:`ControllerParams` (validated), :class:`HFunction`,
  :class:`LambdaForm`;
- :mod:`.errors` -- the guard's status codes and the :class:`DomainError` family;
- :mod:`.build` -- the C compiler and the on-disk cache of shared libraries;
- :mod:`.controller` -- :class:`Controller` (``evaluate``, ``step``, ``kernel``,
  ``batch``), built from the private ``_kernel``, ``_batch``, ``_loading`` and
  ``_layout`` modules;
- ``csrc/nhtrack_guard.c`` -- the C guard and batch loop compiled with the law.

May import: numpy, casadi and the ``generated`` package.  Never ``runtime.sim``,
``runtime.studies`` or ``runtime.export`` (``tests/test_layout.py`` checks it), and
never SymPy or ``derive``.
"""

from runtime.control import artifacts, build, errors, params
from runtime.control.controller import (
    Backend,
    BatchOutput,
    Controller,
    ControlOutput,
    Kernel,
    default_threads,
    load_compiled,
    random_inputs,
)
from runtime.control.errors import (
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
from runtime.control.params import NO_LIMIT, ControllerParams, HFunction, LambdaForm, LawVariant

__all__ = [
    "Backend", "BatchOutput", "ControlOutput", "Controller", "ControllerError",
    "ControllerParams", "CurvatureError", "DomainError", "EstimateOutOfBoundsError",
    "HFunction", "HeadingError", "Kernel", "LambdaForm", "LawVariant", "MarginError",
    "NonFiniteInputError", "NonFiniteOutputError", "OutsideTubeError", "SamplePeriodError",
    "SpeedReferenceError",
    "Status", "SteeringError", "artifacts", "build", "default_threads", "errors",
    "NO_LIMIT", "load_compiled", "params", "random_inputs",
]
