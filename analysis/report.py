"""report.md of a study, written from results.json's records and nothing else.

Every number in a table is computed here from the per-rollout records and the demo lengths
that results.json holds (:mod:`analysis.stats`); the wall-time line comes from timing.json.
"""

from __future__ import annotations

from typing import Any

from pvp.evaluation.rollout import FAILURES

from . import stats
from .teacher import TEACHER_START

START_PROCEDURE = (
    "PvP's demos and every evaluation start begin the same way: the grasp planner picks the "
    "object up from its place in the scene (compliant closing, tactile regrasps) and the arm "
    "carries it to one fixed clearance pose above the scene plus N(0, 2.5 cm) per axis; "
    f"{TEACHER_START}. The sources differ only in how the placing motion from there was made; "
    "evaluation draws its starts on random streams that no collection uses."
)


def _pct(x: float) -> str:
    return f"{100 * x:.2f}"


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(row) + " |" for row in rows]


def _settings_lines(results: dict[str, Any]) -> list[str]:
    s = results["settings"]
    run = results["runs"][0]["config"] if results["runs"] else None
    steps = f", {run['train']['steps']} training steps" if run else ""
    heads = sorted({a["head"] for a in s["arms"]})
    return [
        f"Task {s['task']}; {', '.join(heads)} policies, preset {s['preset']}{steps}; "
        f"training seeds 0-{s['seeds'] - 1}; {s['rollouts']} rollouts per policy, every "
        f"policy on the same starts; low-noise mode '{s['mode']}'; horizon {s['horizon']} "
        f"steps; data and starts seed {s['seed']}.",
    ]


def _data_section(results: dict[str, Any]) -> list[str]:
    rows = []
    for d in results["datasets"]:
        length = stats.spread(d["lengths"])
        rows.append(
            [
                d["label"],
                d["source"],
                d["teacher"],
                "yes" if d["noise_augmented"] else "no",
                d["file"],
                str(length.count),
                f"{length.mean:.2f}",
                f"{length.std:.2f}",
                str(d["interventions"]),
            ]
        )
    header = [
        "dataset",
        "source",
        "teacher",
        "noise-augmented",
        "file",
        "demos used",
        "length mean (steps)",
        "length std (steps)",
        "interventions",
    ]
    st = results["starts"]
    objects = ", ".join(f"{o} from {h}" for o, h in zip(st["objects"], st["homes"], strict=True))
    return [
        "## Data",
        "",
        *_table(header, rows),
        "",
        "Lengths are those of the demos the largest policies trained on (the first placed "
        "demos of each file); interventions are failed, discarded attempts while collecting "
        "(the simulated teacher's failed placements, PvP's misplaced objects).",
        "",
        f"Starts: {START_PROCEDURE} {st['count']} starts (seed {st['seed']}): {objects}.",
    ]


def _success_section(results: dict[str, Any]) -> list[str]:
    rows = [
        [
            c.arm,
            str(c.demos),
            _pct(c.mean),
            _pct(c.std),
            f"{c.successes}/{c.rollouts}",
            f"{c.own_target}/{c.rollouts}",
        ]
        for c in stats.cells(results["runs"])
    ]
    header = [
        "policy",
        "demos",
        "success mean (%)",
        "success std (%)",
        "total successes",
        "back in own slot",
    ]
    return [
        "## Success rate",
        "",
        "Success: the object rests in a free valid slot after the policy's own release. Mean and "
        "standard deviation (population) over the seeds' policies; totals over all their "
        "rollouts.",
        "",
        *_table(header, rows),
    ]


def _rollout_section(results: dict[str, Any]) -> list[str]:
    arms = [a["label"] for a in results["settings"]["arms"]]
    length_rows, failure_rows = [], []
    for arm in arms:
        rollouts = stats.arm_rollouts(results["runs"], arm)
        steps = stats.success_steps(rollouts)
        length_rows.append([arm, str(steps.count), f"{steps.mean:.2f}", f"{steps.std:.2f}"])
        counts = stats.failure_counts(rollouts)
        successes = sum(r["success"] for r in rollouts)
        failure_rows.append(
            [arm, str(len(rollouts)), str(successes), *(str(counts[m]) for m in FAILURES)]
        )
    return [
        "## Rollouts",
        "",
        *_table(["policy", "successful rollouts", "steps mean", "steps std"], length_rows),
        "",
        "Failure modes over every rollout of every size and seed:",
        "",
        *_table(["policy", "rollouts", "successes", *FAILURES], failure_rows),
    ]


def _findings(results: dict[str, Any]) -> list[str]:
    parts = []
    for arm in [a["label"] for a in results["settings"]["arms"]]:
        rollouts = stats.arm_rollouts(results["runs"], arm)
        placed = sum(r["success"] for r in rollouts)
        parts.append(f"{arm} {placed}/{len(rollouts)}")
    lengths = [f"{d['label']} {stats.spread(d['lengths']).mean:.2f}" for d in results["datasets"]]
    return [
        "## What it found",
        "",
        f"Successful rollouts over all sizes and seeds: {'; '.join(parts)}. Mean demo length "
        f"(steps): {'; '.join(lengths)}.",
    ]


def _wall_time(timing: dict[str, Any]) -> list[str]:
    s = timing["seconds"]
    return [
        f"Wall time {s['total']:.0f} s on {timing['executor']} ({timing['workers']} workers): "
        f"collection {s['collection']:.0f} s, starts {s['starts']:.0f} s, runs "
        f"{s['runs']:.0f} s; worker time in training {s['training']:.0f} s and evaluation "
        f"{s['evaluation']:.0f} s; {timing['cached_runs']} of {timing['runs']} runs reused "
        "from an earlier invocation.",
    ]


TITLES = {
    "compare": "PvP against kinesthetic teaching: success by dataset size",
    "noise": "Noise augmentation ablation (the paper's Table I)",
    "sizes": "One dataset: success by dataset size",
}


def _noise_table(results: dict[str, Any]) -> list[str]:
    arms = {a["label"]: a for a in results["settings"]["arms"]}
    datasets = {d["label"]: d for d in results["datasets"]}
    rows = []
    for c in stats.cells(results["runs"]):
        arm = arms[c.arm]
        representation = "Deterministic (Gaussian)" if arm["head"] == "gaussian" else "Mixture"
        noisy = datasets[arm["dataset"]]["noise_augmented"]
        rows.append(
            [
                representation,
                "yes" if noisy else "no",
                f"{_pct(c.mean)} ({_pct(c.std)})",
                f"{c.successes}/{c.rollouts}",
            ]
        )
    header = [
        "action representation",
        "trained with noise-augmented data",
        "success mean (std) (%)",
        "total successes",
    ]
    return ["## Table I", "", *_table(header, rows)]


def report_markdown(results: dict[str, Any], timing: dict[str, Any]) -> str:
    """The report of a study."""
    study = results["study"]
    lines = [f"# {TITLES[study]}", "", *_settings_lines(results), ""]
    if study == "noise":
        lines += [*_noise_table(results), ""]
    lines += [*_data_section(results), "", *_success_section(results), ""]
    lines += [*_rollout_section(results), "", *_findings(results), ""]
    lines += ["## Wall time", "", *_wall_time(timing), ""]
    return "\n".join(lines)
