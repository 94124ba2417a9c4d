"""What a controller that is never told the road can avoid: the DAgger teacher as a bound.

``ComfortTeacher`` (``train.distill``) reads the truth but decides *when* to brake
as a road-blind controller must: on a dry-road twin of the ego braking at
``onset_fraction`` of the nominal limit (optionally on the limit the car's own
braking has shown, ``controller.capability.BrakeResponseEstimate``, fed with the
observed deceleration and its own commands, never the friction). Once engaged it
brakes on the real road, so it is the best a student imitating it could do: a
run it hits, no student of that teacher avoids. Running it as a benchmark
controller on the snowy runs and on their dry twins prices each onset rule in
the benchmark's own terms: avoidable collisions on snow against nuisance braking
and onset on dry roads.

Variants (``TEACHER_VARIANTS``):

- ``onset0.5``: the shipped student's teacher (half the dry-road limit);
- ``onset0.3``: an onset at 0.3 of the dry-road limit, what snow (mu 0.3) gives;
- ``staged``: a partial first stage (``probe_fraction`` 0.35 of the nominal limit,
  from the cycle stopping the closing would need 0.2 of it) whose measured
  deceleration shows the road once the stage saturates the tyres (mu < 0.35),
  then the 0.5 onset judged on that measured limit;
- ``visible0.3``: the 0.5 onset, and an onset at 0.3 judged against the objects in the
  path now at their current speed (``ComfortTeacher.early_onset_fraction``: what the
  radar shows, without a braking lead's scripted future).

``python -m train.teacher_bound --out DIR [--variants ...] [--seeds N]`` runs them on
the default suite's snowy runs (mu 0.3) and their dry twins with the oracle and
writes ``DIR/teacher_bound.json`` (per-run records) and prints a table. Ground
truth reaches the teacher, as it reaches the oracle: a reference, never a
deployable controller.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from controller.base import Controller, register_controller
from controller.capability import BrakeResponseEstimate
from env.observation import EGO_DECEL, EGO_SPEED
from env.vehicle import VehicleCapability
from radar.validation import require_choice
from train.distill import ComfortTeacher

#: name -> ComfortTeacher keyword arguments (module docstring); "estimate" feeds it the
#: car's own estimate of the road.
TEACHER_VARIANTS: dict[str, dict[str, Any]] = {
    "onset0.5": {"onset_fraction": 0.5},
    "onset0.3": {"onset_fraction": 0.3},
    "staged": {"onset_fraction": 0.5, "probe_fraction": 0.35, "probe_onset_fraction": 0.2,
               "estimate": True},
    "visible0.3": {"onset_fraction": 0.5, "early_onset_fraction": 0.3},
}
#: The registry name the variants run under in the benchmark (this process only).
CONTROLLER_NAME = "comfort_teacher"


class TeacherController(Controller):
    """``ComfortTeacher`` behind the benchmark's controller interface (reads the truth)."""

    name = CONTROLLER_NAME
    deployable = False
    reads_ground_truth = True

    def __init__(self, variant: str = "onset0.5",
                 capability: VehicleCapability | None = None) -> None:
        super().__init__(capability)
        self.variant = require_choice("TeacherController", "variant", variant,
                                      tuple(TEACHER_VARIANTS))
        kwargs = dict(TEACHER_VARIANTS[variant])
        self.uses_estimate = bool(kwargs.pop("estimate", False))
        self.teacher = ComfortTeacher(**kwargs)
        self.estimate: BrakeResponseEstimate | None = None

    def reset(self, capability: VehicleCapability | None = None) -> None:
        super().reset(capability)
        self.teacher.reset()
        self.estimate = (BrakeResponseEstimate(self.capability)
                         if self.uses_estimate else None)

    def act(self, obs: np.ndarray) -> np.ndarray:
        raise RuntimeError("TeacherController reads the truth: call act_with_truth")

    def act_with_truth(self, obs: np.ndarray, truth: Any) -> np.ndarray:
        """The teacher's action; the estimate sees the observed deceleration and speed and
        the teacher's own command, as a student's would."""
        o = np.asarray(obs).reshape(-1)
        if self.estimate is not None:
            self.estimate.observe(float(o[EGO_DECEL]), float(o[EGO_SPEED]))
        action = self.teacher.act_with_truth(truth, self.estimate)
        if self.estimate is not None:
            self.estimate.commanded(float(action[0]))
        return np.asarray(action, np.float32).reshape(1)


def register() -> None:
    """Make ``comfort_teacher`` a benchmark controller in this process."""
    register_controller(CONTROLLER_NAME, lambda **kw: TeacherController(**kw))


def snow_and_dry_twins() -> list[Any]:
    """The default suite's snowy scenarios (mu 0.3) and the dry scenario each varies."""
    from env import scenarios as sc

    parts = sc.suite_parts("default")
    by_name = {s.name: s for _, s in parts}
    snow = [s for _, s in parts if s.mu == 0.3]
    dry = []
    for s in snow:
        twin = by_name.get(s.name.replace("_mu=0.3", ""))
        if twin is not None and twin.mu == 1.0:
            dry.append(twin)
    return snow + dry


def run(variants: Sequence[str], scenarios: Sequence[Any], seeds: int = 1,
        n_workers: int = 1) -> list[dict[str, Any]]:
    """Per-run records of every variant and the oracle on ``scenarios`` (in this process:
    the teacher is registered here only)."""
    from train.benchmark import run_benchmark

    register()
    for v in variants:
        require_choice("teacher_bound", "variant", v, tuple(TEACHER_VARIANTS))
    records: list[dict[str, Any]] = []
    oracle = run_benchmark(list(scenarios), ["oracle"], seeds=seeds, n_workers=n_workers,
                           progress=False)
    for v in variants:
        runs = run_benchmark(list(scenarios), [(CONTROLLER_NAME, {"variant": v})],
                             seeds=seeds, n_workers=1, progress=False)
        for r in runs:
            if r["controller"] == CONTROLLER_NAME:
                r["controller"] = v
                records.append(r)
    from train.scoring import compare_with_oracle

    oracle = [r for r in oracle if r["controller"] == "oracle"]
    return [r for r in compare_with_oracle(records + oracle) if r["controller"] != "oracle"]


def summary(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per variant and road (snow / dry): avoidable collisions, nuisance braking, the
    median onset against the oracle's."""
    rows = []
    for v in dict.fromkeys(r["controller"] for r in records):
        for road, mu in (("snow", 0.3), ("dry", 1.0)):
            rs = [r for r in records if r["controller"] == v and r["mu"] == mu
                  and r["threat_expected"] and not r.get("unavoidable")]
            onset = [r["onset_vs_oracle_s"] for r in rs if r.get("onset_vs_oracle_s") is not None]
            rows.append({
                "variant": v, "road": road, "runs": len(rs),
                "collisions": sum(bool(r["collided"]) for r in rs),
                "nuisance": sum(bool(r.get("nuisance_braking")) for r in rs),
                "median_onset_vs_oracle_s": float(np.median(onset)) if onset else None,
                "mean_speed_loss_kph": float(np.mean([r.get("speed_loss_kph") or 0.0
                                                      for r in rs])) if rs else None,
            })
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m train.teacher_bound",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="directory for teacher_bound.json")
    parser.add_argument("--variants", default=",".join(TEACHER_VARIANTS))
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--workers", type=int, default=1, help="for the oracle's runs")
    args = parser.parse_args(argv)
    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    records = run(variants, snow_and_dry_twins(), args.seeds, args.workers)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = summary(records)
    (out / "teacher_bound.json").write_text(json.dumps({"summary": rows, "records": records},
                                                       indent=1, default=float))
    print("| variant | road | avoidable runs | collisions | nuisance | onset vs oracle s "
          "| speed loss km/h |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        onset = r["median_onset_vs_oracle_s"]
        loss = r["mean_speed_loss_kph"]
        print(f"| {r['variant']} | {r['road']} | {r['runs']} | {r['collisions']} | "
              f"{r['nuisance']} | {'—' if onset is None else f'{onset:.2f}'} | "
              f"{'—' if loss is None else f'{loss:.1f}'} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
