"""The compiled law on a physics engine nobody here wrote (``make physics``, issue 23).

A MuJoCo car written from the true robot (:mod:`runtime.sim.mujoco_car`) is driven by
the derived law, through :class:`runtime.control.Controller` at 1 kHz as firmware
would call it, and by the comparison's peers, on tyres with friction, slip and a
steering stop; the same controllers on the project's own plant are the reference.

Modules: :mod:`.controllers` (the rows of the comparison's registry the study runs),
:mod:`.scenarios` (paths, speeds, the sweep's design), :mod:`.loop` (the MuJoCo
closed loop), :mod:`.metrics` (one row per run), :mod:`.runner` (the runs, a process
pool), :mod:`.agreement` (Section V on MuJoCo and on the plant), :mod:`.convergence`
(the halving of the physics step), :mod:`.figures` and :mod:`.render` (pictures),
:mod:`.summary` (the committed summary JSON), :mod:`.report` (its Markdown block),
``__main__`` (the study).
May import :mod:`runtime.sim`, :mod:`runtime.control` and
:mod:`runtime.studies.compare` (its peers, knowledge, cases and loop).
"""
