"""Run every scenario x controller x seed, score each episode, tabulate and plot.

``run_benchmark(suite, controllers, radar, seeds, out_dir, n_workers, backend,
ray_address)`` spreads the episodes over worker processes (``backend="process"``:
multiprocessing, "spawn", one torch thread each) or Ray tasks
(``backend="ray"``), in batches of up to ``EPISODES_PER_BATCH`` episodes
stepped in lockstep with one radar call per cycle (``run_batch``), with a tqdm
progress bar, and returns one record per episode (the fields of
``train.scoring`` plus suite, seed, radar, friction, scenario family and
variant, speeds, the threat label, Euro NCAP-style points and the NeuroNCAP
score). Deployable controllers get the observation only; the
oracle alone gets the ground truth. Results are ordered by (scenario,
controller, seed) whatever the scheduling or the backend, and every episode is
seeded, so the output is the same for the same arguments. Three seeds by
default. With ``out_dir`` it writes, each file atomically and in this order:

- ``outcome_grid.png``: speed x scenario variant per controller, coloured like
  the Euro NCAP result grids (the worst seed of each cell);
- ``time_series.png``: gap, speed and deceleration of one scenario for every
  controller;
- ``metrics.png``: bars per metric and controller;
- ``benchmark.md``: per suite and controller: the composite score, collision,
  false-activation and nuisance-braking rates with Wilson intervals, the
  unavoidable runs, mean impact speed, Euro NCAP-style points, brake onset
  against the oracle's, stop gap, speed loss, peak deceleration and jerk; the
  failures by scenario family and friction; per-seed outcomes where the seeds
  disagree; and a paired table against the staged TTC AEB on the runs both avoid;
- ``benchmark.json``: the list of records, last, so that it is never newer
  than the plots beside it.
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import os
import sys
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from train.atomic_io import atomic_write_text, atomic_write_with
from train.scoring import (
    EpisodeTrace,
    compare_with_oracle,
    composite_score,
    episode_record,
    euroncap_points,
    neuroncap_score,
    scenario_kind,
    wilson_interval,
)

DEFAULT_CONTROLLERS: tuple[str, ...] = ("stopping_distance", "ttc", "learned", "oracle")
#: Seeds per scenario and controller by default: one seed hid failures that three show.
DEFAULT_SEEDS = 3
#: Where the shipped default policy lives (the "learned" controller's default path).
DEFAULT_MODEL_DIR = Path(__file__).resolve().parent / "models"
#: Grid colour bands: impact speed as a fraction of the ego's test speed.
GRID_BANDS: tuple[tuple[float, float], ...] = ((0.1, 0.75), (0.3, 0.5), (0.6, 0.25))
GRID_COLOURS = {1.0: "#3a9e3a", 0.75: "#f2d431", 0.5: "#f28c28", 0.25: "#8b5a2b", 0.0: "#d62728"}
#: Episodes a worker steps in lockstep (one radar call per cycle for all): the FMCW
#: chain processes a frame about twice as fast in a batch of 16 as alone.
EPISODES_PER_BATCH = 16


# --------------------------------------------------------------------------- jobs


@dataclass(frozen=True)
class Job:
    """One episode to run (picklable: goes to a worker process)."""

    index: int
    suite: str
    scenario: Any  # env.scenarios.Scenario
    controller: str
    controller_kwargs: tuple[tuple[str, Any], ...]
    radar: str
    seed: int
    keep_trace: bool
    faults: Any = None  # radar.RadarFaults (None: healthy, or the scenario's own)
    faults_name: str = "none"
    radar_overrides: tuple[tuple[str, Any], ...] = ()


def _check_radar(radar: str, overrides: Mapping[str, Any] | None) -> None:
    """Build the radar once here, so a bad name or config field fails before any episode."""
    from radar.registry import make_radar

    if overrides is not None and not isinstance(overrides, Mapping):
        raise ValueError(f"run_benchmark.radar_overrides must be a mapping, got {overrides!r}")
    try:
        make_radar(radar, **dict(overrides or {}))
    except TypeError as exc:
        raise ValueError(f"run_benchmark.radar_overrides: {exc}") from None


def resolve_faults(faults: Any) -> list[tuple[str, Any]]:
    """(name, RadarFaults or None) conditions from None, a preset name (or "a,b"), a
    ``RadarFaults``, or a list of these; None and "none" mean a healthy radar."""
    from radar.faults import RadarFaults, parse_fault_presets

    if faults is None:
        return [("none", None)]
    items = faults if isinstance(faults, list | tuple) else [faults]
    out: list[tuple[str, Any]] = []
    for i, item in enumerate(items):
        if isinstance(item, str):
            out += [(n, None if f.healthy else f) for n, f in parse_fault_presets(item)]
        elif isinstance(item, RadarFaults):
            out.append(("none" if item.healthy else f"custom{i}", None if item.healthy else item))
        else:
            raise ValueError(f"run_benchmark.faults must be preset names or radar.RadarFaults, "
                             f"got {item!r}")
    names = [n for n, _ in out]
    if len(set(names)) != len(names):
        raise ValueError(f"run_benchmark.faults names a condition twice: {names}")
    return out


def resolve_suite(suite: str | Sequence[Any]) -> list[tuple[str, Any]]:
    """(suite name, Scenario) pairs from a suite name ("quick", "default", "euroncap,traffic")
    or scenario names, or a list of scenario names / Scenario objects (suite "custom").

    "default" and "all" name each scenario by the part suite it comes from; a scenario
    named twice runs once.
    """
    from env import scenarios as sc

    if isinstance(suite, str):
        out: list[tuple[str, Any]] = []
        for name in (s.strip() for s in suite.split(",") if s.strip()):
            if name in sc.SUITE_NAMES:
                out.extend(sc.suite_parts(name))
            else:
                out.append(("custom", sc.get_scenario(name)))
        if not out:
            raise ValueError(f"run_benchmark.suite names no scenarios: {suite!r}")
    else:
        out = [("custom", sc.get_scenario(item) if isinstance(item, str) else item)
               for item in suite]
        if not out:
            raise ValueError("run_benchmark.suite is empty")
    seen: set[str] = set()
    unique = []
    for part, scenario in out:
        if scenario.name not in seen:
            seen.add(scenario.name)
            unique.append((part, scenario))
    return unique


def resolve_controllers(
    controllers: Sequence[str | tuple[str, Mapping[str, Any]]] | Mapping[str, Mapping[str, Any]],
) -> list[tuple[str, dict[str, Any]]]:
    """(name, kwargs) pairs. "learned" without a path uses ``DEFAULT_MODEL_DIR``."""
    from controller import controller_names

    items: Iterable[Any]
    if isinstance(controllers, str):
        items = [c.strip() for c in controllers.split(",") if c.strip()]
    elif isinstance(controllers, Mapping):
        items = list(controllers.items())
    else:
        items = controllers
    out: list[tuple[str, dict[str, Any]]] = []
    valid = controller_names()
    for item in items:
        name, kwargs = (item, {}) if isinstance(item, str) else (item[0], dict(item[1]))
        if name not in valid:
            raise ValueError(
                f"run_benchmark.controllers: {name!r} is not one of {', '.join(valid)}"
            )
        if name == "learned":
            kwargs.setdefault("path", str(DEFAULT_MODEL_DIR))
            if not Path(kwargs["path"]).exists():
                raise ValueError(
                    f"run_benchmark.controllers: no learned policy at {kwargs['path']}; "
                    "train one (radarbrake train) or pass ('learned', {'path': ...})"
                )
        out.append((name, kwargs))
    if not out:
        raise ValueError("run_benchmark.controllers is empty")
    names = [n for n, _ in out]
    if len(set(names)) != len(names):
        raise ValueError(f"run_benchmark.controllers lists a name twice: {names}")
    return out


def _seeds(seeds: int | Sequence[int]) -> list[int]:
    if isinstance(seeds, int | np.integer):
        if seeds < 1:
            raise ValueError(f"run_benchmark.seeds must be >= 1, got {seeds!r}")
        return list(range(int(seeds)))
    out = [int(s) for s in seeds]
    if not out:
        raise ValueError("run_benchmark.seeds is empty")
    return out


def pick_showcase(pairs: Sequence[tuple[str, Any]]) -> str:
    """The scenario drawn in the time-series plot: a threat run nearest 50 km/h
    (CCRs at full overlap on a dry road, started at TTC 4 s, first)."""
    threat = [s for _, s in pairs if s.threat_expected] or [s for _, s in pairs]

    def key(s: Any) -> tuple[float, int, int, int]:
        full_overlap = dict(s.params).get("overlap_pct", 100.0) == 100.0
        return (
            abs(s.ego_speed_kph - 50.0),
            0 if s.family == "CCRs" else 1,
            0 if full_overlap else 1,
            0 if s.mu == 1.0 and dict(s.params).get("start_ttc_s", 4.0) == 4.0 else 1,
        )

    return min(threat, key=key).name


# --------------------------------------------------------------------------- one episode

_WORKER_CONTROLLERS: dict[tuple[str, tuple[tuple[str, Any], ...]], list[Any]] = {}


#: Set in the environment the workers are spawned with: BLAS reads these when
#: numpy loads, before any initializer runs. One thread per worker, since the
#: workers already fill the cores (oversubscribed BLAS threads ran 3x slower here).
_ONE_THREAD = {v: "1" for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}


def _worker_init(uses_torch: bool) -> None:
    """One torch thread per worker (BLAS is limited through ``_ONE_THREAD``)."""
    if uses_torch:
        import torch

        torch.set_num_threads(1)


def _controllers_for(jobs: Sequence[Job]) -> list[Any]:
    """One controller instance per job of a batch (they run at the same time), each built
    once per worker and reused by later batches (``reset`` starts every episode afresh)."""
    from controller import make_controller

    out, taken = [], {}
    for job in jobs:
        key = (job.controller, job.controller_kwargs)
        slot = taken.get(key, 0)
        taken[key] = slot + 1
        built = _WORKER_CONTROLLERS.setdefault(key, [])
        if slot == len(built):
            built.append(make_controller(job.controller, **dict(job.controller_kwargs)))
        out.append(built[slot])
    return out


def scenario_facts(scenario: Any) -> dict[str, Any]:
    """Family, variant (name without the ego speed), speeds, threat label of a Scenario."""
    ego = float(scenario.ego_speed_kph)
    params = dict(scenario.params)
    if "target_speed_kph" in params:
        target = float(params["target_speed_kph"])
    elif scenario.agents:
        nearest = min(scenario.agents, key=lambda a: (abs(a.y_m) > 1.0, a.x_m))
        target = max(float(nearest.speed_mps) * 3.6, 0.0)
    else:
        target = 0.0
    token = f"{ego:g}kph"
    parts = scenario.name.split("_")
    if token in parts:
        parts.remove(token)
    return {
        "family": scenario.family or scenario.name,
        "variant": "_".join(parts),
        "ego_speed_kph": ego,
        "target_speed_kph": target,
        "threat_expected": bool(scenario.threat_expected),
    }


def run_episode(job: Job) -> dict[str, Any]:
    """Run one episode; returns {"index", "record", "trace" (dict of lists or None)}.

    A deployable controller gets the scenario's nominal capability at reset and
    the observation every cycle; only the oracle gets the ground truth
    (``controller.oracle.WorldMirror``). Every record says whether the run was
    physically unavoidable (full braking from the first cycle still touches).
    The same as ``run_batch([job])[0]``.
    """
    return run_batch([job])[0]


def run_batch(jobs: Sequence[Job]) -> list[dict[str, Any]]:
    """Run many episodes in lockstep, their radar cycles batched: one ``observe_batch``
    call per radar and cycle for all the episodes still running.

    Each episode's randomness comes from its own env's generator (the radar
    takes one generator per scene), so every result is ``run_episode``'s for
    that job alone, bit for bit, whatever else shares the batch.
    """
    from env.radar_pool import RadarPool

    runs: list[_EpisodeRun] = []
    pools: dict[tuple[Any, ...], RadarPool] = {}
    for job, controller in zip(jobs, _controllers_for(jobs), strict=True):
        run = _EpisodeRun(job, controller)
        key = (job.radar, job.radar_overrides, job.faults)
        pool = pools.setdefault(key, run.env.radar_pool)
        if not pool.stateful:  # share radar instances so that scenes batch together
            run.env.radar_pool = pool
        runs.append(run)
    try:
        _observe_all(runs, [r.begin() for r in runs], first=True)
        active = [r for r in runs if not r.done]
        while active:
            _observe_all(active, [r.advance() for r in active], first=False)
            active = [r for r in active if not r.done]
        return [r.result() for r in runs]
    finally:
        for r in runs:
            r.env.close()


def _observe_all(runs: Sequence[_EpisodeRun], scenes: Sequence[Any], first: bool) -> None:
    """One radar call per radar instance for these runs' scenes, then each run's finish."""
    groups: dict[int, list[int]] = {}
    for i, r in enumerate(runs):
        groups.setdefault(id(r.env.radar), []).append(i)
    for members in groups.values():
        radar = runs[members[0]].env.radar
        dets = radar.observe_batch([scenes[i] for i in members],
                                   [runs[i].env.np_random for i in members])
        for i, d in zip(members, dets, strict=True):
            runs[i].finish_reset(d) if first else runs[i].finish_step(d)


class _EpisodeRun:
    """One benchmark episode stepped from outside (the env's two-phase step)."""

    def __init__(self, job: Job, controller: Any) -> None:
        from env.brake_env import RadarBrakeEnv

        self.job, self.controller = job, controller
        # No reward: the records score the run themselves (the reward's truth rollout is
        # a tenth of a benchmark step otherwise).
        self.env = RadarBrakeEnv(scenario=job.scenario, radar=job.radar, radar_faults=job.faults,
                                 radar_overrides=dict(job.radar_overrides) or None,
                                 with_reward=False)
        self.oracle = bool(controller.reads_ground_truth)
        self.rows: list[dict[str, Any]] = []
        self.done = False

    def begin(self) -> Any:
        """Seed and reset the env up to its first scene."""
        import gymnasium as gym

        gym.Env.reset(self.env, seed=self.job.seed)
        return self.env.begin_reset(None)

    def finish_reset(self, dets: Any) -> None:
        from controller.oracle import WorldMirror, physically_unavoidable

        self.obs, self.info = self.env.finish_reset(dets)
        self.controller.reset(self.job.scenario.capability)
        self.mirror = WorldMirror(self.job.scenario, self.env.dt)
        self.truth = self.mirror.reset(self.info)
        self.unavoidable = physically_unavoidable(self.truth)

    def advance(self) -> Any:
        """The controller's action on this cycle's observation, the world one step on."""
        c = self.controller
        self.action = c.act_with_truth(self.obs, self.truth) if self.oracle else c.act(self.obs)
        self.warning = bool(c.warning)
        self.state = _state_row(self.info)
        return self.env.advance_world(self.action)

    def finish_step(self, dets: Any) -> None:
        from controller import action_to_decel

        self.obs, _, terminated, truncated, info = self.env.finish_step(dets)
        self.info = info
        self.done = terminated or truncated
        if self.oracle and not self.done:
            self.truth = self.mirror.step(info)
        demand = info.get("brake_demand_mps2")
        if demand is None:
            demand = action_to_decel(self.action,
                                     info["ego_vehicle"].params.nominal_brake_limit_mps2)
        self.state.update(brake_demand_mps2=float(demand), warning=self.warning)
        self.rows.append(self.state)

    def result(self) -> dict[str, Any]:
        job, info, rows = self.job, self.info, self.rows
        final = _state_row(info)
        final.update(brake_demand_mps2=rows[-1]["brake_demand_mps2"], warning=rows[-1]["warning"])
        rows = [*rows, final]
        trace = EpisodeTrace.from_steps(rows)
        facts = scenario_facts(job.scenario)
        collided = bool(info.get("collision", False))
        impact = float(info.get("impact_speed_kph", 0.0)) if collided else 0.0
        record = episode_record(
            trace,
            job.scenario.name,
            job.controller,
            threat_expected=facts["threat_expected"],
            collided=collided,
            impact_speed_kph=impact,
            unavoidable=self.unavoidable,
            extra={"suite": job.suite, "seed": job.seed, "radar": job.radar,
                   "mu": job.scenario.mu, "faults": job.faults_name, **facts},
        )
        record.update(_points(record))
        record["steps"] = len(rows) - 1
        keep = ({name: getattr(trace, name).tolist() for name in _TRACE_KEEP}
                if job.keep_trace else None)
        return {"index": job.index, "record": record, "trace": keep}


_TRACE_KEEP = ("time_s", "gap_m", "ego_speed_mps", "decel_mps2", "brake_demand_mps2")


def _state_row(info: Mapping[str, Any]) -> dict[str, Any]:
    truth = info["truth"]
    gap = float(truth["gap_m"])
    return {
        "time_s": float(info["time_s"]),
        "gap_m": gap,
        "closing_speed_mps": float(truth["closing_speed_mps"]) if math.isfinite(gap) else 0.0,
        "ttc_s": float(truth["ttc_s"]),
        "ego_speed_mps": float(truth["ego_speed_mps"]),
        "decel_mps2": max(-float(truth["ego_accel_mps2"]), 0.0),
    }


def _points(record: Mapping[str, Any]) -> dict[str, Any]:
    kind = scenario_kind(record["family"])
    ego, target = record["ego_speed_kph"], record["target_speed_kph"]
    collided, impact = record["collided"], record["impact_speed_kph"]
    ncap = (
        euroncap_points(kind, ego, impact, collided, target_speed_kph=min(target, ego))
        if kind is not None
        else None
    )
    reference = ego - target if ego - target > 1.0 else ego
    neuro = neuroncap_score(collided, impact, reference) if record["threat_expected"] else None
    return {"ncap_points": ncap, "neuroncap_score": neuro, "grid_points": _grid_points(record)}


def _grid_points(record: Mapping[str, Any]) -> float:
    if not record["collided"]:
        return 1.0
    fraction = record["impact_speed_kph"] / max(record["ego_speed_kph"], 1e-9)
    for limit, points in GRID_BANDS:
        if fraction < limit:
            return points
    return 0.0


# --------------------------------------------------------------------------- the run


BACKENDS: tuple[str, ...] = ("process", "ray")


def run_benchmark(
    suite: str | Sequence[Any],
    controllers: Sequence[str | tuple[str, Mapping[str, Any]]]
    | Mapping[str, Mapping[str, Any]] = DEFAULT_CONTROLLERS,
    radar: str = "fmcw_dbf",
    seeds: int | Sequence[int] = DEFAULT_SEEDS,
    out_dir: str | Path | None = None,
    n_workers: int | None = None,
    showcase: str | None = None,
    progress: bool = True,
    backend: str = "process",
    ray_address: str | None = None,
    faults: Any = None,
    radar_overrides: Mapping[str, Any] | None = None,
    episodes_per_batch: int = EPISODES_PER_BATCH,
) -> list[dict[str, Any]]:
    """Every scenario x controller x seed; records in (scenario, controller, seed) order.

    ``backend`` "process" (default) spreads the episodes over a spawned
    multiprocessing pool of ``n_workers`` (None = every core; 1 runs in this
    process); "ray" makes each episode a Ray task, on a local Ray started with
    ``n_workers`` CPUs, on the cluster at ``ray_address``, or on the Ray this
    process already initialised. The records are the same either way.
    ``faults``: a ``radar.RadarFaults``, a preset name (``radar.FAULT_PRESETS``),
    or a list of either, each run over the whole grid (records carry its name
    in ``faults``; a scenario's own ``radar_faults`` win over "none").
    ``radar_overrides``: config fields of the named radar (e.g.
    ``{"interference_mitigation": "zero"}``), the same for every run. With
    ``out_dir`` the JSON, the Markdown table and the plots are written there
    (``write_outputs``); a path that exists and is not a directory fails
    before any episode runs. ``episodes_per_batch``: episodes a worker steps in
    lockstep with one radar call per cycle (``run_batch``); it changes the
    speed only, never a record.
    """
    if backend not in BACKENDS:
        raise ValueError(f"run_benchmark.backend must be one of {', '.join(BACKENDS)}, "
                         f"got {backend!r}")
    if ray_address is not None and backend != "ray":
        raise ValueError("run_benchmark.ray_address needs backend='ray'")
    if isinstance(episodes_per_batch, bool) or not isinstance(episodes_per_batch, int) \
            or episodes_per_batch < 1:
        raise ValueError(f"run_benchmark.episodes_per_batch must be an int >= 1, "
                         f"got {episodes_per_batch!r}")
    if out_dir is not None and Path(out_dir).exists() and not Path(out_dir).is_dir():
        raise ValueError(f"run_benchmark.out_dir {str(out_dir)!r} exists and is not a directory")
    pairs = resolve_suite(suite)
    ctrls = resolve_controllers(controllers)
    seed_list = _seeds(seeds)
    conditions = resolve_faults(faults)
    _check_radar(radar, radar_overrides)
    show = showcase or pick_showcase(pairs)
    jobs: list[Job] = []
    for fault_name, fault in conditions:
        for suite_name, scenario in pairs:
            for name, kwargs in ctrls:
                for seed in seed_list:
                    jobs.append(
                        Job(
                            index=len(jobs),
                            suite=suite_name,
                            scenario=scenario,
                            controller=name,
                            controller_kwargs=tuple(sorted(kwargs.items())),
                            radar=radar,
                            seed=seed,
                            keep_trace=(scenario.name == show and seed == seed_list[0]
                                        and fault_name == conditions[0][0]),
                            faults=fault,
                            faults_name=fault_name,
                            radar_overrides=tuple(sorted((radar_overrides or {}).items())),
                        )
                    )
    workers = (os.cpu_count() or 1) if n_workers is None else int(n_workers)
    if workers < 1:
        raise ValueError(f"run_benchmark.n_workers must be >= 1, got {n_workers!r}")
    workers = min(workers, len(jobs))
    if backend == "ray":
        results = _run_jobs_ray(jobs, workers, progress, ray_address, episodes_per_batch)
    else:
        results = _run_jobs(jobs, workers, progress, episodes_per_batch)
    results.sort(key=lambda r: r["index"])
    records = compare_with_oracle([r["record"] for r in results])
    traces = {r["record"]["controller"]: r["trace"] for r in results if r["trace"] is not None}
    if out_dir is not None:
        meta = {
            "suite": suite if isinstance(suite, str) else "custom",
            "controllers": [n for n, _ in ctrls],
            "radar": radar,
            "seeds": seed_list,
            "faults": [n for n, _ in conditions],
            "radar_overrides": dict(radar_overrides or {}),
            "episodes": len(records),
            "showcase": show,
        }
        write_outputs(records, traces, Path(out_dir), meta)
    return records


def spawn_safe_main() -> bool:
    """Whether spawned workers can re-import this program's ``__main__``.

    A script read from stdin (``python - < run.py``) names ``<stdin>`` as its
    file; every spawned worker dies trying to run it and a pool would wait
    for ever.
    """
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    if path is None or getattr(main, "__spec__", None) is not None:
        return True
    return os.path.exists(path)


def batches(jobs: Sequence[Job], workers: int,
            size: int = EPISODES_PER_BATCH) -> list[list[Job]]:
    """Consecutive jobs in batches of at most ``size``, small enough that every worker
    gets several (each batch runs where a worker is free)."""
    if size < 1:
        raise ValueError(f"run_benchmark.episodes_per_batch must be >= 1, got {size!r}")
    per = max(1, min(size, math.ceil(len(jobs) / (4 * max(workers, 1)))))
    return [list(jobs[i:i + per]) for i in range(0, len(jobs), per)]


def _run_jobs(jobs: list[Job], workers: int, progress: bool,
              size: int = EPISODES_PER_BATCH) -> list[dict[str, Any]]:
    from tqdm.auto import tqdm

    if workers > 1 and not spawn_safe_main():
        warnings.warn(
            "run_benchmark: this program's __main__ cannot be re-imported by spawned workers "
            "(a script read from stdin?); running the episodes in this process instead. Save "
            "the script to a file (with an `if __name__ == '__main__':` guard) to use workers.",
            RuntimeWarning,
            stacklevel=3,
        )
        workers = 1
    bar = tqdm(total=len(jobs), desc="benchmark", unit="ep", disable=not progress)
    try:
        if workers == 1:
            out = []
            for batch in batches(jobs, 1, size):
                out += run_batch(batch)
                bar.update(len(batch))
            return out
        ctx = mp.get_context("spawn")
        uses_torch = any(job.controller == "learned" for job in jobs)
        saved = {k: os.environ.get(k) for k in _ONE_THREAD}
        os.environ.update(_ONE_THREAD)
        try:
            with ctx.Pool(workers, initializer=_worker_init, initargs=(uses_torch,)) as pool:
                out = []
                for result in pool.imap_unordered(run_batch, batches(jobs, workers, size),
                                                  chunksize=1):
                    out += result
                    bar.update(len(result))
                return out
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
    finally:
        bar.close()


def _ray_batch(jobs: list[Job]) -> list[dict[str, Any]]:
    """One Ray task: a batch of episodes, with one torch thread in the worker (as the pool's)."""
    _worker_init(any(job.controller == "learned" for job in jobs))
    return run_batch(jobs)


def _run_jobs_ray(
    jobs: list[Job], workers: int, progress: bool, address: str | None,
    size: int = EPISODES_PER_BATCH,
) -> list[dict[str, Any]]:
    """Each batch of jobs (``batches``) a Ray task (one CPU each); Ray is started here
    unless it already runs."""
    try:
        import ray
    except ImportError:
        raise ValueError(
            "run_benchmark.backend='ray' needs Ray: pip install 'radarbrake[ray]'"
        ) from None
    from tqdm.auto import tqdm

    started = not ray.is_initialized()
    if started:
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if address is None:
            kwargs["num_cpus"] = workers
        ray.init(address=address, runtime_env={"env_vars": dict(_ONE_THREAD)}, **kwargs)
    bar = tqdm(total=len(jobs), desc="benchmark (ray)", unit="ep", disable=not progress)
    try:
        task = ray.remote(num_cpus=1)(_ray_batch)
        pending = [task.remote(batch) for batch in batches(jobs, workers, size)]
        out = []
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for result in ray.get(done):
                out.extend(result)
                bar.update(len(result))
        return out
    finally:
        bar.close()
        if started:
            ray.shutdown()


# --------------------------------------------------------------------------- tables


def _median(values: Iterable[float | None]) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.median(v)) if v else None


def _mean(values: Iterable[float | None]) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.mean(v)) if v else None


def _ci(k: int, n: int) -> tuple[float, float] | None:
    return wilson_interval(k, n) if n else None


def summarize(records: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per (suite, controller), in first-seen order, plus an "all" row per controller.

    Every rate comes with its 95 % Wilson interval (``*_ci``). Records of
    radar-fault conditions other than "none" form suites of their own,
    named ``suite [faults]``.
    """
    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for r in records:
        suite_name = r.get("suite", "custom")
        if r.get("faults", "none") != "none":
            suite_name = f"{suite_name} [{r['faults']}]"
        groups.setdefault((suite_name, r["controller"]), []).append(r)
    suites = list(dict.fromkeys(s for s, _ in groups))
    if len(suites) > 1:
        for r in records:
            groups.setdefault(("all", r["controller"]), []).append(r)
    rows = []
    for (suite_name, ctrl), rs in groups.items():
        threat = [r for r in rs if r["threat_expected"]]
        benign = [r for r in rs if not r["threat_expected"]]
        hits = [r for r in threat if r["collided"]]
        unavoidable = [r for r in threat if r.get("unavoidable")]
        avoidable = [r for r in threat if not r.get("unavoidable")]
        avoidable_hits = [r for r in avoidable if r["collided"]]
        ncap = [r["ncap_points"] for r in threat if r.get("ncap_points") is not None]
        fa = sum(bool(r["false_activation"]) for r in benign)
        judged = [r for r in threat if r.get("nuisance_braking") is not None]
        nuisance = sum(bool(r["nuisance_braking"]) for r in judged)
        rows.append(
            {
                "suite": suite_name,
                "controller": ctrl,
                "composite": composite_score(rs),
                "runs": len(rs),
                "threat_runs": len(threat),
                "collisions": len(hits),
                "collision_rate": len(hits) / len(threat) if threat else None,
                "collision_ci": _ci(len(hits), len(threat)),
                "unavoidable_runs": len(unavoidable),
                "avoidable_runs": len(avoidable),
                "avoidable_collisions": len(avoidable_hits),
                "avoidable_collision_rate": len(avoidable_hits) / len(avoidable)
                if avoidable else None,
                "avoidable_collision_ci": _ci(len(avoidable_hits), len(avoidable)),
                "mean_impact_kph": _mean(r["impact_speed_kph"] for r in hits),
                "ncap_points": float(np.sum(ncap)) if ncap else None,
                "ncap_max": len(ncap),
                "benign_runs": len(benign),
                "false_activations": fa,
                "false_activation_rate": fa / len(benign) if benign else None,
                "false_activation_ci": _ci(fa, len(benign)),
                "nuisance_runs": len(judged),
                "nuisance_brakings": nuisance,
                "nuisance_rate": nuisance / len(judged) if judged else None,
                "nuisance_ci": _ci(nuisance, len(judged)),
                "median_warning_ttc_s": _median(r["warning_ttc_s"] for r in threat),
                "median_onset_ttc_s": _median(r["brake_onset_ttc_s"] for r in threat),
                "median_onset_vs_oracle_s": _median(r.get("onset_vs_oracle_s") for r in threat),
                "median_stop_gap_m": _median(r.get("stop_gap_m") for r in threat),
                "mean_speed_loss_kph": _mean(r.get("speed_loss_kph") for r in benign),
                "mean_peak_decel_mps2": _mean(r["max_decel_mps2"] for r in threat),
                "mean_decel_mps2": _mean(r.get("mean_decel_mps2") for r in threat),
                "mean_peak_jerk_mps3": _mean(r["max_jerk_mps3"] for r in threat),
            }
        )
    return rows


def outcome(record: Mapping[str, Any]) -> str:
    """A run's outcome in a few characters: "hit 12" (impact km/h), "FA 3.1" (peak m/s^2),
    "nuisance", or "ok"."""
    if record["collided"]:
        return f"hit {record['impact_speed_kph']:.0f}"
    if record["false_activation"]:
        return f"FA {record['max_decel_mps2']:.1f}"
    if record.get("nuisance_braking"):
        return "nuisance"
    return "ok"


def seed_disagreements(records: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """(scenario, controller) groups whose outcome differs between seeds, with each seed's."""
    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for r in records:
        groups.setdefault((r["scenario"], r["controller"]), []).append(r)
    out = []
    for (scenario, ctrl), rs in groups.items():
        kinds = {outcome(r).split(" ")[0] for r in rs}
        if len(rs) > 1 and len(kinds) > 1:
            out.append({"scenario": scenario, "controller": ctrl,
                        "outcomes": {int(r["seed"]): outcome(r) for r in rs}})
    return out


def failures_by_family(records: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per (controller, family, road friction): collisions, false activations and nuisance
    brakings, for the groups that have any."""
    groups: dict[tuple[str, str, float], list[Mapping[str, Any]]] = {}
    for r in records:
        key = (r["controller"], str(r["family"]), float(r.get("mu", 1.0)))
        groups.setdefault(key, []).append(r)
    out = []
    for (ctrl, family, mu), rs in groups.items():
        threat = [r for r in rs if r["threat_expected"]]
        row = {
            "controller": ctrl, "family": family, "mu": mu, "runs": len(rs),
            "collisions": sum(r["collided"] for r in threat), "threat_runs": len(threat),
            "unavoidable": sum(bool(r.get("unavoidable")) for r in threat),
            "false_activations": sum(bool(r["false_activation"]) for r in rs),
            "benign_runs": len(rs) - len(threat),
            "nuisance": sum(bool(r.get("nuisance_braking")) for r in threat),
        }
        if row["collisions"] or row["false_activations"] or row["nuisance"]:
            out.append(row)
    return out


def paired_against(
    records: Sequence[Mapping[str, Any]], reference: str = "ttc"
) -> list[dict[str, Any]]:
    """Per controller: mean peak decel and jerk against ``reference`` on the threat
    runs (same scenario and seed) that both avoid, and on those runs the median brake
    onset minus the oracle's (``onset_vs_oracle_s``: seconds, negative = earlier)."""
    by_key = {(r["scenario"], r["seed"], r["controller"]): r for r in records}
    ctrls = list(dict.fromkeys(r["controller"] for r in records))
    rows = []
    for c in ctrls:
        if c == reference:
            continue
        both = [
            (r, by_key[(r["scenario"], r["seed"], reference)])
            for r in records
            if r["controller"] == c
            and r["threat_expected"]
            and (r["scenario"], r["seed"], reference) in by_key
            and not r["collided"]
            and not by_key[(r["scenario"], r["seed"], reference)]["collided"]
        ]
        # The same quantity as the summary's onset column (time, negative = earlier),
        # on the runs both avoid.
        onset = [a["onset_vs_oracle_s"] for a, _ in both
                 if a.get("onset_vs_oracle_s") is not None]
        rows.append(
            {
                "controller": c,
                "reference": reference,
                "both_avoid": len(both),
                "peak_decel_mps2": _mean(a["max_decel_mps2"] for a, _ in both),
                "reference_peak_decel_mps2": _mean(b["max_decel_mps2"] for _, b in both),
                "peak_jerk_mps3": _mean(a["max_jerk_mps3"] for a, _ in both),
                "reference_peak_jerk_mps3": _mean(b["max_jerk_mps3"] for _, b in both),
                "onset_minus_oracle_s": _median(onset) if c != "oracle" else None,
            }
        )
    return rows


def _f(x: float | None, fmt: str = "{:.2f}") -> str:
    return "—" if x is None else fmt.format(x)


def _rate(rate: float | None, ci: tuple[float, float] | None, k: int, n: int) -> str:
    if rate is None or ci is None:
        return "—"
    return f"{k}/{n} = {100 * rate:.0f}% [{100 * ci[0]:.0f}, {100 * ci[1]:.0f}]"


#: At most this many per-seed disagreement rows go into benchmark.md.
MAX_SEED_ROWS = 80


def markdown_table(records: Sequence[Mapping[str, Any]], meta: Mapping[str, Any]) -> str:
    """benchmark.md: the per-suite table, failures by family, per-seed outcomes where the
    seeds disagree, and the paired comparison."""
    lines = [
        "# Benchmark",
        "",
        f"Suite `{meta.get('suite')}`, radar `{meta.get('radar')}`, seeds {meta.get('seeds')}, "
        f"{meta.get('episodes')} episodes.",
        "",
        "Rates carry their 95 % Wilson interval. Collisions are over runs where a collision was "
        "coming (threat runs); *unavoidable* runs are those where full braking from the first "
        "cycle still touches, and the avoidable-collision column leaves them out. Impact speed "
        "is the relative speed at contact, mean over collisions; Euro NCAP-style points are "
        "summed over CCR runs. False activation = peak braking >= 0.25 g (2.4525 m/s²) where no "
        "collision was coming. Nuisance = braking >= 1 m/s² more than 1 s before the oracle's "
        "onset (same scenario and seed), over threat runs. Onset vs oracle = brake onset minus "
        "the oracle's, median (negative = earlier). Stop gap = gap at standstill, median. Speed "
        "loss: mean over no-threat runs. Peak deceleration and jerk: means over threat runs. "
        "Composite (0-100, higher is better) = 100 x (0.6 A + 0.25 (1 - FA rate) + 0.15 "
        "(1 - nuisance rate)), A = mean NeuroNCAP score / 5 over avoidable threat runs.",
        "",
        "| suite | controller | composite | collisions | avoidable collisions | unavoidable "
        "| mean impact km/h | NCAP points | false activations | nuisance braking "
        "| onset vs oracle s | stop gap m | speed loss km/h | peak decel m/s² | peak jerk m/s³ |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in summarize(records):
        ncap = "—" if row["ncap_points"] is None else f"{row['ncap_points']:.2f}/{row['ncap_max']}"
        cells = [
            row["suite"],
            row["controller"],
            _f(row["composite"], "{:.1f}"),
            _rate(row["collision_rate"], row["collision_ci"], row["collisions"],
                  row["threat_runs"]),
            _rate(row["avoidable_collision_rate"], row["avoidable_collision_ci"],
                  row["avoidable_collisions"], row["avoidable_runs"]),
            str(row["unavoidable_runs"]),
            _f(row["mean_impact_kph"], "{:.1f}"),
            ncap,
            _rate(row["false_activation_rate"], row["false_activation_ci"],
                  row["false_activations"], row["benign_runs"]),
            _rate(row["nuisance_rate"], row["nuisance_ci"], row["nuisance_brakings"],
                  row["nuisance_runs"]),
            _f(row["median_onset_vs_oracle_s"]),
            _f(row["median_stop_gap_m"], "{:.1f}"),
            _f(row["mean_speed_loss_kph"], "{:.1f}"),
            _f(row["mean_peak_decel_mps2"]),
            _f(row["mean_peak_jerk_mps3"], "{:.1f}"),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    failures = failures_by_family(records)
    if failures:
        lines += [
            "",
            "## Failures by scenario family and road friction",
            "",
            "| controller | family | mu | collisions (unavoidable) | false activations "
            "| nuisance braking |",
            "|---|---|---|---|---|---|",
        ]
        for f in failures:
            lines.append(
                f"| {f['controller']} | {f['family']} | {f['mu']:g} | {f['collisions']}/"
                f"{f['threat_runs']} ({f['unavoidable']}) | {f['false_activations']}/"
                f"{f['benign_runs']} | {f['nuisance']}/{f['threat_runs']} |"
            )
    differ = seed_disagreements(records)
    if differ:
        seeds = sorted({s for d in differ for s in d["outcomes"]})
        lines += [
            "",
            "## Per-seed outcomes where the seeds disagree",
            "",
            "| scenario | controller | " + " | ".join(f"seed {s}" for s in seeds) + " |",
            "|---|---|" + "---|" * len(seeds),
        ]
        for d in differ[:MAX_SEED_ROWS]:
            cells = [d["outcomes"].get(s, "—") for s in seeds]
            lines.append(f"| {d['scenario']} | {d['controller']} | " + " | ".join(cells) + " |")
        if len(differ) > MAX_SEED_ROWS:
            lines.append(f"\n({len(differ) - MAX_SEED_ROWS} more in benchmark.json)")
    ctrls = {r["controller"] for r in records}
    if "ttc" in ctrls and len(ctrls) > 1:
        lines += [
            "",
            "## Against the staged TTC AEB, on the threat runs both avoid",
            "",
            "| controller | runs both avoid | peak decel (vs ttc) m/s² | peak jerk (vs ttc) m/s³ "
            "| brake onset minus oracle's, s (median; negative = earlier) |",
            "|---|---|---|---|---|",
        ]
        for p in paired_against(records):
            lines.append(
                f"| {p['controller']} | {p['both_avoid']} | {_f(p['peak_decel_mps2'])} "
                f"({_f(p['reference_peak_decel_mps2'])}) | {_f(p['peak_jerk_mps3'], '{:.1f}')} "
                f"({_f(p['reference_peak_jerk_mps3'], '{:.1f}')}) "
                f"| {_f(p['onset_minus_oracle_s'])} |"
            )
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- plots


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> None:
    """PNG at ``path``, atomically; the figure is closed."""
    try:
        atomic_write_with(path, lambda f: fig.savefig(f, format="png", dpi=120))
    finally:
        _plt().close(fig)


def plot_outcome_grid(records: Sequence[Mapping[str, Any]], path: Path) -> None:
    """Speed x scenario variant per controller, Euro NCAP-style colours (worst seed)."""
    plt = _plt()
    threat = [r for r in records if r["threat_expected"]]
    ctrls = list(dict.fromkeys(r["controller"] for r in threat))
    variants = list(dict.fromkeys(r["variant"] for r in threat))
    speeds = sorted({r["ego_speed_kph"] for r in threat})
    if not ctrls:
        return
    cell: dict[tuple[str, str, float], list[Mapping[str, Any]]] = {}
    for r in threat:
        cell.setdefault((r["controller"], r["variant"], r["ego_speed_kph"]), []).append(r)
    width = max(4.0, 0.42 * len(speeds) + 2.5)
    height = max(2.5, 0.32 * len(variants) + 1.2)
    ncols = min(2, len(ctrls))
    nrows = math.ceil(len(ctrls) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(width * ncols, height * nrows), squeeze=False)
    for ax in axes.ravel()[len(ctrls) :]:
        ax.set_visible(False)
    for ax, c in zip(axes.ravel(), ctrls, strict=False):
        for i, v in enumerate(variants):
            for j, s in enumerate(speeds):
                rs = cell.get((c, v, s))
                if not rs:
                    continue
                worst = min(rs, key=lambda r: r["grid_points"])
                ax.add_patch(
                    plt.Rectangle((j, i), 1, 1, color=GRID_COLOURS[worst["grid_points"]], ec="w")
                )
                if worst["collided"]:
                    ax.text(
                        j + 0.5,
                        i + 0.5,
                        f"{worst['impact_speed_kph']:.0f}",
                        ha="center",
                        va="center",
                        fontsize=6,
                    )
        ax.set_xlim(0, len(speeds))
        ax.set_ylim(len(variants), 0)
        ax.set_xticks(
            np.arange(len(speeds)) + 0.5, [f"{s:g}" for s in speeds], fontsize=7, rotation=90
        )
        ax.set_yticks(np.arange(len(variants)) + 0.5, variants, fontsize=7)
        ax.set_xlabel("ego speed, km/h")
        ax.set_title(c)
    handles = [
        plt.Rectangle((0, 0), 1, 1, color=GRID_COLOURS[p]) for p in (1.0, 0.75, 0.5, 0.25, 0.0)
    ]
    labels = ["avoided", "impact < 10 %", "< 30 %", "< 60 %", ">= 60 % of test speed"]
    fig.legend(handles, labels, loc="lower center", ncol=5, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    _save(fig, path)


def plot_time_series(
    traces: Mapping[str, Mapping[str, list[float]]], scenario: str, path: Path
) -> None:
    """Gap, ego speed and deceleration against time, one line per controller."""
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for c, tr in traces.items():
        t = np.asarray(tr["time_s"])
        gap = np.asarray(tr["gap_m"], dtype=float)
        axes[0].plot(t, np.where(np.isfinite(gap), gap, np.nan), label=c)
        axes[1].plot(t, np.asarray(tr["ego_speed_mps"]) * 3.6, label=c)
        axes[2].plot(t, tr["decel_mps2"], label=c)
    axes[0].set_ylabel("gap, m")
    axes[0].axhline(0.0, color="k", lw=0.5)
    axes[1].set_ylabel("ego speed, km/h")
    axes[2].set_ylabel("deceleration, m/s²")
    axes[2].set_xlabel("time, s")
    axes[0].set_title(scenario)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    _save(fig, path)


_BAR_METRICS = (
    ("composite", "composite score", 1.0, "0-100"),
    ("collision_rate", "collision rate", 100.0, "%"),
    ("false_activation_rate", "false-activation rate", 100.0, "%"),
    ("nuisance_rate", "nuisance-braking rate", 100.0, "%"),
    ("median_onset_vs_oracle_s", "brake onset minus oracle's (median)", 1.0, "s"),
    ("mean_peak_decel_mps2", "peak deceleration (mean)", 1.0, "m/s²"),
)


def plot_metric_bars(records: Sequence[Mapping[str, Any]], path: Path) -> None:
    """One panel per metric, one bar per controller (over the whole run)."""
    plt = _plt()
    rows = summarize(records)
    suites = {r["suite"] for r in rows}
    overall = [r for r in rows if r["suite"] == ("all" if "all" in suites else r["suite"])]
    fig, axes = plt.subplots(2, 3, figsize=(11, 6))
    names = [r["controller"] for r in overall]
    for ax, (key, title, scale, unit) in zip(axes.ravel(), _BAR_METRICS, strict=True):
        values = [0.0 if r[key] is None else r[key] * scale for r in overall]
        ax.bar(names, values, color=[f"C{i}" for i in range(len(names))])
        for i, r in enumerate(overall):
            if r[key] is None:  # nothing to average (no collision, no benign run...)
                ax.text(i, 0.0, "n/a", ha="center", va="bottom", fontsize=7)
        ax.set_title(title, fontsize=9)
        ax.set_ylabel(unit)
        ax.tick_params(axis="x", labelsize=7, rotation=20)
    fig.tight_layout()
    _save(fig, path)


def write_outputs(
    records: Sequence[Mapping[str, Any]],
    traces: Mapping[str, Mapping[str, list[float]]],
    out_dir: Path,
    meta: Mapping[str, Any],
) -> dict[str, Path]:
    """The three plots, then benchmark.md, then benchmark.json; returns their paths.

    Each file is replaced atomically (``train.atomic_io``), and benchmark.json
    is written last: a run killed while plotting leaves the previous JSON (and
    table) in place, never a new JSON beside old plots; once benchmark.json is
    new, everything beside it is.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ValueError(f"write_outputs.out_dir {str(out_dir)!r} is not a directory")
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {
        "json": out_dir / "benchmark.json",
        "md": out_dir / "benchmark.md",
        "grid": out_dir / "outcome_grid.png",
        "series": out_dir / "time_series.png",
        "bars": out_dir / "metrics.png",
    }
    text = json.dumps(list(records), indent=1, allow_nan=False) + "\n"  # fails before any write
    plot_outcome_grid(records, paths["grid"])
    if traces:
        plot_time_series(traces, str(meta.get("showcase", "")), paths["series"])
    plot_metric_bars(records, paths["bars"])
    atomic_write_text(paths["md"], markdown_table(records, meta))
    atomic_write_text(paths["json"], text)
    return paths


def load_records(path: str | Path) -> list[dict[str, Any]]:
    """Records back from a benchmark.json."""
    return json.loads(Path(path).read_text())
