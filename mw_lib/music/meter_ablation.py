"""Two ways the shipped metrical-level choosers (`meter.py`) could have been changed, measured on
validation data only (the split and the test-like dance tunes, `beatdata.validation_examples`):

- offline, a **margin** (the free decode's level keeps the beat unless another level scores at
  least `margin` higher) and a **tempo prior** (every candidate's score loses
  `weight * log2(bpm / centre)^2`, a log-normal preference for tempi near `centre`, as librosa's
  tempo estimator has): `rescore` on the offline candidate sets of each validation example;
- online, the **weights**: the offline chooser's weights, or the sum of both choosers' linear
  scores, in place of the online chooser's own (the forward filter with the level check run
  over every validation example).

Written as `results/tables/beat_meter_ablation.{csv,md}` by `tools/meter_ablation.py`. Nothing
here is shipped: the table records what was tried beside the shipped choosers (its first row of
each part), so that a later change is judged against it.
"""

from __future__ import annotations

import numpy as np

from mw_lib.music.meter import RATIOS

MARGINS = (0.0, 0.5, 1.0, 2.0)
PRIOR_WEIGHTS = (0.0, 0.5, 1.0, 2.0)
PRIOR_CENTRES_BPM = (100.0, 120.0)


def rescore(chooser, cands: list[dict], margin: float = 0.0, prior_weight: float = 0.0,
            prior_centre_bpm: float = 120.0) -> int:
    """Index of the candidate the chooser picks with a margin for the free decode (ratio 1) and
    a log-normal tempo prior (weight per squared octave from prior_centre_bpm)."""
    s = np.asarray(chooser.scores(cands), float).copy()
    bpm = np.array([c["bpm"] for c in cands], float)
    s -= prior_weight * np.log2(bpm / prior_centre_bpm) ** 2
    for i, c in enumerate(cands):
        if c["ratio"] == 1.0:
            s[i] += margin
    return int(np.argmax(s))


def offline_grid(chooser, candidate_sets: list, examples: list, margins=MARGINS,
                 weights=PRIOR_WEIGHTS, centres=PRIOR_CENTRES_BPM) -> list[dict]:
    """One row per (margin, prior weight, centre): the validation F of the level each rule picks
    (`candidate_sets[i]`: example i's offline candidates, each with its F 'f')."""
    from mw_lib.music.beatdata import set_balanced_mean, set_means

    rows = []
    for m in margins:
        for w in weights:
            for c in (centres if w > 0 else centres[-1:]):
                f = np.array([cands[rescore(chooser, cands, m, w, c)]["f"] if cands else 0.0
                              for cands in candidate_sets])
                rows.append({"part": "offline", "change": f"margin {m:g}, prior {w:g}/oct^2 at {c:g} BPM",
                             "margin": m, "prior_weight": w, "prior_centre_bpm": c,
                             "validation_f": set_balanced_mean(f, examples),
                             **{f"validation_f_{k.replace(' ', '_')}": v
                                for k, v in set_means(f, examples).items()}})
    return rows


def linear_chooser(weights: np.ndarray):
    """A `meter.MeterChooser` scoring raw features by `weights` (no standardization)."""
    from mw_lib.music.meter import MeterChooser

    n = len(weights)
    return MeterChooser(np.asarray(weights, float), np.zeros(n), np.ones(n), 0.0)


def raw_weights(chooser) -> np.ndarray:
    """The chooser's weights on raw features (its score up to a constant, which no choice sees)."""
    return chooser.weights / chooser.std


# -- which levels the right beat sits at, and what each level set could give at best ------------
# 3:4 and 4:3 are not among the shipped choosers' levels (meter.RATIOS); on the dance tunes the
# online tracker was seen at 4:3 of a reel's beat (a dotted-quarter pulse in 2/2), which no
# shipped level undoes. `level_rows` measures, before any refit, whether adding them raises the
# ceiling (the best candidate's F, an oracle no chooser reaches) and what the shipped chooser,
# whose features include the ratio, makes of them unrefit.
EXTENDED_RATIOS = tuple(sorted(RATIOS + (3 / 4, 4 / 3)))
LEVEL_SETS = {"shipped levels (meter.RATIOS)": RATIOS, "with 3:4 and 4:3": EXTENDED_RATIOS}


def _within(cands: list[dict], ratios) -> list[dict]:
    return [c for c in cands if any(abs(c["ratio"] - r) < 1e-9 for r in ratios)]


def level_rows(chooser, candidate_sets: list, examples: list, part: str,
               level_sets: dict = LEVEL_SETS) -> list[dict]:
    """One row per level set: the F of the free decode (ratio 1), of the chooser's pick among
    the set's candidates, and of the best candidate (the oracle ceiling), as validation means
    (`candidate_sets[i]`: the candidates, each with its F 'f', of examples[i], computed with every
    level of the largest set)."""
    from mw_lib.music.beatdata import set_balanced_mean, set_means

    rows = []
    for name, ratios in level_sets.items():
        picks = {"free decode (ratio 1)": [], "chooser": [], "oracle (best candidate)": []}
        for cands in candidate_sets:
            sub = _within(cands, ratios)
            if not sub:
                for v in picks.values():
                    v.append(0.0)
                continue
            picks["free decode (ratio 1)"].append(next((c["f"] for c in sub if c["ratio"] == 1.0), 0.0))
            picks["chooser"].append(chooser.choose(sub)["f"] if chooser is not None else 0.0)
            picks["oracle (best candidate)"].append(max(c["f"] for c in sub))
        for how, f in picks.items():
            rows.append({"part": part, "levels": name, "pick": how,
                         "validation_f": set_balanced_mean(f, examples),
                         **{f"validation_f_{k.replace(' ', '_')}": v
                            for k, v in set_means(f, examples).items()}})
    return rows


def tune_type(example_id: str) -> str:
    """A dance validation example's tune type from its id ('dv00_jig_1031' -> 'jig'); the
    validation split's examples are 'split'."""
    parts = str(example_id).split("_")
    return parts[1] if len(parts) > 2 and parts[0].startswith("dv") else "split"


def best_level_shares(candidate_sets: list, groups: list[str], min_f: float = 0.8) -> list[dict]:
    """Per group (tune type), the share of candidate sets whose best candidate (reaching min_f)
    is at each ratio, and the share where none reaches min_f."""
    from collections import Counter, defaultdict

    counts, totals = defaultdict(Counter), Counter()
    for cands, g in zip(candidate_sets, groups):
        totals[g] += 1
        best = max(cands, key=lambda c: c["f"]) if cands else None
        key = "none reaches F %.1f" % min_f if best is None or best["f"] < min_f else \
            _ratio_name(best["ratio"])
        counts[g][key] += 1
    return [{"group": g, "sets": totals[g], **{k: v / totals[g] for k, v in counts[g].items()}}
            for g in totals]


def _ratio_name(r: float) -> str:
    from fractions import Fraction

    fr = Fraction(r).limit_denominator(4)
    return f"{fr.numerator}:{fr.denominator}"


# -- how the online check acts on the chooser's picks (meter.OnlineCheck) ------------------------
# The online chooser's per-window picks reach 0.77 validation F where the best candidate of each
# window would reach 0.89 (beat_meter_levels.md): single 8-s windows are noisy evidence of a level
# that, in a tune, rarely changes. Two ways to use more of the past are measured with the shipped
# chooser unrefit: a longer window (more beats per grid), and evidence summed over checks.
CHECK_WINDOWS_S = (8.0, 12.0, 16.0, 24.0)
CHECK_MEMORIES_S = (4.0, 10.0, 30.0)
CHECK_MARGINS_NATS = (0.5, 2.0, 5.0)


def online_checks(windows=CHECK_WINDOWS_S, memories=CHECK_MEMORIES_S, margins=CHECK_MARGINS_NATS,
                  evidence_windows=(8.0, 16.0)) -> dict:
    """{name: meter.OnlineCheck}: the two-in-a-row rule at every window, and the evidence rule at
    each memory and margin for the windows in evidence_windows; the first is the shipped rule."""
    from mw_lib.music.meter import OnlineCheck

    out = {f"two in a row, {w:g}-s window": OnlineCheck(window_s=w) for w in windows}
    for w in evidence_windows:
        for m in memories:
            for g in margins:
                out[f"evidence, {w:g}-s window, memory {m:g} s, margin {g:g}"] = \
                    OnlineCheck(window_s=w, memory_s=m, margin_nats=g)
    return out


def online_check_f(folder, examples: list, chooser, checks: dict, progress: bool = True) -> dict:
    """{name: per-example F} of the online decoder (`neural.filter_track` with the level check)
    for every OnlineCheck in checks, the model in `folder` run once per example."""
    import dataclasses

    from tqdm.auto import tqdm

    from mw_lib.music.evaluate import score_beats
    from mw_lib.music.neural import filter_track, hmm_config, load_model

    model, hmm = load_model("online", folder), hmm_config("online", folder)
    out = {name: [] for name in checks}
    for ex in tqdm(examples, desc="online level checks (validation)", disable=not progress):
        mel = ex["mel"].astype(np.float32)
        act = model.activations(mel)
        for name, check in checks.items():
            ch = dataclasses.replace(chooser, check=check)
            est = filter_track(act[:, 0], hmm, ch, act[:, 1], mel)["beats"]
            out[name].append(score_beats(ex["beats"], est)["f_measure"])
    return {k: np.asarray(v) for k, v in out.items()}


def online_check_rows(per_example: dict, checks: dict, examples: list) -> list[dict]:
    """Table rows of `online_check_f`'s result: validation F (the two sets' means and their mean)
    and the share of examples at F >= 0.8, per check."""
    import dataclasses

    from mw_lib.music.beatdata import set_balanced_mean, set_means

    rows = []
    for name, f in per_example.items():
        rows.append({"part": "online check", "change": name, **dataclasses.asdict(checks[name]),
                     "validation_f": set_balanced_mean(f, examples),
                     **{f"validation_f_{k.replace(' ', '_')}": v
                        for k, v in set_means(f, examples).items()},
                     "share_f_ge_0.8": float(np.mean(f >= 0.8))})
    return rows


# -- what the chooser is fit on: subsets of the training split, judged on three validation sets --
# Found on validation (scratch diagnosis, then this section's table): 7 of the test-like set's 16
# hornpipes and 9 of the meter-mix set's 36 clogs and strathspeys are taken at twice their tempo.
# Over a slow 2/2 hornpipe's beat the network fires almost as much on the half-beat (a quarter
# note) as on the beat, so the level is left to the chooser's tempo prior, which it learns from
# the training split. There the same sound carries both labels: 55 of the dance segment's 109
# tunes typed Hornpipe are written in common time (Aird's Airs' C), whose beat is the quarter
# note, so a 4/4 hornpipe at quarter = 150 BPM is labelled 150 where a 2/2 one at half = 75 BPM,
# which sounds the same, is labelled 75. Dance collections (O'Neill's, Ryan's) write hornpipes
# and clogs in 2/2 or 2/4. Each subset below is fit with the chooser's L2 grid and scored by the
# offline decoder on the three validation sets; the online check re-runs the best of them.
def training_group(recipe: dict, index: int, meters: dict) -> str:
    """The segment of a training recipe ('mixed', 'solo', 'meter') or, for a dance tune,
    'dance <type> <meter>' (recipe v6's cut-time segment: '... in two'; `meters`: {(file, x): the
    ABC M: field without spaces})."""
    from mw_lib.music.beatdata import N_MIXED

    if recipe.get("kind") == "dance":
        counted = " in two" if recipe.get("cut_time") else ""
        return f"dance {recipe['type']} {meters[(recipe['file'], recipe['x'])]}{counted}"
    if "melody_meter" in recipe:
        return "meter"
    return "mixed" if index < N_MIXED["train"] else "solo"


def dance_meters(recipes: list[dict]) -> dict:
    """{(file, x): meter} of the dance recipes' tunes (read from the raw ABC text)."""
    from mw_lib.music.realmusic import abc_tunes

    out = {}
    for f in sorted({r["file"] for r in recipes if r.get("kind") == "dance"}):
        for t in abc_tunes(f):
            out[(f, t["x"])] = t["meter"].replace(" ", "")
    return out


def _common_time_hornpipe(group: str) -> bool:
    return group.startswith("dance Hornpipe ") and group.split()[-1] in ("C", "4/4")


# Subsets of the training split a chooser can be fit on (`train-beats --fit-meter --meter-training
# NAME`): name -> (which training groups it keeps, what it is).
TRAINING_SUBSETS = {
    "all": (lambda g: True, "every training example (the shipped choosers' fit)"),
    "no-4/4-hornpipes": (lambda g: not _common_time_hornpipe(g),
                         "without the dance segment's common-time tunes typed Hornpipe"),
    "solo": (lambda g: g != "mixed", "the solo textures: solo melodies, the meter and dance segments"),
    "solo-no-4/4-hornpipes": (lambda g: g != "mixed" and not _common_time_hornpipe(g),
                              "the solo textures without the common-time hornpipes"),
}


def subset_keeps(name: str):
    """The group predicate of a TRAINING_SUBSETS name (ValueError naming the choices otherwise)."""
    if name not in TRAINING_SUBSETS:
        raise ValueError(f"no training subset {name!r}; one of {', '.join(TRAINING_SUBSETS)}")
    return TRAINING_SUBSETS[name][0]


def subset_rows(train_sets: list, train_groups: list[str], val_sets: list, val_examples: list,
                subsets: dict = TRAINING_SUBSETS, level_sets: dict = LEVEL_SETS,
                grid=(1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0), reference=None) -> tuple[list[dict], dict]:
    """Offline: one row per (training subset, level set, L2): fit on the subset's labelled
    candidate sets among the level set's candidates (`meter.fit`), scored by the F of its pick on
    each validation example (`val_sets[i]`: example i's candidates, each with its F 'f'). With a
    `reference` chooser (the shipped one) a first row scores it, and one the free decode. Returns
    (rows, {(subset, levels, l2): chooser})."""
    from mw_lib.music import meter
    from mw_lib.music.beatdata import set_balanced_mean, set_means

    def row(name_subset, name_levels, l2, f, n_sets):
        return {"part": "offline", "training": name_subset, "levels": name_levels, "l2": l2,
                "n_train_sets": n_sets, "validation_f": set_balanced_mean(f, val_examples),
                **{f"validation_f_{k.replace(' ', '_')}": v
                   for k, v in set_means(f, val_examples).items()}}

    rows, fitted = [], {}
    free = np.array([next((c["f"] for c in s if c["ratio"] == 1.0), 0.0) for s in val_sets])
    rows.append(row("-", "free decode (ratio 1)", np.nan, free, 0))
    if reference is not None:
        f = np.array([reference.choose(_within(s, RATIOS))["f"] if _within(s, RATIOS) else 0.0
                      for s in val_sets])
        rows.append(row("shipped chooser", "shipped levels (meter.RATIOS)", reference.l2, f, 0))
    for sname, (keep, _) in subsets.items():
        for lname, ratios in level_sets.items():
            xs, ys = meter.labelled([_within(s, ratios) for s, g in zip(train_sets, train_groups)
                                     if keep(g)])
            for l2 in grid:
                ch = meter.fit(xs, ys, l2)
                fitted[(sname, lname, l2)] = ch
                f = np.array([ch.choose(_within(s, ratios))["f"] if _within(s, ratios) else 0.0
                              for s in val_sets])
                rows.append(row(sname, lname, l2, f, len(xs)))
    return rows, fitted


def group_rows(chooser, candidate_sets: list, groups: list[str], ratios=RATIOS) -> list[dict]:
    """Per group (a training segment or dance type and meter, or a validation set's tune type):
    the sets, the mean F of the chooser's pick and of the best candidate among `ratios`, and the
    shares of sets where the pick is at twice or half the best candidate's tempo."""
    from collections import defaultdict

    acc = defaultdict(list)
    for cands, g in zip(candidate_sets, groups):
        sub = _within(cands, ratios)
        if not sub:
            continue
        pick, best = chooser.choose(sub), max(sub, key=lambda c: c["f"])
        acc[g].append((pick["f"], best["f"], pick["ratio"] / best["ratio"]))
    rows = []
    for g in sorted(acc):
        v = np.array(acc[g])
        rows.append({"group": g, "sets": len(v), "chooser_f": float(v[:, 0].mean()),
                     "oracle_f": float(v[:, 1].mean()),
                     "share_at_2x": float(np.mean(np.abs(v[:, 2] - 2.0) < 0.05)),
                     "share_at_half": float(np.mean(np.abs(v[:, 2] - 0.5) < 0.02))})
    return rows


def validation_group(example: dict) -> str:
    """A validation example's group: its set and, for the dance and meter-mix tunes, the type
    named in its id ('dv05_hornpipe_1576' -> 'dance validation: hornpipe'; the meter-mix set's
    dotted clogs 'dm49_clog_dotted_1787' -> 'meter-mix validation: clog dotted')."""
    parts = str(example["id"]).split("_")
    name = example.get("set", "validation split")
    if len(parts) > 2 and parts[0][:2] in ("dv", "dm"):
        return f"{name}: {' '.join(parts[1:-1])}"
    return name
