"""``ablate corrections`` for real at the ``ci`` scale: collect, train the base policy,
correct its rollouts, train on demos plus corrections and on more demos, evaluate, report.

The report's corrections table and paired row are checked against the correction file and
the per-rollout records; a rerun reuses every run and correction and writes the same
results.json.
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import pytest

from analysis.results import read_results
from analysis.settings import BASE_ARM, CORRECTED_ARM
from analysis.stats import paired
from pvp.dataset import open_dataset
from pvp.policy.checkpoint import read_meta
from tests.analysis.test_pipeline import _table
from workbench.cli import main

pytestmark = pytest.mark.slow

ARGV = ["ablate", "corrections", "--preset", "ci", "--demos", "2", "--corrections", "2"]


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("corrections") / "study"
    argv = [*ARGV, "--seeds", "1", "--rollouts", "2", "--seed", "3", "--workers", "1"]
    assert main([*argv, "--out", str(out)]) == 0
    return out


def _results(out: Path) -> dict:
    return json.loads((out / "results.json").read_text())


def test_each_seed_trains_at_n_and_n_plus_k_and_on_n_plus_its_corrections(study):
    results = _results(study)
    runs = results["runs"]
    assert [(r["config"]["arm"], r["config"]["demos"]) for r in runs] == [
        (BASE_ARM, 2),
        (BASE_ARM, 4),
        (CORRECTED_ARM, 4),
    ]
    (made,) = results["corrections"]
    base, _, corrected = runs
    assert made["base"] == base["key"]
    reader = open_dataset(study / "data" / made["file"])
    meta = reader.meta
    assert (meta.source, meta.teacher, reader.num_episodes) == ("correction", "simulated", 2)
    # Corrected on the correction branch of the study's seed, by the base run's policy.
    assert (meta.config["starts"], meta.seed) == ("correction", 3)
    folder = next((study / "runs").glob("pvp-n2-s0-*"))
    assert meta.config["policy"]["weights_sha256"] == read_meta(folder / "policy").weights_sha256
    attrs = [reader.episode(i).attrs for i in reader.indices]
    assert [(r["takeover_step"], r["trigger"], r["placed"]) for r in made["rollouts"]] == [
        (int(a["takeover_step"]), str(a["trigger"]), bool(a["placed"])) for a in attrs
    ]
    usable = sum(bool(a["placed"]) and int(a["takeover_step"]) >= 0 for a in attrs)
    assert made["usable"] == usable
    parts = corrected["config"]["spec"]["data"]
    assert [p["demos"] for p in parts] == [2] + ([usable] if usable else [])
    assert corrected["config"]["spec"]["segment"] == "expert"


def test_the_report_tells_the_takeovers_and_pairs_corrections_with_more_demos(study):
    results = _results(study)
    report = (study / "report.md").read_text()
    (made,) = results["corrections"]
    taken = [r for r in made["rollouts"] if r["takeover_step"] >= 0]
    (row,) = _table(report, "seed", "taken over")
    assert row[:2] == ["0", f"{len(taken)}/2"]
    rules = Counter(r["trigger"] for r in taken)
    assert row[4] == ("; ".join(f"{k} {n}" for k, n in rules.items()) or "none")
    where = [f"{r['trigger']} at step {r['takeover_step']}" for r in taken]
    assert row[5] == (", ".join(where) or "none")
    (pair,) = _table(report, "demos", "A", "B")
    expected = paired(read_results(study).runs, CORRECTED_ARM, BASE_ARM, 4)
    assert pair[:4] == ["4", CORRECTED_ARM, BASE_ARM, str(expected.pairs)]
    assert expected.pairs == 2  # the same two starts, one training seed
    assert pair[4:8] == [
        str(expected.both),
        str(expected.a_only),
        str(expected.b_only),
        str(expected.neither),
    ]
    assert (study / "corrections.png").read_bytes()[:4] == b"\x89PNG"


def test_a_rerun_reuses_every_run_and_correction(study):
    before = (study / "results.json").read_bytes()
    (made,) = _results(study)["corrections"]
    episodes = open_dataset(study / "data" / made["file"]).num_episodes
    argv = [*ARGV, "--seeds", "1", "--rollouts", "2", "--seed", "3", "--workers", "1"]
    assert main([*argv, "--out", str(study)]) == 0
    timing = json.loads((study / "timing.json").read_text())
    assert timing["cached_runs"] == timing["runs"] == 3
    assert open_dataset(study / "data" / made["file"]).num_episodes == episodes
    assert (study / "results.json").read_bytes() == before
