"""Study settings refuse bad sizes; runs are keyed by everything that shapes them, not paths."""

from __future__ import annotations

import dataclasses

import pytest

from analysis.plan import demos_needed, plan_runs
from analysis.settings import (
    ArmSpec,
    DataSpec,
    compare_settings,
    noise_settings,
    parse_sizes,
    sizes_settings,
)
from analysis.stats import rollouts_for_gap
from pvp.errors import ConfigError
from pvp.policy.config import DEFAULT_HEAD, preset


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("0,abc", "comma-separated positive integers"),
        ("8,-16", "positive integers"),
        ("0", "positive integers"),
        ("8,16,8", "lists 8 twice"),
        ("", "comma-separated"),
    ],
)
def test_bad_sizes_are_refused_with_the_fix(text, message):
    with pytest.raises(ConfigError, match=message):
        parse_sizes(text)


def test_sizes_parse_in_the_given_order():
    assert parse_sizes("8, 16,32") == (8, 16, 32)


def _plan(settings, starts="starts", tag="a"):
    """The study's runs, with files named by label and a made-up digest per file and size."""
    files = {d.label: f"data/{d.label}.hdf5" for d in settings.datasets}
    return plan_runs(
        settings, starts, files, lambda spec: f"{tag}-{spec.data[0].path}-{spec.demos}"
    )


def test_compare_plans_one_run_per_source_size_and_seed_with_the_presets_settings():
    settings = compare_settings(sizes=(2, 4), seeds=2, rollouts=1, preset="ci")
    runs = _plan(settings)
    assert [(r.arm, r.demos, r.seed) for r in runs] == [
        (arm, n, s) for arm in ("pvp", "kinesthetic") for n in (2, 4) for s in (0, 1)
    ]
    chosen = preset("ci", DEFAULT_HEAD)
    for run in runs:
        assert run.network == chosen.network
        assert run.train == dataclasses.replace(chosen.train, seed=run.seed)
    assert len({r.key for r in runs}) == len(runs)
    assert demos_needed(settings) == 4 + chosen.train.val_demos


def test_a_runs_key_follows_its_data_and_starts_and_nothing_else():
    settings = compare_settings(sizes=(2,), seeds=1, rollouts=1, preset="ci")
    base = _plan(settings)
    again = _plan(settings)
    assert [r.key for r in base] == [r.key for r in again]
    other_data = _plan(settings, tag="b")
    other_starts = _plan(settings, "other")
    for a, b, c in zip(base, other_data, other_starts, strict=True):
        assert len({a.key, b.key, c.key}) == 3
    # Adding sizes to the sweep leaves the runs already there unchanged.
    wider = compare_settings(sizes=(2, 8), seeds=1, rollouts=1, preset="ci")
    keys = {r.key for r in _plan(wider)}
    assert {r.key for r in base} <= keys


def test_noise_study_has_both_heads_on_both_datasets():
    settings = noise_settings(demos=16, seeds=3, rollouts=20, preset="ci")
    arms = {(a.head, settings.dataset(a.dataset).noise) for a in settings.arms}
    assert arms == {("gaussian", False), ("gaussian", True), ("gmm", False), ("gmm", True)}
    assert settings.sizes == (16,)
    runs = _plan(settings, "s")
    assert {r.network.modes for r in runs} == {1, 5}


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"seeds": 0}, "--seeds"),
        ({"rollouts": -1}, "--rollouts"),
        ({"horizon": 0}, "--horizon"),
        ({"head": "mlp"}, "--policy"),
        ({"preset": "huge"}, "--preset"),
    ],
)
def test_bad_study_settings_name_the_option(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        compare_settings(**kwargs)


def test_a_sizes_study_trains_one_head_on_the_given_file():
    s = sizes_settings("data/demos.hdf5", "pvp", "dishrack", False, (2, 4), 1, 3, head="gaussian")
    assert s.study == "sizes" and s.sizes == (2, 4)
    assert s.datasets == (DataSpec("demos", "pvp", False, "data/demos.hdf5"),)
    assert s.arms == (ArmSpec("demos", "demos", "gaussian"),)


def test_the_real_presets_roll_out_enough_for_the_power_statement_and_ci_stays_small():
    for name in ("cpu", "paper"):
        settings = compare_settings(preset=name)
        assert settings.rollouts >= 50 and settings.seeds == 3
        # 150 rollouts per cell: more than a 20-point gap around 50 % needs at 80 % power.
        assert settings.rollouts * settings.seeds >= rollouts_for_gap(0.5)
    ci = compare_settings(preset="ci")
    assert (ci.sizes, ci.seeds, ci.rollouts) == ((2, 4), 2, 2)


def test_chunk_overrides_the_presets_chunk_and_changes_every_runs_key():
    own = compare_settings(preset="ci")
    chunked = dataclasses.replace(own, chunk=6)
    runs = _plan(chunked)
    assert {r.network.chunk for r in runs} == {6}
    assert preset("ci").network.chunk != 6
    base_keys = {r.key for r in _plan(own)}
    assert base_keys.isdisjoint(r.key for r in runs)
    with pytest.raises(ConfigError, match="--chunk"):
        dataclasses.replace(own, chunk=65)


def test_the_studys_component_rule_reaches_every_run_and_its_key():
    own = compare_settings(preset="ci")
    assert {r.chunking.component for r in _plan(own)} == {"drawn"}
    mean = dataclasses.replace(own, component="mean")
    runs = _plan(mean)
    assert {r.chunking.component for r in runs} == {"mean"}
    assert {r.key for r in _plan(own)}.isdisjoint(r.key for r in runs)
    with pytest.raises(ConfigError, match="drawn"):
        dataclasses.replace(own, component="sometimes")


def test_quick_trains_the_cpu_policy_on_fewer_runs_than_the_cpu_sweep():
    assert preset("quick", "gmm") == dataclasses.replace(preset("cpu", "gmm"), name="quick")
    quick, cpu = compare_settings(preset="quick"), compare_settings(preset="cpu")
    assert len(quick.sizes) * quick.seeds < len(cpu.sizes) * cpu.seeds
    assert max(quick.sizes) == max(cpu.sizes) and quick.rollouts == cpu.rollouts


def test_sizes_out_of_order_are_refused_with_the_sorted_list():
    with pytest.raises(ConfigError, match="give --sizes 2,4"):
        parse_sizes("4,2")
    with pytest.raises(ConfigError, match="small to large"):
        compare_settings(sizes=(16, 8), preset="ci")


def test_a_runs_key_holds_no_path_and_its_spec_carries_the_planned_digest():
    settings = compare_settings(sizes=(2, 4), seeds=2, rollouts=1, preset="ci")
    asked = []

    def digest(spec):
        asked.append((spec.data[0].path, spec.demos))
        return f"digest-{spec.demos}"

    here = plan_runs(settings, "starts", {"pvp": "a/p.hdf5", "kinesthetic": "a/k.hdf5"}, digest)
    moved = plan_runs(settings, "starts", {"pvp": "b/p.hdf5", "kinesthetic": "b/k.hdf5"}, digest)
    assert [r.key for r in here] == [r.key for r in moved]
    # Asked once per dataset and size, whatever the number of seeds.
    assert len(asked) == 8 and len(set(asked[:4])) == 4
    for run in here:
        assert run.spec.demos_sha256 == f"digest-{run.demos}"
        assert run.spec.data[0].path == f"a/{run.dataset[0]}.hdf5"
        assert run.to_json()["spec"] == run.spec.to_json(paths=False)


def test_a_study_resolves_its_preset_once_per_head(monkeypatch):
    import analysis.settings as module

    calls = []
    real = module.preset
    monkeypatch.setattr(module, "preset", lambda *a: calls.append(a) or real(*a))
    settings = noise_settings(demos=4, seeds=2, rollouts=1, preset="ci")
    _plan(settings)
    demos_needed(settings)
    assert settings.training == real("ci").train
    assert sorted(calls) == [("ci", "gaussian"), ("ci", "gmm")]
