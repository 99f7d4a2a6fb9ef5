"""The four-seed rule of docs/protocols.md (issue 18) on the scored tables: a candidate recipe
against the shipped one over fine-tune seeds 3-6. Prints each recipe's falls per seed, their mean
and sample standard deviation, the tracking beside them, and the verdict (the candidate ships only
when its mean falls is lower by more than the larger standard deviation). Writes --out (.md) when
given. Two studies (--study):

- `hard-ground` (the default): the hard-ground recipe; seeds 3 and 4 of both recipes are read from
  the hard-ground comparison's table, seeds 5 and 6 from the four-seed table.
- `from-scratch-own`: the from-scratch chain with its own estimator; its seed 3 from its screen's
  table, seeds 4-6 from its four-seed table (the shipped recipe's rows as in `hard-ground`). With
  the declared early stop, seeds not trained are missing; the verdict then says whether the scored
  seeds alone already make the rule impossible to meet (the bound is at least the shipped recipe's
  standard deviation, and missing seeds fall at least 0 times).

    python tools/four_seed_rule.py [--out results/tables/low_level_four_seed_rule.md]
    python tools/four_seed_rule.py --study from-scratch-own [--out results/tables/low_level_four_seed_rule_from_scratch_own.md]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mw_lib import REPO_ROOT  # noqa: E402

TABLES = REPO_ROOT / "results/tables"
SEEDS_3_4 = TABLES / "low_level_selection_predicted_100ep_hard_ground.csv"
SEEDS_5_6 = TABLES / "low_level_selection_predicted_100ep_four_seed.csv"
SHIPPED = {3: "rough frozen full fine-tune of seed 3 (shipped)", 4: "the same recipe, fine-tune seed 4",
           5: "the shipped recipe, fine-tune seed 5", 6: "the shipped recipe, fine-tune seed 6"}
# Each study: the tables it reads, each recipe's rows by candidate name in them (the shipped recipe
# first, then the candidate), and the sentence that opens its table.
STUDIES = {
    "hard-ground": {
        "tables": (SEEDS_3_4, SEEDS_5_6),
        "recipes": {"shipped recipe": SHIPPED,
                    "hard ground": {s: f"hard ground (bumps 2-6 cm), fine-tune seed {s}" for s in (3, 4, 5, 6)}},
        "wins": "the hard-ground recipe replaces the shipped one.",
        "intro": ("The four-seed rule (docs/protocols.md, declared in a8ccb8a before seeds 5 and 6 were "
                  "trained): fine-tune seeds 3-6 of each recipe scored by the 100-episode rule on validation "
                  "data only (seeds 3 and 4: `low_level_selection_predicted_100ep_hard_ground.md`; 5 and 6: "
                  "`low_level_selection_predicted_100ep_four_seed.md`). `python tools/four_seed_rule.py`. "),
    },
    "from-scratch-own": {
        "tables": (SEEDS_3_4, SEEDS_5_6, TABLES / "low_level_selection_predicted_100ep_from_scratch_own.csv",
                   TABLES / "low_level_selection_predicted_100ep_from_scratch_own_seeds.csv"),
        "recipes": {"shipped recipe": SHIPPED,
                    "from scratch, own estimator": {s: f"from scratch with its own estimator, seed {s}"
                                                    for s in (3, 4, 5, 6)}},
        "wins": "the from-scratch chain with its own estimator replaces the shipped recipe.",
        "intro": ("The four-seed rule (docs/protocols.md) for the from-scratch chain with its own estimator "
                  "(declared in 781dd47 before its seeds 4-6 were trained, with an early stop): fine-tune "
                  "seeds 3-6 of each recipe scored by the 100-episode rule on validation data only (the "
                  "shipped recipe: `low_level_selection_predicted_100ep_hard_ground.md` and "
                  "`low_level_selection_predicted_100ep_four_seed.md`; the chain's seed 3: "
                  "`low_level_selection_predicted_100ep_from_scratch_own.md`, seeds 4-6: "
                  "`low_level_selection_predicted_100ep_from_scratch_own_seeds.md`). "
                  "`python tools/four_seed_rule.py --study from-scratch-own`. "),
    },
}
COLUMNS = ("falls_total", "rough_falls", "val_freq_max_abs_deviation_hz", "randomized_deviation_abs_median_hz")
SEEDS = (3, 4, 5, 6)


def main(argv=None) -> int:
    import pandas as pd

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", choices=sorted(STUDIES), default="hard-ground")
    parser.add_argument("--out", default=None)
    args = parser.parse_args(argv)
    study = STUDIES[args.study]
    rows = pd.concat([pd.read_csv(t) for t in study["tables"] if t.exists()]).set_index("candidate")
    out, missing = [], {}
    for recipe, names in study["recipes"].items():
        for seed, name in names.items():
            if name in rows.index:
                out.append({"recipe": recipe, "seed": seed, **{c: rows.loc[name, c] for c in COLUMNS}})
            else:
                missing.setdefault(recipe, []).append(seed)
    df = pd.DataFrame(out)
    summary = df.groupby("recipe", sort=False).agg(
        falls_per_seed=("falls_total", lambda x: " / ".join(str(int(v)) for v in x)),
        falls_mean=("falls_total", "mean"), falls_std=("falls_total", "std"),
        rough_falls_total=("rough_falls", "sum"),
        worst_val_freq_deviation_hz_mean=("val_freq_max_abs_deviation_hz", "mean"),
        randomized_median_deviation_hz_mean=("randomized_deviation_abs_median_hz", "mean"))
    ship_name, cand_name = list(study["recipes"])
    ship, cand = summary.loc[ship_name], summary.loc[cand_name]
    if ship_name in missing:
        raise SystemExit(f"the shipped recipe's seeds {missing[ship_name]} are not in the tables")
    if cand_name not in missing:
        bound = max(ship.falls_std, cand.falls_std)
        wins = bool(ship.falls_mean - cand.falls_mean > bound)
        verdict = (f"Mean falls per seed {cand.falls_mean:.2f} ({cand_name}) against {ship.falls_mean:.2f} "
                   f"(shipped recipe), shipped minus candidate {ship.falls_mean - cand.falls_mean:+.2f}, against "
                   f"the larger standard deviation {bound:.2f}: "
                   + (study["wins"] if wins else "the shipped recipe stays."))
    else:
        # Early stop: the missing seeds at best fall 0 times and the bound is at least the shipped std.
        scored = df[df.recipe == cand_name]
        best_mean = scored.falls_total.sum() / len(SEEDS)
        possible = bool(ship.falls_mean - best_mean > ship.falls_std)
        def seeds(xs):
            return ("seed " if len(xs) == 1 else "seeds ") + ", ".join(str(int(x)) for x in xs)

        verdict = (f"The candidate's {seeds(list(scored.seed))} scored "
                   f"({int(scored.falls_total.sum())} falls), {seeds(missing[cand_name])} "
                   f"not trained (the declared early stop). Even if those fell 0 times the mean falls per seed "
                   f"would be {best_mean:.2f}, shipped minus candidate {ship.falls_mean - best_mean:+.2f}, against a "
                   f"bound of at least the shipped recipe's standard deviation {ship.falls_std:.2f}: "
                   + ("the rule can still be met." if possible else
                      "the rule cannot be met, the direction is closed and the shipped recipe stays."))
    text = (study["intro"] + verdict + "\n\n" + summary.to_markdown(floatfmt=".3f") + "\n\n"
            + df.to_markdown(index=False, floatfmt=".4f") + "\n")
    print(text)
    if args.out:
        Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
