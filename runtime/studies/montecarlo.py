"""Monte Carlo over the compiled rollout: many sampled cases, per-run summaries.

>>> from runtime.studies.montecarlo import sample_cases, run_batch
>>> batch = run_batch(sample_cases(100, seed=1))        # doctest: +SKIP
>>> batch.table()["final_abs_d"].max()                  # doctest: +SKIP

Cases are drawn up front from one seeded generator (:func:`sample_cases`), so a
batch is deterministic: the same cases give the same summaries bit for bit,
whichever machine or worker runs them.  Locally the runs go to a thread pool
over the cores (the compiled loop releases the GIL: no processes to start, no
data to pickle).  With ``client=`` (a ``dask.distributed.Client``) or the CLI's
``--scheduler ADDRESS`` the same chunks of cases run as tasks on a Dask cluster;
each worker compiles the rollout into its own build cache on first use (it
needs a C compiler) and returns the summaries.  No server is started for a
local run.

``python -m runtime.studies.montecarlo --runs 1000 --out out/montecarlo`` writes
``summaries.csv`` (one row per run) and ``summary.json`` (settings and
aggregates) and prints the aggregates.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import csv
import dataclasses
import json
import math
import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import numpy as np
import tqdm

from runtime.control import default_threads
from runtime.sim.plant import RobotParams
from runtime.sim.rollout import CompiledRollout, RolloutCase, RolloutResult, Scheme, Workspace

#: Default radius of the ball of :attr:`RunSummary.time_to_ball`.
BALL = 0.05


def _range(name: str, value) -> tuple[float, float] | None:
    if value is None:
        return None
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r}: must be a (low, high) pair or None") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise ValueError(f"{name}={value!r}: must be finite with low <= high")
    return (lo, hi)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Sampling:
    """Uniform ranges of what :func:`sample_cases` draws; ``None`` keeps the base value.

    Parameters
    ----------
    l, r, m, I : (low, high)
        True wheelbase, wheel radius, mass and yaw inertia of the robot (the
        defaults span the paper's bounds [0.8, 1.4] x [0.2, 0.6] and 0.5-2x the
        Section V mass and inertia).
    d0, theta0, beta0 : (low, high), optional
        Offsets added to the base case's initial d, theta, beta.
    gain_scale : (low, high), optional
        A common factor on the backstepping gains k2, k3, k4.
    """

    l: tuple[float, float] | None = (0.8, 1.4)
    r: tuple[float, float] | None = (0.2, 0.6)
    m: tuple[float, float] | None = (0.5, 2.0)
    I: tuple[float, float] | None = (0.5, 2.0)
    d0: tuple[float, float] | None = None
    theta0: tuple[float, float] | None = None
    beta0: tuple[float, float] | None = None
    gain_scale: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, _range(f.name, getattr(self, f.name)))
        for name in ("l", "r", "m", "I", "gain_scale"):
            rng = getattr(self, name)
            if rng is not None and not rng[0] > 0:
                raise ValueError(f"{name}={rng!r}: must be > 0")


def sample_cases(n: int, *, seed: int = 0, base: RolloutCase | None = None,
                 sampling: Sampling | None = None) -> list[RolloutCase]:
    """``n`` cases: ``base`` (default :meth:`RolloutCase.paper`) with sampled values.

    One ``numpy.random.default_rng(seed)`` draws, per case and in a fixed order,
    every range of ``sampling`` that is not None.
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 0:
        raise ValueError(f"n={n!r}: must be an integer >= 0")
    base = RolloutCase.paper() if base is None else base
    sampling = Sampling() if sampling is None else sampling
    rng = np.random.default_rng(seed)

    def draw(name: str, default: float) -> float:
        r = getattr(sampling, name)
        return default if r is None else float(rng.uniform(r[0], r[1]))

    cases = []
    for _ in range(n):
        rb = base.robot
        robot = RobotParams(l=draw("l", rb.l), r=draw("r", rb.r), m=draw("m", rb.m),
                            I=draw("I", rb.I), I_s=rb.I_s, slope=rb.slope)
        s, d, th, beta = base.q0
        q0 = (s, d + draw("d0", 0.0), th + draw("theta0", 0.0), beta + draw("beta0", 0.0))
        k = draw("gain_scale", 1.0)
        ctrl = base.controller
        if sampling.gain_scale is not None:
            ctrl = dataclasses.replace(ctrl, k2=ctrl.k2 * k, k3=ctrl.k3 * k, k4=ctrl.k4 * k)
        cases.append(dataclasses.replace(base, robot=robot, q0=q0, controller=ctrl))
    return cases


@dataclasses.dataclass(frozen=True)
class RunSummary:
    """What one run did; every field is a plain number or string (JSON/CSV-able).

    Final values are at the last state reached (``t_end``); peaks and ranges
    over the whole run.  ``time_to_ball`` is the first time after which
    ``max(|d|, |theta|, |v1 - v1*|) <= ball`` holds to the end (NaN if it never
    settles or the run left the domain).
    """

    index: int
    m: float
    I: float
    l: float
    r: float
    completed: bool
    exit_reason: str  #: "" or the margin name / "nonfinite"
    exit_time: float  #: NaN if completed
    t_end: float
    steps: int
    final_abs_d: float
    final_abs_theta: float
    final_abs_v1_error: float
    peak_abs_tau1: float
    peak_abs_tau2: float
    bhat_min: float
    bhat_max: float
    chat_min: float
    chat_max: float
    time_to_ball: float

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def summarize(index: int, res: RolloutResult, ball: float = BALL) -> RunSummary:
    """The :class:`RunSummary` of one rollout result."""
    case, x = res.case, res.state
    d, th, v1 = x[:, 1], x[:, 2], x[:, 4]
    err = np.maximum(np.maximum(np.abs(d), np.abs(th)), np.abs(v1 - case.v1_ref))
    ttb = math.nan
    if res.completed and err[-1] <= ball:
        outside = np.flatnonzero(err > ball)
        ttb = 0.0 if outside.size == 0 else float(res.t[outside[-1] + 1])
    tau = np.abs(res.tau) if len(res.tau) else np.zeros((1, 2))
    rb = case.robot
    return RunSummary(
        index=index, m=rb.m, I=rb.I, l=rb.l, r=rb.r, completed=res.completed,
        exit_reason="" if res.exit is None else res.exit.reason,
        exit_time=math.nan if res.exit is None else res.exit.time,
        t_end=float(res.t[-1]), steps=len(res.t) - 1,
        final_abs_d=float(abs(d[-1])), final_abs_theta=float(abs(th[-1])),
        final_abs_v1_error=float(abs(v1[-1] - case.v1_ref)),
        peak_abs_tau1=float(tau[:, 0].max()), peak_abs_tau2=float(tau[:, 1].max()),
        bhat_min=float(x[:, 6].min()), bhat_max=float(x[:, 6].max()),
        chat_min=float(x[:, 7].min()), chat_max=float(x[:, 7].max()), time_to_ball=ttb)


@dataclasses.dataclass(frozen=True, eq=False)
class BatchResult:
    """Summaries in case order, the trajectories if requested, how it ran."""

    summaries: list[RunSummary]
    trajectories: list[RolloutResult] | None
    wall_s: float
    executor: str  #: "threads(N)" or "dask(ADDRESS)"

    def table(self) -> dict[str, np.ndarray]:
        """Column name -> array over the runs."""
        names = [f.name for f in dataclasses.fields(RunSummary)]
        return {n: np.array([getattr(s, n) for s in self.summaries]) for n in names}

    def aggregate(self) -> dict[str, float]:
        """Counts, exits by reason and the worst / median figures of the batch."""
        t = self.table()
        ok = t["completed"].astype(bool) if len(self.summaries) else np.zeros(0, bool)
        out: dict[str, float | dict] = {"runs": len(self.summaries), "completed": int(ok.sum()),
                                        "wall_s": self.wall_s}
        reasons: dict[str, int] = {}
        for s in self.summaries:
            if s.exit_reason:
                reasons[s.exit_reason] = reasons.get(s.exit_reason, 0) + 1
        out["exits"] = reasons
        if ok.any():
            for name in ("final_abs_d", "final_abs_theta", "final_abs_v1_error",
                         "peak_abs_tau1", "peak_abs_tau2", "time_to_ball"):
                col = t[name][ok]
                out[f"{name}_max"] = float(np.nanmax(col)) if np.isfinite(col).any() else math.nan
                out[f"{name}_median"] = float(np.nanmedian(col)) if np.isfinite(col).any() \
                    else math.nan
            out["settled"] = int(np.isfinite(t["time_to_ball"][ok]).sum())
            out["bhat_range"] = [float(t["bhat_min"][ok].min()), float(t["bhat_max"][ok].max())]
            out["chat_range"] = [float(t["chat_min"][ok].min()), float(t["chat_max"][ok].max())]
        return out


# --- execution ----------------------------------------------------------------------------

_RUNNER: CompiledRollout | None = None
_RUNNER_LOCK = threading.Lock()


def _runner() -> CompiledRollout:
    """One compiled rollout per process (built on first use, then shared by threads)."""
    global _RUNNER
    with _RUNNER_LOCK:
        if _RUNNER is None:
            _RUNNER = CompiledRollout()
        return _RUNNER


_LOCAL = threading.local()


def _workspace() -> Workspace:
    """This thread's reusable trajectory arrays."""
    if not hasattr(_LOCAL, "workspace"):
        _LOCAL.workspace = Workspace()
    return _LOCAL.workspace


def run_chunk(items: Sequence[tuple[int, RolloutCase]], trajectories: bool = False,
              ball: float = BALL) -> list[tuple[RunSummary, RolloutResult | None]]:
    """Run ``(index, case)`` pairs in this process: the unit of work of a batch
    (a top-level function, so that Dask can ship it to its workers)."""
    runner = _runner()
    ws = None if trajectories else _workspace()
    out = []
    for i, case in items:
        res = runner.run(case, workspace=ws)
        out.append((summarize(i, res, ball), res if trajectories else None))
    return out


def _chunks(cases: Sequence[RolloutCase], size: int) -> list[list[tuple[int, RolloutCase]]]:
    items = list(enumerate(cases))
    return [items[i:i + size] for i in range(0, len(items), size)]


def _collect(futures: Iterable, done_iter: Callable, total: int, progress: bool, desc: str):
    results = []
    with tqdm.tqdm(total=total, unit="run", disable=not progress, desc=desc,
                   mininterval=0.5, leave=False) as bar:
        for fut in done_iter(futures):
            chunk = fut.result()
            results.extend(chunk)
            bar.update(len(chunk))
    results.sort(key=lambda pair: pair[0].index)
    return results


def run_batch(cases: Sequence[RolloutCase], *, workers: int | None = None, client=None,
              trajectories: bool = False, progress: bool = True, ball: float = BALL,
              chunk: int | None = None) -> BatchResult:
    """Run every case; summaries (and optionally trajectories) in case order.

    Parameters
    ----------
    cases : sequence of RolloutCase
        E.g. from :func:`sample_cases`.
    workers : int, optional
        Threads of a local run (default: the cores available to this process).
    client : dask.distributed.Client, optional
        Run the chunks as tasks on this Dask cluster instead (``workers`` is
        then ignored).
    trajectories : bool
        Also return every :class:`~runtime.sim.rollout.RolloutResult` (memory:
        ~150 bytes per step and run).
    progress : bool
        A tqdm progress bar over the runs (on stderr).
    ball : float
        Radius of the ball of :attr:`RunSummary.time_to_ball`.
    chunk : int, optional
        Runs per task (default: about 8 tasks per worker, at most 50 runs).
    """
    cases = list(cases)
    for i, c in enumerate(cases):
        if not isinstance(c, RolloutCase):
            raise ValueError(f"cases[{i}]={c!r}: must be a RolloutCase")
    if not (isinstance(ball, (int, float)) and ball > 0):
        raise ValueError(f"ball={ball!r}: must be > 0")
    t0 = time.perf_counter()
    if client is not None:
        n_workers = max(1, len(client.scheduler_info().get("workers", {})))
        size = chunk or max(1, min(50, math.ceil(len(cases) / (8 * n_workers))))
        from dask.distributed import as_completed

        futures = client.map(run_chunk, _chunks(cases, size), trajectories=trajectories,
                             ball=ball, pure=False)
        results = _collect(futures, as_completed, len(cases), progress, "monte carlo (dask)")
        executor = f"dask({client.scheduler.address})"
    else:
        n = default_threads() if workers is None else int(workers)
        if n < 1:
            raise ValueError(f"workers={workers!r}: must be >= 1")
        size = chunk or max(1, min(50, math.ceil(len(cases) / (8 * n))))
        _runner()  # build once before the threads start
        with concurrent.futures.ThreadPoolExecutor(n) as pool:
            futures = [pool.submit(run_chunk, c, trajectories, ball)
                       for c in _chunks(cases, size)]
            results = _collect(futures, concurrent.futures.as_completed, len(cases), progress,
                               "monte carlo")
        executor = f"threads({n})"
    wall = time.perf_counter() - t0
    return BatchResult(summaries=[s for s, _ in results],
                       trajectories=[r for _, r in results] if trajectories else None,
                       wall_s=wall, executor=executor)


# --- CLI ----------------------------------------------------------------------------------


def _write(out: Path, batch: BatchResult, settings: dict) -> None:
    out.mkdir(parents=True, exist_ok=True)
    names = [f.name for f in dataclasses.fields(RunSummary)]
    with open(out / "summaries.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        for s in batch.summaries:
            w.writerow([getattr(s, n) for n in names])
    doc = {"settings": settings, "executor": batch.executor, "aggregate": batch.aggregate()}
    (out / "summary.json").write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m runtime.studies.montecarlo",
        description="Monte Carlo of the paper's scenario over sampled true robots "
                    "(compiled rollout); local cores by default, a Dask cluster with "
                    "--scheduler.")
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--t-final", type=float, default=20.0)
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--scheme", choices=[s.name.lower() for s in Scheme], default="zoh")
    ap.add_argument("--workers", type=int, default=None, help="local threads (default: cores)")
    ap.add_argument("--scheduler", metavar="ADDRESS",
                    help="run on the Dask cluster of this scheduler (e.g. tcp://host:8786)")
    ap.add_argument("--ball", type=float, default=BALL)
    ap.add_argument("--out", type=Path, default=Path("out/montecarlo"))
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    base = RolloutCase.paper(scheme=Scheme[args.scheme.upper()], dt=args.dt,
                             t_final=args.t_final)
    cases = sample_cases(args.runs, seed=args.seed, base=base)
    client = None
    if args.scheduler:
        from dask.distributed import Client

        client = Client(args.scheduler)
    try:
        batch = run_batch(cases, workers=args.workers, client=client,
                          progress=not args.no_progress, ball=args.ball)
    finally:
        if client is not None:
            client.close()
    settings = {"runs": args.runs, "seed": args.seed, "t_final": args.t_final, "dt": args.dt,
                "scheme": args.scheme, "ball": args.ball, "sampling": dataclasses.asdict(
                    Sampling()), "scheduler": args.scheduler}
    _write(args.out, batch, settings)
    agg = batch.aggregate()
    print(json.dumps(agg, indent=1, sort_keys=True))
    print(f"{args.runs} runs in {batch.wall_s:.2f} s on {batch.executor}; "
          f"wrote {args.out}/summaries.csv and summary.json", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
