"""Two whole nbv.run benchmarks on instances of unequal speed, object by object (session 31).

    python docs/results/speed-s31/instance_control.py LOG_A EPISODES_A LOG_B EPISODES_B

Per object (60 episodes: 10 inits x 6 policies): wall seconds read off each log's progress bar,
the seconds of the candidate and gradient decisions (the runs' ``seconds`` column: the same work
in both runs, grid build included, so their ratio measures how much slower B's machine ran at
that time: the control), of the oracle's decisions (whose screen changed) and the rest (captures,
IoUs, start-up). Each ratio over the control is B's code against A's at equal machine speed.
"""
import collections
import csv
import re
import sys


def progress_marks(path: str) -> dict[int, int]:
    """episodes done -> seconds elapsed, from the first time each count appears on the log's bar."""
    text = open(path, errors="replace").read().replace("\r", "\n")
    out = {}
    for m in re.finditer(r"\| *(\d+)/(\d+) \[(\d+):(\d+)(?::(\d+))?", text):
        a, b, c = m.group(3), m.group(4), m.group(5)
        out.setdefault(int(m.group(1)), int(a) * 3600 + int(b) * 60 + int(c) if c else int(a) * 60 + int(b))
    return out


def decision_seconds(path: str) -> tuple[dict[str, float], dict[str, float], list[str]]:
    """Per object: the candidate and gradient decisions' seconds, the oracle's; objects in run order."""
    control, oracle, order = collections.defaultdict(float), collections.defaultdict(float), []
    for r in csv.DictReader(open(path)):
        s = float(r["seconds"] or 0)
        if r["policy"] in ("candidate", "gradient"):
            control[r["object"]] += s
        elif r["policy"] == "oracle":
            oracle[r["object"]] += s
        if r["object"] not in order:
            order.append(r["object"])
    return control, oracle, order


def main(log_a, eps_a, log_b, eps_b, per_object=60):
    ma, mb = progress_marks(log_a), progress_marks(log_b)
    (ca, oa, _), (cb, ob, objs) = decision_seconds(eps_a), decision_seconds(eps_b)
    print(f"{'object':10} {'wall A':>7} {'wall B':>7} {'ctrl A':>7} {'ctrl B':>7} {'B/A':>5} {'oracle B/A':>10} "
          f"{'rest B/A':>8}   at equal speed: {'wall':>5} {'oracle':>6} {'rest':>5}")
    t = collections.Counter()
    for k, o in enumerate(objs):
        lo, hi = per_object * k, per_object * (k + 1)
        if not all(x in m for x in (lo, hi) for m in (ma, mb)):
            continue
        wa, wb = ma[hi] - ma[lo], mb[hi] - mb[lo]
        ra, rb = wa - ca[o] - oa[o], wb - cb[o] - ob[o]
        t.update({"wa": wa, "wb": wb, "ca": ca[o], "cb": cb[o], "oa": oa[o], "ob": ob[o], "ra": ra, "rb": rb})
        _row(o, wa, wb, ca[o], cb[o], oa[o], ob[o], ra, rb)
    _row("all", t["wa"], t["wb"], t["ca"], t["cb"], t["oa"], t["ob"], t["ra"], t["rb"])
    slow = t["cb"] / t["ca"]
    print(f"B's machine ran {slow:.3f}x slower than A's by the control; B's wall {t['wb'] / t['wa']:.3f}x A's, "
          f"{t['wb'] / t['wa'] / slow:.3f}x at equal machine speed")


def _row(name, wa, wb, ca, cb, oa, ob, ra, rb):
    slow = cb / ca
    print(f"{name:10} {wa:7.0f} {wb:7.0f} {ca:7.0f} {cb:7.0f} {slow:5.2f} {ob / oa:10.2f} {rb / ra:8.2f}   "
          f"{'':16}{wb / wa / slow:5.2f} {ob / oa / slow:6.2f} {rb / ra / slow:5.2f}")


if __name__ == "__main__":
    if len(sys.argv) != 5:
        sys.exit(__doc__)
    main(*sys.argv[1:])
