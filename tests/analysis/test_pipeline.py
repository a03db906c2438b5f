"""The whole comparison for real at the ``ci`` scale: collect, teach, train, evaluate, report.

The report's numbers (intervals and paired tests included) are recomputed here, independently,
from the per-rollout records and demo lengths in results.json; a rerun reuses every run and
writes the same results.json; a sweep on a local Ray instance writes the same results.json as
the process pool.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import binomtest

from analysis.report import report_markdown
from analysis.results import load_results, results_bytes
from analysis.sweep import study_charts
from analysis.timing import load_timing
from pvp.dataset import open_dataset
from pvp.evaluation.starts import load_starts
from pvp.outcomes import FailureMode
from workbench.cli import main

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def ci_report(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("compare") / "report"
    assert main(["compare", "--preset", "ci", "--workers", "2", "--out", str(out)]) == 0
    return out


def _results(out: Path) -> dict:
    return json.loads((out / "results.json").read_text())


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def _table(markdown: str, *header: str) -> list[list[str]]:
    """The body rows of the one table whose header starts with ``header``."""
    found, lines = [], markdown.splitlines()
    for i, line in enumerate(lines[:-1]):
        is_header = line.startswith("| ") and lines[i + 1].startswith("|---")
        if is_header and tuple(_cells(line)[: len(header)]) == header:
            rows = []
            for body in lines[i + 2 :]:
                if not body.startswith("| "):
                    break
                rows.append(_cells(body))
            found.append(rows)
    assert len(found) == 1, f"{len(found)} tables start with {header}"
    return found[0]


def _arm_rollouts(results: dict, arm: str) -> list[dict]:
    return [r for run in results["runs"] if run["config"]["arm"] == arm for r in run["rollouts"]]


def test_the_pipeline_collected_both_sources_and_wrote_every_output(ci_report):
    results = _results(ci_report)
    names = {"results.json", "report.md", "success_vs_size.png", "lengths.png", "timing.json"}
    assert names <= {p.name for p in ci_report.iterdir()}
    for chart in ("success_vs_size.png", "lengths.png"):
        assert (ci_report / chart).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    pvp, kin = results["datasets"]
    assert (pvp["source"], pvp["noise_augmented"], pvp["teacher"]) == ("pvp", True, "none")
    assert (kin["source"], kin["teacher"]) == ("kinesthetic", "simulated")
    sizes, seeds = results["settings"]["sizes"], results["settings"]["seeds"]
    assert len(results["runs"]) == 2 * len(sizes) * seeds
    for d in (pvp, kin):
        reader = open_dataset(ci_report / d["file"])
        assert d["lengths"] == [reader.lengths[i] for i in reader.placed_indices()[: max(sizes)]]
    starts = load_starts(ci_report / "starts.npz")
    assert results["starts"]["objects"] == [s.object_name for s in starts]
    for run in results["runs"]:
        n = run["config"]["demos"]
        assert run["train_demos"] == list(range(n))  # nested subsets: the first N placed demos
        assert len(run["rollouts"]) == results["settings"]["rollouts"]
        assert [r["index"] for r in run["rollouts"]] == list(range(len(run["rollouts"])))
        # paired: every policy faced the same starts
        assert [r["seed"] for r in run["rollouts"]] == [
            r["seed"] for r in results["runs"][0]["rollouts"]
        ]


def test_every_number_in_the_report_comes_from_the_records(ci_report):
    results = _results(ci_report)
    report = (ci_report / "report.md").read_text()
    datasets = {d["label"]: d for d in results["datasets"]}
    for row in _table(report, "dataset"):
        d = datasets[row[0]]
        lengths = np.asarray(d["lengths"], float)
        assert row[1:5] == [
            d["source"],
            d["teacher"],
            "yes" if d["noise_augmented"] else "no",
            d["file"],
        ]
        assert row[5:] == [
            str(len(lengths)),
            f"{lengths.mean():.2f}",
            f"{lengths.std():.2f}",
            str(d["interventions"]),
        ]
    checked = 0
    for row in _table(report, "policy", "demos"):
        runs = [
            r
            for r in results["runs"]
            if r["config"]["arm"] == row[0] and r["config"]["demos"] == int(row[1])
        ]
        rates = [np.mean([x["success"] for x in r["rollouts"]]) for r in runs]
        every = [x for r in runs for x in r["rollouts"]]
        wins = sum(x["success"] for x in every)
        own = sum(x["success"] and x["own_target"] for x in every)
        wilson = binomtest(wins, len(every)).proportion_ci(method="wilson")
        assert row[2:] == [
            f"{100 * np.mean(rates):.2f}",
            f"{100 * np.std(rates):.2f}",
            f"{wins}/{len(every)}",
            f"{own}/{len(every)}",
            f"{100 * wins / len(every):.2f}",
            f"{100 * wilson.low:.1f} to {100 * wilson.high:.1f}",
        ]
        checked += 1
    assert checked == len({(r["config"]["arm"], r["config"]["demos"]) for r in results["runs"]})
    for row in _table(report, "policy", "successful rollouts"):
        steps = np.asarray([x["steps"] for x in _arm_rollouts(results, row[0]) if x["success"]])
        mean, std = (steps.mean(), steps.std()) if steps.size else (0.0, 0.0)
        assert row[1:] == [str(steps.size), f"{mean:.2f}", f"{std:.2f}"]
    for row in _table(report, "policy", "rollouts", "successes"):
        rollouts = _arm_rollouts(results, row[0])
        counts = [sum(x["failure"] == m for x in rollouts) for m in FailureMode]
        wins = sum(x["success"] for x in rollouts)
        assert row[1:] == [str(len(rollouts)), str(wins), *map(str, counts)]
        assert wins + sum(counts) == len(rollouts)
    found = re.search(r"all sizes and seeds: (.*)\. Mean demo length \(steps\): (.*)\.", report)
    for part in found.group(1).split("; "):
        arm, score = part.rsplit(" ", 1)
        rollouts = _arm_rollouts(results, arm)
        assert score == f"{sum(x['success'] for x in rollouts)}/{len(rollouts)}"
    for part in found.group(2).split("; "):
        label, mean = part.rsplit(" ", 1)
        assert mean == f"{np.mean(datasets[label]['lengths']):.2f}"
    timing = json.loads((ci_report / "timing.json").read_text())
    assert f"Wall time {timing['seconds']['total']:.0f} s" in report
    s, run = results["settings"], results["runs"][0]["config"]
    steps, chunk = run["spec"]["train"]["steps"], run["spec"]["network"]["chunk"]
    assert (
        f"preset {s['preset']}, {steps} training steps, chunks of {chunk} actions executed by "
        f"temporal ensembling; training seeds 0-{s['seeds'] - 1}; "
        f"{s['rollouts']} rollouts per policy" in report
    )
    assert f"horizon {s['horizon']} steps; data and starts seed {s['seed']}." in report
    st = results["starts"]
    pairs = list(zip(st["objects"], st["homes"], strict=True))
    homes = ", ".join(f"{o} from {h} {pairs.count((o, h))}" for o, h in dict.fromkeys(pairs))
    assert f"{st['count']} starts (seed {st['seed']}): {homes}." in report
    _check_paired_and_per_object(results, report)


def _check_paired_and_per_object(results: dict, report: str) -> None:
    """The paired table's counts and McNemar p, and the successes per object, from the
    records."""
    rows = _table(report, "demos", "A", "B")
    assert len(rows) == len(results["settings"]["sizes"])
    for row in rows:
        outcome = {
            (r["config"]["arm"], r["config"]["seed"], x["index"]): x["success"]
            for r in results["runs"]
            if r["config"]["demos"] == int(row[0])
            for x in r["rollouts"]
        }
        keys = [(s, i) for a, s, i in outcome if a == row[1]]
        pairs = [(outcome[(row[1], *k)], outcome[(row[2], *k)]) for k in keys]
        counts = [pairs.count((x, y)) for x, y in ((1, 1), (1, 0), (0, 1), (0, 0))]
        assert row[3:8] == [str(len(pairs)), *map(str, counts)]
        assert row[8] == f"{100 * (counts[1] - counts[2]) / len(pairs):.1f}"
        discordant = counts[1] + counts[2]
        p = binomtest(counts[1], discordant).pvalue if discordant else 1.0
        assert row[10] == f"{p:.3g}"
        assert f"- {row[0]} demos, {row[1]} against {row[2]}: " in report
    objects = list(dict.fromkeys(results["starts"]["objects"]))
    for row in _table(report, "policy", *objects):
        rollouts = _arm_rollouts(results, row[0])
        assert row[1:] == [
            f"{sum(x['success'] for x in rollouts if x['object_name'] == o)}/"
            f"{sum(x['object_name'] == o for x in rollouts)}"
            for o in objects
        ]


def test_the_results_read_back_write_the_same_file_report_and_charts(ci_report):
    results = load_results(ci_report / "results.json")
    assert results_bytes(results) == (ci_report / "results.json").read_bytes()
    timing = load_timing(ci_report / "timing.json")
    assert report_markdown(results, timing) == (ci_report / "report.md").read_text()
    for name, chart in study_charts(results).items():
        assert chart == (ci_report / name).read_bytes(), name


def test_a_rerun_reuses_every_run_and_writes_the_same_results(ci_report):
    before = (ci_report / "results.json").read_bytes()
    assert main(["compare", "--preset", "ci", "--workers", "2", "--out", str(ci_report)]) == 0
    timing = json.loads((ci_report / "timing.json").read_text())
    assert timing["cached_runs"] == timing["runs"] > 0
    assert (ci_report / "results.json").read_bytes() == before


def _tiny(ci_report: Path, out: Path, *executor: str) -> dict:
    data = ci_report / "data"
    argv = ["compare", "--preset", "ci", "--sizes", "2", "--seeds", "1", "--rollouts", "1"]
    argv += ["--pvp", str(data / "pvp.hdf5"), "--kinesthetic", str(data / "kinesthetic.hdf5")]
    assert main([*argv, *executor, "--out", str(out)]) == 0
    return _results(out)


def test_more_seeds_in_the_same_folder_reuse_the_runs_both_studies_share(ci_report, tmp_path):
    out = tmp_path / "grown"
    first = _tiny(ci_report, out)
    grown = _tiny(ci_report, out, "--seeds", "2")
    timing = load_timing(out / "timing.json")
    assert (timing.runs, timing.cached_runs) == (4, 2)
    assert grown["settings"]["seeds"] == 2
    seed_0 = [run for run in grown["runs"] if run["config"]["seed"] == 0]
    assert seed_0 == first["runs"]


def test_ray_and_the_pool_write_the_same_results_as_the_sweeps_own_runs(ci_report, tmp_path):
    pytest.importorskip("ray")
    pool = _tiny(ci_report, tmp_path / "pool", "--workers", "1")
    on_ray = _tiny(ci_report, tmp_path / "ray", "--workers", "2", "--ray")
    assert (tmp_path / "pool" / "results.json").read_bytes() == (
        tmp_path / "ray" / "results.json"
    ).read_bytes()
    assert on_ray == pool
    # A run does not depend on the other runs of its sweep: the same policy trained in the
    # larger sweep learned the same losses and, on the start both lists share, did the same.
    full = _results(ci_report)
    for run in pool["runs"]:
        twin = next(
            r
            for r in full["runs"]
            if (r["config"]["arm"], r["config"]["demos"], r["config"]["seed"])
            == (run["config"]["arm"], 2, 0)
        )
        assert run["train_loss"] == twin["train_loss"] and run["val_loss"] == twin["val_loss"]
        assert run["rollouts"][0] == twin["rollouts"][0]


def test_noise_ablation_reports_table_one_from_its_records(ci_report, tmp_path):
    out = tmp_path / "noise"
    (out / "data").mkdir(parents=True)
    # The noise-augmented PvP data of the comparison (same seed) is extended, not collected anew.
    shutil.copy(ci_report / "data" / "pvp.hdf5", out / "data" / "pvp-noise.hdf5")
    argv = ["ablate", "noise", "--preset", "ci", "--demos", "2", "--seeds", "1"]
    assert main([*argv, "--rollouts", "1", "--out", str(out)]) == 0
    results = _results(out)
    plain, noisy = results["datasets"]
    assert (plain["noise_augmented"], noisy["noise_augmented"]) == (False, True)
    assert {r["config"]["spec"]["network"]["modes"] for r in results["runs"]} == {1, 5}
    rows = _table((out / "report.md").read_text(), "action representation")
    assert len(rows) == 4
    for row, run in zip(rows, results["runs"], strict=True):
        head = run["config"]["spec"]["network"]["head"]
        assert row[0] == ("Deterministic (Gaussian)" if head == "gaussian" else "Mixture")
        dataset = next(d for d in results["datasets"] if d["label"] == run["config"]["dataset"])
        assert row[1] == ("yes" if dataset["noise_augmented"] else "no")
        wins = sum(x["success"] for x in run["rollouts"])
        assert row[2] == f"{100 * wins / len(run['rollouts']):.2f} (0.00)"
        assert row[3] == f"{wins}/{len(run['rollouts'])}"
        wilson = binomtest(wins, len(run["rollouts"])).proportion_ci(method="wilson")
        assert row[4] == f"{100 * wilson.low:.1f} to {100 * wilson.high:.1f}"
    paired = _table((out / "report.md").read_text(), "demos", "A", "B")
    assert [row[1:3] for row in paired] == [
        ["gaussian noise", "gaussian plain"],
        ["gmm noise", "gmm plain"],
    ]
    assert (out / "noise.png").read_bytes()[:4] == b"\x89PNG"
