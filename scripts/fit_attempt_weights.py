#!/usr/bin/env python3
"""Fit the attempt score's weights (core/src/plan/attempt.rs, AttemptWeights::DEV) to the
engine's outcomes of the candidates of unheld dev plans, and replay picks on them.

Input: `protograsp evaluate ... --json --grade-candidates 40 --grade-unheld-only` output of dev
scenes (never test: BENCHMARKS.md's rule). Each file must carry both `previews[].cues` (from
session 26's build on) and `graded_candidates`. A file graded by an older build can be joined to
the cues of a newer one as CUES=GRADED (the candidates are the same when only the pick changed;
the join is checked by score).

    python3 scripts/fit_attempt_weights.py dev7.json dev7s2.json
    python3 scripts/fit_attempt_weights.py c_s0.json=unh.json c_s2.json=unh_s2.json

Prints the weights fitted on each file alone and on all (each plan's candidates centred on the
plan's mean, so only differences within a plan count), then each file's held / failed / unknown
picks under the rule the planner uses, with the fitted weights (unknown: the pick was not among
the graded candidates).
"""
import json
import math
import os
import sys

import numpy as np

FEATURES = ["score", "standard_pinch", "wide_pinch", "opening", "holds_at_some_friction", "height_fraction"]
STANDARD_OPENING = math.radians(30.0)


def load(arg):
    cues_file, _, truth_file = arg.partition("=")
    cues = json.load(open(cues_file))
    truth = json.load(open(truth_file)) if truth_file else cues
    by_key = {(s["name"], s["trial"]): s for s in cues["scenes"] if s.get("previews")}
    plans = []
    for s in truth["scenes"]:
        if not s.get("graded_candidates"):
            continue
        c = by_key.get((s["name"], s["trial"]))
        if c is None:
            sys.exit(f"{arg}: no cues for {s['name']} trial {s['trial']}")
        if len(c["previews"]) != len(s["previews"]):
            sys.exit(f"{arg}: {s['name']}: the candidates differ")
        chosen = next((int(x.split()[1]) for x in s["steps"] if "(chosen)" in x), None)
        outcome = {g["index"]: (g.get("engine") or {}).get("outcome") for g in s["graded_candidates"]}
        outcome[chosen] = s["outcome"]
        cand = []
        for i, (p, q) in enumerate(zip(c["previews"], s["previews"])):
            if abs(p["score"] - q["score"]) > 1e-12:
                sys.exit(f"{arg}: {s['name']}: candidate {i} differs")
            if p["closed"] and p["motion"] and p.get("cues"):
                cand.append({"i": i, "p": p, "truth": outcome.get(i)})
        plans.append(cand)
    return plans


def pinch_ids():
    """Prototype ids of the fingertip pinches: the planner reads them from the dictionary; here
    the shipped dictionary's (#5 at the standard opening, #6 wider)."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    d = json.load(open(os.path.join(root, "www", "assets", "dictionary.json")))
    std = {p["id"] for p in d["prototypes"] if p["grip"] == "tips" and abs(p["opening"] - STANDARD_OPENING) < 1e-9}
    wide = {p["id"] for p in d["prototypes"] if p["grip"] == "tips"} - std
    return std, wide


def features(c, pinches):
    p = c["p"]
    std, wide = pinches
    return np.array([
        p["score"],
        1.0 if p["prototype"] in std else 0.0,
        1.0 if p["prototype"] in wide else 0.0,
        p["opening"] / math.radians(75.0),
        1.0 if p["friction_needed"] is not None else 0.0,
        p["cues"]["height_fraction"],
    ])


def fit(plans, pinches, l2=1.0):
    xs, ys = [], []
    for cand in plans:
        graded = [c for c in cand if c["truth"]]
        if not graded:
            continue
        f = np.array([features(c, pinches) for c in graded])
        xs.extend(f - f.mean(axis=0))
        ys.extend(c["truth"] != "failure" for c in graded)
    x = np.hstack([np.array(xs), np.ones((len(xs), 1))])
    y = np.array(ys, float)
    w = np.zeros(x.shape[1])
    reg = l2 * np.diag(np.r_[np.ones(len(w) - 1), 0.0])
    for _ in range(50):
        pr = 1.0 / (1.0 + np.exp(-x @ w))
        w -= np.linalg.solve((x.T * (pr * (1 - pr))) @ x + reg, x.T @ (pr - y) + reg @ w)
    return w[:-1]


def pick(cand, w, pinches):
    """plan::choose::pick_attempt on the candidates of an unheld plan."""
    std, _ = pinches
    for group in ([c for c in cand if c["p"]["prototype"] not in std], cand):
        if not group:
            continue
        fr = [c for c in group if c["p"]["friction_needed"] is not None]
        if fr:
            return min(fr, key=lambda c: (c["p"]["friction_needed"], c["i"]))
        return max(group, key=lambda c: (features(c, pinches) @ w, -c["i"]))
    return None


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    sets = {a: load(a) for a in sys.argv[1:]}
    pinches = pinch_ids()
    everything = [p for s in sets.values() for p in s]
    fitted = {a: fit(s, pinches) for a, s in sets.items()}
    fitted["all"] = fit(everything, pinches)
    print("weights:", ", ".join(FEATURES))
    for a, w in fitted.items():
        print(f"  {a}: " + " ".join(f"{v:+.2f}" for v in w))
    w = fitted["all"]
    print("picks with the weights fitted on all (held / failed / unknown):")
    for a, s in sets.items():
        n = {"held": 0, "failed": 0, "unknown": 0}
        for cand in s:
            c = pick(cand, w, pinches)
            if c is None:
                continue
            t = c["truth"]
            n["unknown" if t is None else "failed" if t == "failure" else "held"] += 1
        print(f"  {a}: {n['held']} / {n['failed']} / {n['unknown']} of {len(s)} plans")


if __name__ == "__main__":
    main()
