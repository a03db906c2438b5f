"""report.md of a study, written from results.json's records and nothing else.

Every number in a table is computed here from the per-rollout records and the demo lengths
that results.json holds (:class:`analysis.results.StudyResults`, through
:mod:`analysis.stats`); the wall-time line comes from timing.json.
"""

from __future__ import annotations

import math
from collections import Counter
from typing import TYPE_CHECKING

from pvp.outcomes import FailureMode
from pvp.words import counted

from . import stats
from .teacher import TEACHER_START

if TYPE_CHECKING:
    from .results import StartsRecord, StudyResults
    from .settings import StudySettings
    from .timing import StudyTiming

START_PROCEDURE = (
    "PvP's demos and every evaluation start begin the same way: the grasp planner picks the "
    "object up from its place in the scene (compliant closing, tactile regrasps) and the arm "
    "carries it to one fixed clearance pose above the scene plus N(0, 2.5 cm) per axis; "
    f"{TEACHER_START}. The sources differ only in how the placing motion from there was made; "
    "evaluation draws its starts on random streams that no collection uses, and takes the "
    "plates in turn (start i the (i mod n)-th), as the round-robin collection schedule does."
)

METHODS = (
    "Intervals are 95 %. A cell's interval is Wilson's score interval of its success rate over "
    "all its rollouts, every seed pooled. Two arms are compared at each size on the same "
    "starts: the rollout of seed s's policy from start i of one arm is paired with that of "
    "seed s's policy from start i of the other, and the pairs of every seed are pooled. The "
    "p-value is the exact McNemar test (a two-sided binomial test of the discordant pairs); "
    "the difference's interval is Newcombe's square-and-add interval for paired rates (his "
    "method 10). The rollouts per cell that would detect a 20-point gap with 80 % power at "
    "alpha 0.05 come from the two-proportion normal approximation around the pair's pooled "
    "success rate; it takes the arms as independent, so it is the conservative figure for a "
    "paired design whose arms succeed on the same starts more often than by chance."
)
GAP_POINTS = 20  # the gap the power statement sizes the study for


def _pct(x: float) -> str:
    return f"{100 * x:.2f}"


def _span(interval: stats.Interval) -> str:
    """An interval in percent (points, for a difference), one decimal."""
    return f"{100 * interval.low:.1f} to {100 * interval.high:.1f}"


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(row) + " |" for row in rows]


def _settings_lines(results: StudyResults) -> list[str]:
    s = results.settings
    run = results.runs[0].config if results.runs else None
    steps = f", {run.steps} training steps" if run else ""
    if run and run.chunk > 1:
        execution = "temporal ensembling" if run.chunking == "ensemble" else "a receding horizon"
        steps += f", chunks of {run.chunk} actions executed by {execution}"
    heads = sorted({a.head for a in s.arms})
    return [
        f"Task {s.task}; {', '.join(heads)} policies, preset {s.preset}{steps}; "
        f"training seeds 0-{s.seeds - 1}; {s.rollouts} rollouts per policy, every "
        f"policy on the same starts; low-noise mode '{s.mode}'; horizon {s.horizon} "
        f"steps; data and starts seed {s.seed}.",
    ]


def _data_section(results: StudyResults) -> list[str]:
    rows = []
    for d in results.datasets:
        length = stats.spread(d.lengths)
        rows.append(
            [
                d.label,
                d.source,
                d.teacher,
                "yes" if d.noise_augmented else "no",
                d.file,
                str(length.count),
                f"{length.mean:.2f}",
                f"{length.std:.2f}",
                str(d.interventions),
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
    st = results.starts
    return [
        "## Data",
        "",
        *_table(header, rows),
        "",
        "Lengths are those of the demos the largest policies trained on (the first placed "
        "demos of each file); interventions are failed, discarded attempts while collecting "
        "(the simulated teacher's failed placements, PvP's misplaced objects).",
        "",
        f"Starts: {START_PROCEDURE} {st.count} starts (seed {st.seed}): {start_counts(st)}.",
    ]


def start_counts(starts: StartsRecord) -> str:
    """Starts per object and the place it was picked up from, in the order they first come:
    ``"green_plate from slot_0 13, blue_plate from slot_3 13"``."""
    pairs = zip(starts.objects, starts.homes, strict=True)
    return ", ".join(f"{o} from {h} {n}" for (o, h), n in Counter(pairs).items())


def _success_section(results: StudyResults) -> list[str]:
    rows = [
        [
            c.arm,
            str(c.demos),
            _pct(c.mean),
            _pct(c.std),
            f"{c.successes}/{c.rollouts}",
            f"{c.own_target}/{c.rollouts}",
            _pct(c.rate),
            _span(c.interval),
        ]
        for c in stats.cells(results.runs)
    ]
    header = [
        "policy",
        "demos",
        "success mean (%)",
        "success std (%)",
        "total successes",
        "back in own slot",
        "success over all rollouts (%)",
        "Wilson 95 % interval (%)",
    ]
    return [
        "## Success rate",
        "",
        "Success: the object rests in a free valid slot after the policy's own release. Mean and "
        "standard deviation (population) over the seeds' policies; totals, the rate over all "
        "their rollouts and its Wilson 95 % interval.",
        "",
        *_table(header, rows),
    ]


def _object_section(results: StudyResults) -> list[str]:
    arms = [a.label for a in results.settings.arms]
    objects = list(dict.fromkeys(results.starts.objects))
    rows = []
    for arm in arms:
        tallies = stats.object_tallies(stats.arm_rollouts(results.runs, arm))
        cells = [tallies.get(o, stats.Tally(0, 0)) for o in objects]
        rows.append([arm, *(f"{t.successes}/{t.rollouts}" for t in cells)])
    return [
        "## Successes per object",
        "",
        "Every rollout of every size and seed, by the object its start held:",
        "",
        *_table(["policy", *objects], rows),
    ]


def _rollout_section(results: StudyResults) -> list[str]:
    arms = [a.label for a in results.settings.arms]
    length_rows, failure_rows = [], []
    for arm in arms:
        rollouts = stats.arm_rollouts(results.runs, arm)
        steps = stats.success_steps(rollouts)
        length_rows.append([arm, str(steps.count), f"{steps.mean:.2f}", f"{steps.std:.2f}"])
        counts = stats.failure_counts(rollouts)
        successes = sum(r.success for r in rollouts)
        failure_rows.append(
            [arm, str(len(rollouts)), str(successes), *(str(counts[m]) for m in FailureMode)]
        )
    return [
        "## Rollouts",
        "",
        *_table(["policy", "successful rollouts", "steps mean", "steps std"], length_rows),
        "",
        "Failure modes over every rollout of every size and seed:",
        "",
        *_table(["policy", "rollouts", "successes", *FailureMode], failure_rows),
    ]


def comparisons(results: StudyResults) -> list[tuple[str, str]]:
    """The pairs of arms a study compares at each size, (A, B) with differences A minus B:
    PvP against kinesthetic (``compare``), with against without noise for each head
    (``noise``), the corrected arm against the PvP arm (``corrections``, at N + k); none for
    one arm (``sizes``)."""
    arms = results.settings.arms
    if results.study == "compare":
        return [(arms[0].label, arms[1].label)]
    if results.study == "corrections":
        return [(arms[1].label, arms[0].label)]
    if results.study != "noise":
        return []
    noisy = {d.label: d.noise_augmented for d in results.datasets}
    out = []
    for head in dict.fromkeys(a.head for a in arms):
        mine = [a for a in arms if a.head == head]
        with_noise = [a.label for a in mine if noisy[a.dataset]]
        without = [a.label for a in mine if not noisy[a.dataset]]
        out += list(zip(with_noise, without, strict=False))
    return out


def paired_comparisons(results: StudyResults) -> list[stats.Paired]:
    """Every comparison of :func:`comparisons` at every size that has pairs, by size."""
    runs = results.runs
    found = (
        stats.paired(runs, a, b, size)
        for size in results.settings.sizes
        for a, b in comparisons(results)
    )
    return [p for p in found if p is not None]


def verdict(p: stats.Paired, seeds: int, alpha: float = 0.05) -> str:
    """One sentence on one size's paired comparison: who is ahead, by how much, how sure; or,
    when the test does not separate the arms at ``alpha``, what the study would need to
    detect a 20-point gap, or, when it has that already, the smallest gap it would detect."""
    where = f"{p.demos} demos, {p.arm_a} against {p.arm_b}"
    if p.p_value < alpha:
        ahead, behind = (p.arm_a, p.arm_b) if p.difference > 0 else (p.arm_b, p.arm_a)
        sign = 1 if p.difference > 0 else -1
        low, high = sorted((sign * p.interval.low, sign * p.interval.high))
        return (
            f"{where}: {ahead} ahead of {behind} by {100 * abs(p.difference):.1f} points "
            f"(95 % interval {100 * low:.1f} to {100 * high:.1f}, McNemar p = {p.p_value:.3g})."
        )
    if p.needed <= p.pairs:  # the study is large enough for a 20-point gap: say what it sees
        return (
            f"{where}: not separated (difference {100 * p.difference:.1f} points, 95 % "
            f"interval {_span(p.interval)}, McNemar p = {p.p_value:.3g}); its {p.pairs} "
            f"rollouts per cell would detect a gap of {100 * p.detectable:.0f} points with 80 % "
            "power."
        )
    per_policy = math.ceil(p.needed / seeds)
    return (
        f"{where}: not separated at this scale (difference {100 * p.difference:.1f} points, "
        f"95 % interval {_span(p.interval)}, McNemar p = {p.p_value:.3g}); about {p.needed} "
        f"rollouts per cell ({per_policy} per policy over {seeds} seeds) would detect a "
        f"{GAP_POINTS}-point gap with 80 % power."
    )


def _paired_section(results: StudyResults) -> list[str]:
    rows = [
        [
            str(p.demos),
            p.arm_a,
            p.arm_b,
            str(p.pairs),
            str(p.both),
            str(p.a_only),
            str(p.b_only),
            str(p.neither),
            f"{100 * p.difference:.1f}",
            _span(p.interval),
            f"{p.p_value:.3g}",
            str(p.needed),
        ]
        for p in paired_comparisons(results)
    ]
    header = [
        "demos",
        "A",
        "B",
        "pairs",
        "both placed",
        "A only",
        "B only",
        "neither",
        "difference A - B (points)",
        "95 % interval (points)",
        "McNemar p",
        f"rollouts per cell for a {GAP_POINTS}-point gap",
    ]
    return ["## Paired comparison", "", METHODS, "", *_table(header, rows)]


def _findings(results: StudyResults) -> list[str]:
    parts = []
    for arm in [a.label for a in results.settings.arms]:
        rollouts = stats.arm_rollouts(results.runs, arm)
        placed = sum(r.success for r in rollouts)
        parts.append(f"{arm} {placed}/{len(rollouts)}")
    lengths = [f"{d.label} {stats.spread(d.lengths).mean:.2f}" for d in results.datasets]
    seeds = results.settings.seeds
    verdicts = [f"- {verdict(p, seeds)}" for p in paired_comparisons(results)]
    return [
        "## What it found",
        "",
        *verdicts,
        *([""] if verdicts else []),
        f"Successful rollouts over all sizes and seeds: {'; '.join(parts)}. Mean demo length "
        f"(steps): {'; '.join(lengths)}.",
    ]


def _wall_time(timing: StudyTiming) -> list[str]:
    s = timing.seconds
    return [
        f"Wall time {s.total:.0f} s on {timing.executor} "
        f"({counted(timing.workers, 'worker')}): "
        f"collection {s.collection:.0f} s, starts {s.starts:.0f} s, runs "
        f"{s.runs:.0f} s; worker time in training {s.training:.0f} s and evaluation "
        f"{s.evaluation:.0f} s; {timing.cached_runs} of {timing.runs} runs reused "
        "from an earlier invocation.",
    ]


TITLES = {
    "compare": "PvP against kinesthetic teaching: success by dataset size",
    "noise": "Noise augmentation ablation (the paper's Table I)",
    "sizes": "One dataset: success by dataset size",
    "corrections": "Corrections against more demos at the same total",
}


def _corrections_section(results: StudyResults) -> list[str]:
    """How often each base policy needed a takeover, by which rule and at which step."""
    s = results.settings
    small, large = s.sizes
    k = s.corrections
    rows = []
    for made in results.corrections:
        rollouts = made.rollouts
        taken = [r for r in rollouts if r.takeover_step >= 0]
        alone = [r for r in rollouts if r.takeover_step < 0]
        rules = Counter(r.trigger for r in taken)
        where = ", ".join(f"{r.trigger} at step {r.takeover_step}" for r in taken)
        rows.append(
            [
                str(made.seed),
                f"{len(taken)}/{len(rollouts)}",
                f"{sum(r.placed for r in taken)}/{len(taken)}",
                f"{sum(r.placed for r in alone)}/{len(alone)}",
                "; ".join(f"{rule} {n}" for rule, n in rules.items()) or "none",
                where or "none",
                str(made.usable),
                made.file,
            ]
        )
    header = [
        "seed",
        "taken over",
        "placed by the corrector",
        "placed by the policy alone",
        "rules",
        "where",
        "episodes trained on",
        "file",
    ]
    return [
        "## Corrections",
        "",
        f"Each seed's {small}-demo PvP policy ran {k} rollouts from the seed tree's correction "
        "starts (none of them an evaluation start) under the simulated corrector, which takes "
        "over when a rule a person watching would also follow fires (teleop.correction."
        f"TakeoverRules). The {s.arms[1].label} policy of the seed "
        f"trains on the {small} demos plus that file's placed episodes ({_segment_words(s)}) "
        f"and is set against the {large}-demo PvP policy of the same seed: {k} correction "
        f"rollouts against {k} more demos.",
        "",
        *_table(header, rows),
    ]


def _segment_words(settings: StudySettings) -> str:
    if settings.segment == "expert":
        return "the corrector's steps of the rollouts it took over"
    return "every step, the policy's own part too, of every placed rollout"


def _noise_table(results: StudyResults) -> list[str]:
    arms = {a.label: a for a in results.settings.arms}
    datasets = {d.label: d for d in results.datasets}
    rows = []
    for c in stats.cells(results.runs):
        arm = arms[c.arm]
        representation = "Deterministic (Gaussian)" if arm.head == "gaussian" else "Mixture"
        noisy = datasets[arm.dataset].noise_augmented
        rows.append(
            [
                representation,
                "yes" if noisy else "no",
                f"{_pct(c.mean)} ({_pct(c.std)})",
                f"{c.successes}/{c.rollouts}",
                _span(c.interval),
            ]
        )
    header = [
        "action representation",
        "trained with noise-augmented data",
        "success mean (std) (%)",
        "total successes",
        "Wilson 95 % interval (%)",
    ]
    return ["## Table I", "", *_table(header, rows)]


def report_markdown(results: StudyResults, timing: StudyTiming) -> str:
    """The report of a study."""
    study = results.study
    lines = [f"# {TITLES[study]}", "", *_settings_lines(results), ""]
    if study == "noise":
        lines += [*_noise_table(results), ""]
    lines += [*_data_section(results), "", *_success_section(results), ""]
    if study == "corrections":
        lines += [*_corrections_section(results), ""]
    if comparisons(results):
        lines += [*_paired_section(results), ""]
    lines += [*_object_section(results), "", *_rollout_section(results), ""]
    lines += [*_findings(results), ""]
    lines += ["## Wall time", "", *_wall_time(timing), ""]
    return "\n".join(lines)
