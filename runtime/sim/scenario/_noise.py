"""The ``[noise]`` and ``[saturation]`` sections: what the law measures and what the plant gets."""

from __future__ import annotations

import dataclasses
from typing import Any

from runtime.sim.scenario._validate import _pair, _real


@dataclasses.dataclass(frozen=True, kw_only=True)
class MeasurementNoise:
    """Gaussian noise on what the law measures (``[noise]``): ``(s, d, theta, beta, v1, v2)``.

    Parameters
    ----------
    sigma : 6 floats
        Standard deviations [m, m, rad, rad, m/s, rad/s], >= 0.
    hold : int
        Controller calls between two draws (held in between), >= 1.
    seed : int
        Of the generator (runs are reproducible).
    """

    sigma: tuple[float, float, float, float, float, float]
    hold: int = 1
    seed: int = 0

    def __post_init__(self) -> None:
        sig = _pair("noise.sigma", self.sigma, 6)
        for i, x in enumerate(sig):
            _real(f"noise.sigma[{i}]", x, lo=0)
        object.__setattr__(self, "sigma", sig)
        for name, lo in (("hold", 1), ("seed", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise ValueError(f"noise.{name} = {v!r}: must be an integer >= {lo}")

    def to_dict(self) -> dict[str, Any]:
        return {"sigma": list(self.sigma), "hold": self.hold, "seed": self.seed}


@dataclasses.dataclass(frozen=True, kw_only=True)
class Saturation:
    """Actuator saturation the law does not know (``[saturation]``): ``|tau_i| <= limit_i``.

    (``controller.tau_max`` is the law's own limit, with the update laws held while
    limited; this clips what the plant receives.)

    Parameters
    ----------
    torque_limit : float or (float, float)
        [N m], > 0; one value for both channels or one per channel.
    """

    torque_limit: float | tuple[float, float]

    def __post_init__(self) -> None:
        lim = self.torque_limit
        if isinstance(lim, (list, tuple)):
            lim = _pair("saturation.torque_limit", lim)
            for i, x in enumerate(lim):
                _real(f"saturation.torque_limit[{i}]", x, lo=0, lo_open=True)
        else:
            x = _real("saturation.torque_limit", lim, lo=0, lo_open=True)
            lim = (x, x)
        object.__setattr__(self, "torque_limit", lim)

    def to_dict(self) -> dict[str, Any]:
        return {"torque_limit": list(self.torque_limit)}
