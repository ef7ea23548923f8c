"""The paper's law against what a user would pick instead (``make compare``, issue 14).

Pure pursuit and Stanley with low-level PI/PD loops, a nonlinear MPC (CasADi +
IPOPT) and the paper's robust adaptive law, on the same true robot, paths,
sensors and knowledge; measured side by side.

The separation: :mod:`.knowledge` is all a controller is given (the paper's
bounds, the nominal midpoints, the path, the speed reference, the period, the
actuator limit) and :class:`~.knowledge.Measurement` all it sees; the true robot
lives only in :mod:`.loop`, which integrates it.

Modules: :mod:`.knowledge`, :mod:`.tracker` (the controller interface),
:mod:`.lowlevel` (PI speed / PD steering), :mod:`.pathframe` (path geometry for
the controllers), :mod:`.pure_pursuit`, :mod:`.stanley`, :mod:`.nmpc`,
:mod:`.paper_law`, :mod:`.cases` (the scenarios), :mod:`.loop` (the closed loop),
:mod:`.tuning` (the one tuning procedure of the peers), :mod:`.metrics`,
:mod:`.runner` (the runs, ``compare.json``), :mod:`.report` (table, figures).
May import :mod:`runtime.sim`, :mod:`runtime.control` and
:mod:`runtime.studies.robustness` (its ball).
"""
