"""Closed-loop robustness: each controller's outcome against radar fault severity.

The benchmark grid (``train.benchmark.run_benchmark``) over a fixed subset of
threat runs (Euro NCAP CCRs at 30-80 km/h with 100 % and -50 % overlap, CCRm,
FMVSS 127 stopped leads) and false-activation scenes (parked cars, an adjacent
stopped car, roadside posts, cars abreast, FMVSS 127's drive between parked
cars), once per fault condition of three ladders (``radar.FAULT_PRESETS``):

- dropouts: none, 10 %, 30 %, 50 % of cycles lost;
- blockage: 0, 6, 12, 20 dB two-way;
- interference: none, one interferer at 30 m, one at 10 m, three; with the
  radar's default mitigation (``interference_mitigation="interpolate"``: the
  bursts cancelled, searched for again in the residual, and the gaps filled
  with the strong echoes' tones plus AR interpolation), with zeroing (the conditions
  named ``...+zero``) and without mitigation (``...+off``).

Reported per controller and condition: collision rate over threat runs and
false-activation rate over the no-threat scenes, each with its Wilson
interval, and the knee of each ladder (the first severity with a collision or
a false activation). Writes ``robustness.png`` and ``robustness.md``.
"""

from __future__ import annotations

from pathlib import Path

from train.scoring import wilson_interval

OUT_DIR = Path("bench_out")
CONTROLLERS = ("stopping_distance", "ttc", "learned", "oracle")
THREATS = (
    "CCRs_30kph_100pct", "CCRs_50kph_100pct", "CCRs_50kph_-50pct", "CCRs_70kph_100pct",
    "CCRs_80kph_100pct", "CCRs_80kph_-50pct", "FMVSS127_stopped_40kph",
    "FMVSS127_stopped_60kph", "FMVSS127_stopped_80kph",
)
BENIGN = (
    "FA_parked_cars_60kph", "FA_adjacent_stopped_60kph", "FA_roadside_posts_80kph",
    "FA_abreast_60kph", "FMVSS127_pass_between_80kph",
)
QUICK_THREATS = ("CCRs_50kph_100pct", "CCRs_80kph_100pct", "FMVSS127_stopped_60kph")
QUICK_BENIGN = ("FA_parked_cars_60kph", "FMVSS127_pass_between_80kph")
LADDERS: dict[str, tuple[tuple[str, float], ...]] = {
    "dropout probability": (("none", 0.0), ("dropout10", 0.1), ("dropout30", 0.3),
                            ("dropout50", 0.5)),
    "blockage dB": (("none", 0.0), ("blockage6", 6.0), ("blockage12", 12.0),
                    ("blockage20", 20.0)),
    "interference": (("none", 0.0), ("interferer1", 1.0), ("interferer1_near", 2.0),
                     ("interferer3", 3.0)),
    "interference, zeroed": (("none+zero", 0.0), ("interferer1+zero", 1.0),
                             ("interferer1_near+zero", 2.0), ("interferer3+zero", 3.0)),
    "interference, unmitigated": (("none+off", 0.0), ("interferer1+off", 1.0),
                                  ("interferer1_near+off", 2.0), ("interferer3+off", 3.0)),
}
#: The radar setting of the conditions named "...+<suffix>".
MITIGATIONS = {"zero": {"interference_mitigation": "zero"},
               "off": {"interference_mitigation": "off"}}


def _rates(records: list[dict], controller: str, condition: str) -> dict:
    rs = [r for r in records if r["controller"] == controller and r["faults"] == condition]
    threat = [r for r in rs if r["threat_expected"]]
    benign = [r for r in rs if not r["threat_expected"]]
    hits = sum(bool(r["collided"]) for r in threat)
    fas = sum(bool(r["false_activation"]) for r in benign)
    return {
        "collisions": hits, "threat_runs": len(threat),
        "collision_rate": hits / len(threat) if threat else None,
        "collision_ci": wilson_interval(hits, len(threat)) if threat else None,
        "false_activations": fas, "benign_runs": len(benign),
        "false_activation_rate": fas / len(benign) if benign else None,
        "false_activation_ci": wilson_interval(fas, len(benign)) if benign else None,
    }


def _knee(table: dict, controller: str, ladder: str) -> str:
    for name, level in LADDERS[ladder]:
        row = table[(controller, name)]
        if row["collisions"] or row["false_activations"]:
            return f"{level:g} ({row['collisions']} coll., {row['false_activations']} FA)"
    return "none (all pass)"


def _plot(table: dict, controllers: tuple[str, ...], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from train.atomic_io import atomic_write_with

    fig, axes = plt.subplots(2, len(LADDERS), figsize=(5 * len(LADDERS), 6.5),
                             constrained_layout=True, sharey="row")
    for j, (ladder, steps) in enumerate(LADDERS.items()):
        x = [level for _, level in steps]
        for c in controllers:
            rows = [table[(c, name)] for name, _ in steps]
            axes[0, j].plot(x, [r["collision_rate"] for r in rows], "o-", label=c)
            axes[1, j].plot(x, [r["false_activation_rate"] for r in rows], "o-", label=c)
        axes[0, j].set_title(ladder)
        axes[1, j].set_xlabel(ladder)
        for a in axes[:, j]:
            a.set_ylim(-0.03, 1.03)
    axes[0, 0].set_ylabel("collision rate (threat runs)")
    axes[1, 0].set_ylabel("false-activation rate")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("Closed-loop outcome against radar fault severity")
    atomic_write_with(path, lambda f: fig.savefig(f, format="png", dpi=110))
    plt.close(fig)


def run(quick: bool = False, out_dir: Path = OUT_DIR, n_workers: int | None = None) -> dict:
    from train.atomic_io import atomic_write_text
    from train.benchmark import run_benchmark

    scenarios = list(QUICK_THREATS + QUICK_BENIGN) if quick else list(THREATS + BENIGN)
    conditions = list(dict.fromkeys(name for steps in LADDERS.values() for name, _ in steps))
    plain = [c for c in conditions if "+" not in c]
    records = run_benchmark(scenarios, list(CONTROLLERS), seeds=1, n_workers=n_workers,
                            faults=",".join(plain))
    for suffix, overrides in MITIGATIONS.items():
        other = run_benchmark(scenarios, list(CONTROLLERS), seeds=1, n_workers=n_workers,
                              faults=",".join(c.removesuffix("+" + suffix) for c in conditions
                                              if c.endswith("+" + suffix)),
                              radar_overrides=overrides)
        for r in other:
            r["faults"] += "+" + suffix
        records += other
    table = {(c, name): _rates(records, c, name) for c in CONTROLLERS for name in conditions}
    n_threat = sum(s in THREATS for s in scenarios)
    lines = ["# Robustness against radar faults", "",
             f"{len(scenarios)} scenarios ({n_threat} threat runs), 1 seed, FMCW-DBF radar.", "",
             "| condition | " + " | ".join(CONTROLLERS) + " |",
             "|---|" + "---|" * len(CONTROLLERS)]
    for name in conditions:
        cells = []
        for c in CONTROLLERS:
            r = table[(c, name)]
            cells.append(f"{r['collisions']}/{r['threat_runs']} coll., "
                         f"{r['false_activations']}/{r['benign_runs']} FA")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += ["", "Knee (first severity with a collision or a false activation):", "",
              "| ladder | " + " | ".join(CONTROLLERS) + " |",
              "|---|" + "---|" * len(CONTROLLERS)]
    knees = {ladder: {c: _knee(table, c, ladder) for c in CONTROLLERS} for ladder in LADDERS}
    for ladder in LADDERS:
        lines.append(f"| {ladder} | " + " | ".join(knees[ladder][c] for c in CONTROLLERS) + " |")
    text = "\n".join(lines) + "\n"
    print(text)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    _plot(table, CONTROLLERS, out_dir / "robustness.png")
    atomic_write_text(out_dir / "robustness.md", text)
    return {"table": {f"{c}|{n}": v for (c, n), v in table.items()}, "knees": knees}


if __name__ == "__main__":
    run()
