"""Studies: campaigns that run the simulator many times and report on it.

- :mod:`.montecarlo` -- many sampled cases through the compiled rollout, per-run
  summaries, local threads or a Dask cluster (``python -m runtime.studies.montecarlo``);
- :mod:`.robustness` -- the robustness campaign of ``make robustness`` and its
  report (``python -m runtime.studies.robustness``);
- :mod:`.reference_check` -- the robustness Monte Carlo's cases on the reference
  integrator (``python -m runtime.studies.reference_check``);
- :mod:`.corrected` -- the corrected law (k_b = 1) against the paper's on Section V
  (``make corrected``, docs/corrected-law.md);
- :mod:`.physics` -- the compiled law and the comparison's peers on a MuJoCo car
  (``make physics``, docs/physics.md).

The comparison with peer controllers and the sampled-data study belong here too.
May import :mod:`runtime.sim` and :mod:`runtime.control`; nothing imports this
package but the tests and benchmarks (``tests/test_layout.py``).  Each study is its
own entry point, so this file imports none of them.
"""
