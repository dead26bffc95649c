"""nbv.episodes.acquisition: the one acquisition interface (sphere, frame pool, one's own), the pool
policies, farthest view sampling, and nbv.run on recorded sequences and with --acquire."""
import hashlib
import json

import numpy as np
import pytest
import torch
from conftest import CFG, ROOT, RUN, read_csv, run_module
from fakes import SoftBoxField

from nbv.episodes.acquisition import FramePool, held_out_frames
from nbv.policies.builtin import (
    CandidateConfig,
    OracleConfig,
    OracleHooks,
    ViewOffer,
    builtin_policy,
    decide,
    fvs_policy,
    gradient_policy,
    oracle_policy,
)
from nbv.results.run_folder import read_candidates
from render import camera


class FixedOffer(ViewOffer):
    def __init__(self, cands):
        self.cands = np.asarray(cands, dtype=np.float64)

    def offer(self, rng, acquired, n):
        return self.cands[:n]


def test_fvs_picks_the_candidate_farthest_from_every_acquired_view():
    """Hand-computed: acquired views at +x and +y; of the candidates, -x is 2 from +x and sqrt(2)
    from +y (nearest: sqrt 2 = 1.414); -y likewise; (-0.6, -0.6, 0.529...) is farther from both."""
    acquired = np.array([[0.8, 0, 0], [0, 0.8, 0]])
    c = [[-0.8, 0, 0], [0, 0, 0.8], [-0.6, -0.6, np.sqrt(0.64 - 0.72 + 0.08 + 0.0)], [0, -0.8, 0]]
    c[2] = [-0.6, -0.4, np.sqrt(0.64 - 0.36 - 0.16)]
    nearest = [min(np.linalg.norm(np.subtract(p, a)) for a in acquired) for p in c]
    assert nearest == pytest.approx([np.sqrt(1.28), np.sqrt(1.28), np.sqrt(1.64 + 0.16 + 0.12), np.sqrt(1.28)], abs=1e-9)
    d = fvs_policy(None, acquired, np.random.default_rng(0), CFG, CandidateConfig(candidates=4), FixedOffer(c))
    assert np.array_equal(d.position, c[2])
    assert d.candidate_uncertainty == pytest.approx(nearest)


def ring_pool(n: int = 24) -> FramePool:
    """n frames on a horizontal ring of radius 0.8, frame i at angle 2 pi i / n, looking at the origin."""
    a = 2 * np.pi * np.arange(n) / n
    pos = 0.8 * np.stack([np.cos(a), np.sin(a), np.zeros(n)], -1)
    c2w = camera.look_at(torch.as_tensor(pos)).numpy()
    return FramePool("ring", np.zeros((n, 8, 8, 3), np.uint8), np.zeros((n, 8, 8), bool), c2w, init=0, seed=0)


def test_frame_pool_holds_out_ten_evenly_spaced_frames_and_offers_the_rest():
    pool = ring_pool()
    assert pool.test.tolist() == [0, 3, 5, 8, 10, 13, 15, 18, 20, 23] == held_out_frames(24).tolist()
    acquired = pool.positions[[1, 2]]
    rng = np.random.default_rng(0)
    for _ in range(20):
        offered = [pool.index(p) for p in pool.offer(rng, acquired, 5)]
        assert len(set(offered)) == 5 and not set(offered) & {0, 3, 5, 8, 10, 13, 15, 18, 20, 23, 1, 2}
    assert len(pool.offer(rng, acquired, 50)) == 24 - 10 - 2          # never more than are left
    assert pool.index(pool.first()) in pool.pool
    np.testing.assert_array_equal(pool.capture(pool.positions[4])[2], pool.c2w[4])
    with pytest.raises(ValueError, match="no frame at camera position"):
        pool.index([0.1, 0.2, 0.3])



def test_a_pool_offers_only_frames_at_the_spheres_distance_from_the_acquired_ones():
    """On the ring (radius 0.8), squared distance > MIN_SQ_DIST = 0.7 means more than 63 degrees from
    every acquired frame: from frames 1 and 2 (15 and 30 degrees) the admissible frames left are
    7, 9, 11, 12, 14, 16, 17 and 19 (75 to 285 degrees), and every draw of 5 comes from them. Asked
    for more than pass, the bound is lowered until enough do, as on the sphere."""
    from nbv.policies.builtin import MIN_SQ_DIST
    pool = ring_pool()
    acquired = pool.positions[[1, 2]]
    angle = {i: np.degrees(min(np.arccos(np.clip(pool.positions[i] @ a / 0.64, -1, 1)) for a in acquired))
             for i in pool.left(acquired)}
    far = {i for i, deg in angle.items() if 2 * 0.64 * (1 - np.cos(np.radians(deg))) > MIN_SQ_DIST}
    assert far == {7, 9, 11, 12, 14, 16, 17, 19}
    rng = np.random.default_rng(3)
    seen = set()
    for _ in range(30):
        offered = {pool.index(p) for p in pool.offer(rng, acquired, 5)}
        assert len(offered) == 5 and offered <= far
        seen |= offered
    assert seen == far                                                   # uniform over them: every one comes up
    ten = {pool.index(p) for p in pool.offer(rng, acquired, 10)}
    assert len(ten) == 10 and far <= ten                                 # the bound lowered: the nearest next
    assert all(angle[i] > 40 for i in ten - far)

def test_pool_policies_on_a_known_pool():
    """From frame 1 (15 degrees) of the ring: even takes the frame left farthest from it (13, at 195
    degrees, is held out, so 12 or 14, equally far: 12 comes first); odd skips that pick and takes the
    frame left farthest from both; random and candidate pick among the 13 frames left (24 - 10 held
    out - 1 acquired); the oracle takes its best-scoring candidate."""
    pool = ring_pool()
    acquired = pool.positions[[1]]
    rng = np.random.default_rng(0)
    left = set(pool.left(acquired).tolist())
    even = pool.index(builtin_policy("even", views=pool)(None, acquired, rng, CFG).position)
    dist = {i: np.linalg.norm(pool.positions[i] - pool.positions[1]) for i in left}
    assert even == 12 and dist[12] == max(dist.values())
    odd = pool.index(builtin_policy("odd", views=pool)(None, acquired, rng, CFG).position)
    both = {i: min(np.linalg.norm(pool.positions[i] - pool.positions[j]) for j in (1, 12)) for i in left - {12}}
    assert both[odd] == max(both.values())
    assert pool.index(builtin_policy("random", views=pool)(None, acquired, rng, CFG).position) in left
    d = decide(builtin_policy("candidate", views=pool), SoftBoxField(), acquired, rng, CFG)
    assert len(d.candidates) == len(left) == 13 and {pool.index(c) for c in d.candidates} == left  # 20 asked
    hooks = OracleHooks(lambda p: -abs(pool.index(p) - 9))             # "true gain": best at frame 9
    o = oracle_policy(None, acquired, rng, CFG, hooks, OracleConfig(candidates=20), pool)
    assert pool.index(o.position) == 9


def test_gradient_policy_is_refused_on_a_frame_pool():
    pool = ring_pool()
    with pytest.raises(ValueError, match="gradient policy moves the camera anywhere"):
        builtin_policy("gradient", views=pool)
    with pytest.raises(ValueError, match="these views can only be picked"):
        gradient_policy(SoftBoxField(), pool.positions[[1]], np.random.default_rng(0), CFG, views=pool)


@pytest.fixture(scope="module")
def sequences(tmp_path_factory):
    out = tmp_path_factory.mktemp("seq") / "co3d"
    proc = run_module("render.build_sequences", "--out", str(out), "--sequences", "2", "--frames", "16",
                      "--resolution", "64", "--spp", "2", "--no-progress")
    assert proc.returncode == 0, proc.stderr
    return out


POOL_RUN = ["--split", "all", "--objects", "1", "--inits", "2",
            "--budget", "3", "--candidates", "3", "--psnr-pixels", "40", "--threads", "2"]


def test_run_on_recorded_sequences(sequences, tiny_2d_checkpoint, tmp_path):
    """nbv.run --sequences: the CO3D protocol's policies pick frames of the pool (never a held-out one,
    never one twice), share the first frame, and are measured by PSNR only; fvs ranks candidate's pool."""
    from render.sequences import find_sequences, load_sequence
    r = run_module("nbv.run", "--sequences", str(sequences), "--checkpoint", str(tiny_2d_checkpoint), *POOL_RUN,
                   "--out", str(tmp_path / "pool"))
    assert r.returncode == 0, r.stderr[-3000:]
    rows = read_csv(tmp_path / "pool" / "episodes.csv")
    assert {x["policy"] for x in rows} == {"candidate", "fvs", "random", "even", "odd", "oracle"}
    assert len(rows) == 6 * 2 * 3 and all(x["iou"] == "" and float(x["psnr"]) > 5 for x in rows)
    seq = load_sequence(find_sequences(sequences)[0])
    pool = FramePool(seq.ref.name, seq.rgb, seq.mask, seq.c2w)
    for (init, policy) in {(x["init"], x["policy"]) for x in rows}:
        ep = sorted((x for x in rows if x["init"] == init and x["policy"] == policy), key=lambda x: int(x["step"]))
        frames = [pool.index([float(x[c]) for c in "xyz"]) for x in ep]
        assert len(set(frames)) == 3 and not set(frames) & set(pool.test.tolist())
        first = [x for x in rows if x["init"] == init and x["step"] == "1"]
        assert len({(x["x"], x["y"], x["z"], x["psnr"]) for x in first}) == 1
    cands = read_candidates(tmp_path / "pool")                  # candidates.csv: the positions behind the scores
    for x in rows:
        pos = cands[(x["object"], int(x["init"]), x["policy"], int(x["step"]))]
        assert len(pos) == len(json.loads(x["candidate_uncertainty"]))
        if x["policy"] in ("candidate", "fvs", "oracle") and x["step"] != "1":
            assert len(pos) == 3 and np.abs(pos - [float(x[c]) for c in "xyz"]).sum(1).min() < 1e-5
    config = json.loads((tmp_path / "pool" / "config.json").read_text())
    assert config["preset"] == "paper-co3d" and config["candidates"] == 3 and config["sequences"] == str(sequences)
    assert "mean PSNR" in (tmp_path / "pool" / "tables.txt").read_text()


@pytest.mark.parametrize("extra, needle", [
    (["--policies", "candidate,gradient"], "--policies gradient: the gradient policy moves the camera anywhere"),
    (["--checkpoint", "TINY3D"], "needs a 2D checkpoint"),
    (["--budget", "7"], "16 frames leave 6 to pick from after the 10 held out; --budget 7 needs 7"),
])
def test_run_on_sequences_refuses_in_one_line(sequences, tiny_checkpoint, tiny_2d_checkpoint, tmp_path, extra, needle):
    args = [a.replace("TINY3D", str(tiny_checkpoint)) for a in extra]
    r = run_module("nbv.run", "--sequences", str(sequences), "--checkpoint", str(tiny_2d_checkpoint), *POOL_RUN, *args,
                   "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and "Traceback" not in r.stderr and needle in r.stderr.strip().splitlines()[-1]


OWN_ACQUISITION = '''
import numpy as np


class Broken:
    def capture(self, position):
        return np.zeros((4, 4, 3), np.uint8), np.zeros((5, 5), bool), np.eye(4)


def broken(object_id, object_dir, init, seed):
    return Broken()


def fails(object_id, object_dir, init, seed):
    raise RuntimeError("no robot")
'''


def test_acquisition_of_ones_own(small_dataset, tiny_checkpoint, tmp_path):
    """--acquire FILE.py:FACTORY (examples/acquisition.py's turntable): every view, the first
    included, is one the turntable offers (two camera heights); its source is hashed into config.json;
    the gradient policy, which needs poses on demand, is refused there in one line."""
    example = ROOT / "examples" / "acquisition.py"
    args = ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), *RUN, "--policies", "candidate,random,even"]
    r = run_module("nbv.run", *args, "--acquire", f"{example}:turntable", "--out", str(tmp_path / "t"))
    assert r.returncode == 0, r.stderr[-3000:]
    rows = read_csv(tmp_path / "t" / "episodes.csv")
    assert len(rows) == 2 * 2 * 3 * 3
    assert {round(float(x["z"]), 9) for x in rows} <= {0.15, 0.45}
    config = json.loads((tmp_path / "t" / "config.json").read_text())
    assert config["acquire"]["sha256"] == hashlib.sha256(example.read_bytes()).hexdigest()
    r = run_module("nbv.run", *args, "--policies", "gradient", "--acquire", f"{example}:turntable",
                   "--out", str(tmp_path / "g"))
    assert r.returncode == 2 and "gradient" in r.stderr.strip().splitlines()[-1]


@pytest.mark.parametrize("factory, needle", [
    ("broken", "capture answered rgb (4, 4, 3) uint8, mask (5, 5)"),
    ("fails", "fails failed: RuntimeError: no robot"),
    ("nothere", "has no function 'nothere'"),
])
def test_acquisition_of_ones_own_fails_in_one_line(small_dataset, tiny_checkpoint, tmp_path, factory, needle):
    mine = tmp_path / "mine.py"
    mine.write_text(OWN_ACQUISITION)
    r = run_module("nbv.run", "--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), *RUN,
                   "--policies", "random", "--acquire", f"{mine}:{factory}", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert needle in r.stderr.strip().splitlines()[-1]
