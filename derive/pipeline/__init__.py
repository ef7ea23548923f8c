"""The backstepping pipeline: a vehicle description in, its law and plant out (issue 24).

Modules, in the order the design runs:

* ``vehicle``  the description format (:class:`~derive.pipeline.vehicle.Vehicle`);
* ``chain``    Steps 1..n of Section III for any chain length (stabilizing and
  tuning functions, the robust term Pi);
* ``lagrange`` the plant M v_dot + C v + G = B tau from T, U, S and the actuator
  power, and the known input structure B0 the law uses;
* ``dynamic``  Step 4 (torque law (13), update laws (10), (14)); ``robust`` holds
  its channel-wise pieces;
* ``assemble`` the CasADi functions of the law (AD for the steering law's rate);
* ``numeric``, ``kinematic_loop`` the checks: 50-digit identities at random
  states, the kinematic closed loop on a circle.

This package may import SymPy, CasADi, numpy, mpmath and ``derive.config``
(HFunction), ``derive.sym2casadi``; never ``runtime/``. The vehicles themselves are
in ``derive.vehicles``.
"""
