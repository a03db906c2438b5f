"""The corrections study's settings and runs: sizes N and N + k, the corrected arm's data and
keys, and the other studies' settings left as they were."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from analysis.corrections import CorrectedRollout, CorrectionFile, correct_jobs, corrected_run
from analysis.plan import plan_runs
from analysis.settings import (
    BASE_ARM,
    CORRECTED_ARM,
    compare_settings,
    corrections_settings,
    noise_settings,
)
from analysis.sweep import study_units
from pvp.errors import ConfigError


def _digest(spec) -> str:
    return "-".join(f"{p.path}:{p.demos}" for p in spec.data) + f"-{spec.segment}"


def _bases(settings, out: Path):
    pvp_only = dataclasses.replace(settings, arms=settings.arms[:1])
    runs = plan_runs(pvp_only, "starts", {"pvp": str(out / "data/pvp.hdf5")}, _digest)
    return [dataclasses.replace(r, folder=str(out / "runs" / r.name)) for r in runs]


def _made(usable: int, seed: int = 0) -> CorrectionFile:
    rollouts = (CorrectedRollout(0, "green_plate", 35, "release out of place", True),)
    return CorrectionFile(seed, "key", "corrections.hdf5", rollouts, usable)


def test_the_study_sets_n_plus_corrections_against_n_plus_k_demos():
    settings = corrections_settings(demos=32, corrections=16, seeds=3, preset="ci")
    assert settings.sizes == (32, 48)
    assert [a.label for a in settings.arms] == [BASE_ARM, CORRECTED_ARM]
    assert (settings.corrections, settings.segment) == (16, "expert")
    # Base runs at N and N + k, the corrected runs, and a correction run per seed.
    assert study_units(settings) == 3 * 4
    assert study_units(noise_settings(demos=4, seeds=2, preset="ci")) == 4 * 2


def test_other_studies_store_their_settings_as_before():
    # A folder made before the corrections study existed must still match its settings.
    for settings in (compare_settings(preset="ci"), noise_settings(preset="ci")):
        assert {"corrections", "segment"}.isdisjoint(settings.to_json())
    stored = corrections_settings(preset="ci", segment="all").to_json()
    assert (stored["corrections"], stored["segment"]) == (16, "all")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"corrections": 0}, "--corrections"),
        ({"demos": 0}, "--demos"),
        ({"segment": "policy"}, "--segment"),
    ],
)
def test_bad_corrections_settings_name_the_option(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        corrections_settings(preset="ci", **kwargs)


def test_the_corrected_run_trains_on_the_base_demos_plus_the_usable_corrections(tmp_path):
    settings = corrections_settings(demos=4, corrections=2, seeds=2, preset="ci")
    bases = _bases(settings, tmp_path)
    assert [(b.arm, b.demos, b.seed) for b in bases] == [
        (BASE_ARM, n, s) for n in (4, 6) for s in (0, 1)
    ]
    base, more = bases[0], bases[2]  # seed 0 at N, and at N + k
    path = tmp_path / "data/corrections.hdf5"
    run = corrected_run(base, _made(3), path, 6, "expert", _digest)
    assert [(p.path, p.demos) for p in run.spec.data] == [
        (base.spec.data[0].path, 4),
        (str(path), 3),
    ]
    assert (run.arm, run.demos, run.seed, run.spec.segment) == (CORRECTED_ARM, 6, 0, "expert")
    assert run.spec.demos_sha256 == _digest(run.spec)
    assert run.spec.train == base.spec.train and run.network == base.network
    # In the N + k cell, paired with the N + k PvP run, and a run of its own.
    assert run.demos == more.demos and run.key not in (base.key, more.key)
    assert Path(run.folder) == tmp_path / "runs" / run.name
    other = corrected_run(base, _made(3), path, 6, "all", _digest)
    fewer = corrected_run(base, _made(2), path, 6, "expert", _digest)
    assert len({run.key, other.key, fewer.key}) == 3


def test_without_usable_corrections_the_corrected_run_trains_on_the_base_demos(tmp_path):
    settings = corrections_settings(demos=4, corrections=2, seeds=1, preset="ci")
    base = _bases(settings, tmp_path)[0]
    run = corrected_run(base, _made(0), tmp_path / "c.hdf5", 6, "expert", _digest)
    assert run.spec.data == base.spec.data
    assert run.key != base.key  # still the corrected arm's own run, in the N + k cell


def test_each_base_policy_is_corrected_into_its_own_file_on_the_studys_correction_seed(tmp_path):
    settings = corrections_settings(demos=4, corrections=2, seeds=2, preset="ci", seed=11)
    bases = [b for b in _bases(settings, tmp_path) if b.demos == 4]
    jobs = correct_jobs(bases, tmp_path, settings)
    assert [(j.rollouts, j.seed, j.segment) for j in jobs] == [(2, 11, "expert")] * 2
    assert len({j.path for j in jobs}) == 2
    for job, base in zip(jobs, bases, strict=True):
        assert Path(job.path).parent == tmp_path / "data"
        assert Path(base.folder).name in job.path
