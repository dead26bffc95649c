"""The procedural families: each yields watertight parts in the cube; held-out families leave training."""
from __future__ import annotations

import json

import pytest
from conftest import run_module

from render.meshes import normalise
from render.shapes import CLASSIC, FAMILIES, FAMILY_SETS, WIDER, make_part


def test_at_least_twenty_families_and_the_classic_set_is_the_default():
    assert len(FAMILIES) >= 20 and len(FAMILY_SETS["all"]) == len(CLASSIC) + len(WIDER)
    assert FAMILY_SETS["classic"] == tuple(f.__name__ for f in CLASSIC)
    assert make_part(7)[1] == make_part(7, families=FAMILY_SETS["classic"])[1]


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_each_family_yields_watertight_parts_in_the_cube(family):
    volumes = set()
    for seed in range(5):
        mesh, name = make_part(seed * 7919 + 13, family)
        assert name == family
        solid = normalise(mesh, family)
        assert solid.is_watertight and solid.is_winding_consistent and solid.volume > 0, (family, seed)
        assert (abs(solid.bounds) <= 0.4 + 1e-9).all(), (family, seed, solid.bounds)
        volumes.add(round(float(solid.volume), 6))
    assert len(volumes) > 1, f"{family}: the parameters do not vary"


def test_holdout_families_go_to_their_own_split(tmp_path):
    out = tmp_path / "d"
    held = "hex_nut,revolved_knob"   # (2 of the 6 parts drawn)
    r = run_module("render.build_abc", "--out", str(out), "--objects", "6", "--views", "2", "--resolution", "16",
                   "--spp", "1", "--families", "all", "--holdout-families", held)
    assert r.returncode == 0, r.stderr[-2000:]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["config"]["holdout_families"] == sorted(held.split(","))
    for entry in manifest["objects"].values():
        assert (entry["split"] == "holdout") == (entry["family"] in held.split(",")), entry
    assert 0 < manifest["counts"]["holdout"] == sum(e["split"] == "holdout" for e in manifest["objects"].values()) < 6


@pytest.mark.parametrize("args, needle", [
    (["--families", "no_such_family"], "unknown family no_such_family"),
    (["--families", "hex_nut,flange", "--holdout-families", "deep_cup"], "not among --families"),
    (["--families", "hex_nut", "--holdout-families", "hex_nut"], "holds out every family"),
])
def test_bad_family_flags(tmp_path, args, needle):
    r = run_module("render.build_abc", "--out", str(tmp_path / "d"), *args)
    assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert not (tmp_path / "d").exists()
