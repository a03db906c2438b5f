"""A demo's attributes are one typed record: the writer stores it, the reader returns it, and
an older file's missing or unknown attributes read with defaults or as extras."""

from __future__ import annotations

import pickle
from pathlib import Path

import h5py
import pytest

from pvp.dataset import DatasetWriter, EpisodeAttrs, EpisodeData, open_dataset
from pvp.errors import DatasetError
from tests.test_dataset import episode, episode_arrays, make_meta

PVP_DEMO = {
    "object": "red_plate",
    "num_candidates": 12,
    "slot": "slot_3",
    "placed": True,
    "placed_target": "slot_3",
    "placed_x": 0.25,
    "retrieval_seconds": 1,  # a whole number of seconds is still a duration
}


def test_named_attributes_are_typed_fields_and_others_are_kept_as_extras():
    attrs = EpisodeAttrs.of({**PVP_DEMO, "lighting": "dim"})
    assert (attrs.object, attrs.num_candidates, attrs.placed) == ("red_plate", 12, True)
    assert attrs.plate is None and attrs.takeover_step is None  # not this demo's attributes
    assert dict(attrs.extra) == {"lighting": "dim"}
    assert attrs == {**PVP_DEMO, "lighting": "dim"} and "plate" not in attrs
    with pytest.raises(KeyError):
        attrs["plate"]


def test_the_attributes_keep_the_order_given_which_is_the_order_hdf5_stores():
    given = {"slot": "slot_1", "teach_rate_hz": 5.0, "custom": 2, "plate": "blue_plate"}
    attrs = EpisodeAttrs.of(given)
    assert list(attrs) == list(given) and attrs.order == tuple(given)
    replaced = attrs.replaced({"plate": "red_plate", "seed": 4})
    assert list(replaced) == [*given, "seed"] and replaced.plate == "red_plate"
    assert list(EpisodeAttrs(slot="slot_1", object="cup")) == ["object", "slot"]  # fields' order
    back = pickle.loads(pickle.dumps(replaced))
    assert back == replaced and back.order == replaced.order


@pytest.mark.parametrize(
    ("given", "message"),
    [
        ({"placed": 1}, "'placed' must be bool, got int 1"),
        ({"cycle": 2.5}, "'cycle' must be int, got float 2.5"),
        ({"regrasps": True}, "'regrasps' must be int, got bool True"),
        ({"slot": 3}, "'slot' must be str, got int 3"),
        ({"lighting": [1]}, "'lighting' must be int, float, str or bool, got list"),
        ({"complete": True}, "name 'complete' is invalid"),
    ],
)
def test_a_value_a_name_cannot_hold_is_refused_in_one_line(given, message):
    with pytest.raises(DatasetError, match=message) as info:
        EpisodeAttrs.of(given)
    assert "\n" not in str(info.value)


def test_the_writer_stores_the_record_and_the_reader_returns_it(tmp_path: Path):
    path = tmp_path / "d.hdf5"
    with DatasetWriter(path, make_meta()) as w:
        w.add_episode(episode(0, attrs=PVP_DEMO), {"seed": 7, "placed": False})
    reader = open_dataset(path)
    back = reader.episode(0).attrs
    assert isinstance(back, EpisodeAttrs)
    assert back == {**PVP_DEMO, "seed": 7, "placed": False}
    assert back.placed is False and type(back.num_candidates) is int and back.seed == 7
    assert reader.objects == ("red_plate",) and reader.slots == ("slot_3",)
    assert reader.placed == (False,)  # the later value replaced the episode's own


def test_an_older_demo_without_the_newer_attributes_reads_with_defaults(tmp_path: Path):
    path = tmp_path / "old.hdf5"
    with DatasetWriter(path, make_meta()) as w:
        w.add_episode(episode(0, attrs={"plate": "green_plate", "placed_in": "slot_2"}))
        w.add_episode(episode(1))
    reader = open_dataset(path)
    first, second = (reader.episode(i).attrs for i in reader.indices)
    assert (first.object_name, first.was_placed, first.expert_from) == ("green_plate", True, 0)
    assert (second.object_name, second.was_placed, len(second)) == ("", False, 0)
    assert reader.takeover_steps == (0, 0) and reader.objects == ("green_plate", "")


def test_a_stored_attribute_of_the_wrong_kind_is_one_line_naming_the_demo(tmp_path: Path):
    path = tmp_path / "d.hdf5"
    with DatasetWriter(path, make_meta()) as w:
        w.add_episode(episode(0, attrs={"slot": "slot_1"}))
    with h5py.File(path, "a") as f:
        f["data/demo_0"].attrs["slot"] = 4  # another tool wrote a number there
        f["data/demo_0"].attrs["note"] = b"bytes"  # and a byte string, read as text
    with pytest.raises(DatasetError) as info:
        open_dataset(path)
    assert str(info.value) == f"{path}: demo_0 has episode attribute 'slot' must be str, got int 4"
    with h5py.File(path, "a") as f:
        f["data/demo_0"].attrs["slot"] = "slot_4"
    assert open_dataset(path).episode(0).attrs == {"slot": "slot_4", "note": "bytes"}


def test_an_episode_given_a_mapping_holds_the_record():
    data = EpisodeData(*episode_arrays(0), {"takeover_step": 3, "trigger": "no progress"})
    assert isinstance(data.attrs, EpisodeAttrs) and data.attrs.expert_from == 3
    assert pickle.loads(pickle.dumps(data)).attrs == data.attrs
