"""nbv.policies.user: policies of one's own beside the built-in ones, and their one-line errors."""
import json

import numpy as np
import pytest
from conftest import ROOT, RUN, read_csv, run_module

OWN_POLICIES = """
import numpy as np
import torch


def antipode(field, acquired, rng, cfg):
    return -3.0 * acquired[-1]          # off the sphere on purpose: nbv.run moves it onto the sphere


def seeded(field, acquired, rng, cfg):
    assert field.occupancy(torch.zeros((4, 3))).shape == (4,)
    return rng.normal(size=3)


def fails(field, acquired, rng, cfg):
    if len(acquired) == 2:
        raise RuntimeError("boom")
    return -acquired[-1]


def not_a_position(field, acquired, rng, cfg):
    return [np.nan, 0.0, 1.0]


def adds_a_view(field, acquired, rng, cfg):
    field.add_view(*field.views[-1].values())
    return -acquired[-1]
"""


def test_policies_of_ones_own_run_beside_the_built_in_ones(small_dataset, tiny_checkpoint, tmp_path):
    """--policies takes [NAME=]FILE.py:FUNCTION: each is called with the reconstruction, the acquired
    positions and its episode's seeded stream; its answer, moved onto the sphere, is the view acquired
    (an antipode policy's poses alternate exactly; a seeded one's first answer is the episode stream's
    first normal draw); the first view is shared; examples/policies.py runs; a re-run repeats it all."""
    from nbv.episodes.episode import policy_rng
    mine = tmp_path / "mine.py"
    mine.write_text(OWN_POLICIES)
    example = ROOT / "examples" / "policies.py"
    policies = f"random,{mine}:antipode,rng={mine}:seeded,{example}:max_entropy,{example}:opposite"
    args = ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), *RUN, "--policies", policies]
    r = run_module("nbv.run", *args, "--out", str(tmp_path / "a"))
    assert r.returncode == 0, r.stderr[-3000:]
    rows = read_csv(tmp_path / "a" / "episodes.csv")
    assert {x["policy"] for x in rows} == {"random", "antipode", "rng", "max_entropy", "opposite"}
    assert len(rows) == 2 * 2 * 5 * 3
    pose = {(x["object"], int(x["init"]), x["policy"], int(x["step"])): np.array([float(x[c]) for c in "xyz"]) for x in rows}
    for (oid, init, policy, step), p in pose.items():
        assert abs(np.linalg.norm(p) - 0.8) < 1e-12
        assert np.array_equal(pose[oid, init, policy, 1], pose[oid, init, "random", 1])   # the shared first view
        if policy == "antipode" and step > 1:
            assert np.allclose(p, -pose[oid, init, policy, step - 1], atol=1e-15)
        if policy == "rng" and step == 2:
            v = policy_rng(oid, init, "rng", 0).normal(size=3)
            assert np.allclose(p, 0.8 * v / np.linalg.norm(v), atol=1e-15)
    for x in rows:
        if x["policy"] == "max_entropy" and x["step"] != "1":
            scores = json.loads(x["candidate_uncertainty"])
            assert len(scores) == 20 and abs(max(scores) - float(x["uncertainty"])) < 1e-6
    config = json.loads((tmp_path / "a" / "config.json").read_text())
    import hashlib
    assert config["user_policies"]["rng"]["sha256"] == hashlib.sha256(mine.read_bytes()).hexdigest()
    assert set(config["user_policies"]) == {"antipode", "rng", "max_entropy", "opposite"}
    assert "antipode" in (tmp_path / "a" / "tables.txt").read_text()
    r = run_module("nbv.run", *args, "--out", str(tmp_path / "b"))
    assert r.returncode == 0, r.stderr[-3000:]
    def key(x):
        return x["object"], x["init"], x["policy"], x["step"], x["iou"], x["x"], x["y"], x["z"]
    assert sorted(map(key, read_csv(tmp_path / "b" / "episodes.csv"))) == sorted(map(key, rows))


@pytest.mark.parametrize("entry, needle", [
    ("NOFILE.py:antipode", "no such file"),
    ("MINE:nothere", "has no function 'nothere'"),
    ("random=MINE:antipode", "built-in policy's name"),
    ("9x=MINE:antipode", "name '9x'"),
    ("MINE:antipode,MINE:antipode", "antipode given twice"),
    ("BROKEN:antipode", "importing"),
    ("MINE", "unknown"),
])
def test_own_policy_bad_spec_one_line(small_dataset, tiny_checkpoint, tmp_path, entry, needle):
    mine, broken = tmp_path / "mine.py", tmp_path / "broken.py"
    mine.write_text(OWN_POLICIES)
    broken.write_text("raise ImportError('needs a package this machine lacks')\n")
    entry = entry.replace("NOFILE", str(tmp_path / "none")).replace("MINE", str(mine)).replace("BROKEN", str(broken))
    r = run_module("nbv.run", "--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), *RUN,
                   "--policies", f"random,{entry}", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert not (tmp_path / "o").exists()


def test_own_policy_that_fails_stops_the_run_in_one_line_and_keeps_the_finished_episodes(small_dataset, tiny_checkpoint,
                                                                                          tmp_path):
    """A policy that raises (or answers no position) ends the run with one line naming it; the episodes
    finished before stay, and the folder is not resumed with changed code for a policy it ran."""
    mine = tmp_path / "mine.py"
    mine.write_text(OWN_POLICIES)
    out = tmp_path / "o"
    args = ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), *RUN, "--out", str(out)]
    r = run_module("nbv.run", *args, "--policies", f"random,{mine}:fails")
    assert r.returncode != 0 and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert r.stderr.strip().splitlines()[-1].endswith(f"policy fails ({mine}:fails) failed after 2 acquired views: "
                                                      "RuntimeError: boom"), r.stderr[-2000:]
    done = read_csv(out / "episodes.csv")
    assert [x["policy"] for x in done] == ["random"] * 3       # the first episode, whole; none of the failing one
    r = run_module("nbv.run", *args, "--policies", f"random,{mine}:not_a_position")
    assert r.returncode != 0 and "expected a finite, non-zero (3,) camera position" in r.stderr, r.stderr[-2000:]
    r = run_module("nbv.run", *args, "--policies", f"random,{mine}:adds_a_view")
    assert r.returncode != 0 and "changed the field's views (1 -> 2)" in r.stderr, r.stderr[-2000:]
    mine.write_text(OWN_POLICIES.replace("boom", "fixed"))
    r = run_module("nbv.run", *args, "--policies", f"random,{mine}:fails")
    assert r.returncode != 0 and "policy fails ran there with other code" in r.stderr, r.stderr[-2000:]
    assert read_csv(out / "episodes.csv")[:3] == done
