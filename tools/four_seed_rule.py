"""The four-seed rule of docs/protocols.md (issue 18) on the scored tables: the hard-ground recipe
against the shipped one over fine-tune seeds 3-6. Seeds 3 and 4 are read from the hard-ground
comparison's table, seeds 5 and 6 from the four-seed table; prints each recipe's falls per seed,
their mean and sample standard deviation, the tracking beside them, and the verdict (the candidate
ships only when its mean falls is lower by more than the larger standard deviation). Writes --out
(.md) when given.

    python tools/four_seed_rule.py [--out results/tables/low_level_four_seed_rule.md]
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
# Each recipe's rows by candidate name in those tables.
RECIPES = {
    "shipped recipe": {3: "rough frozen full fine-tune of seed 3 (shipped)", 4: "the same recipe, fine-tune seed 4",
                       5: "the shipped recipe, fine-tune seed 5", 6: "the shipped recipe, fine-tune seed 6"},
    "hard ground": {s: f"hard ground (bumps 2-6 cm), fine-tune seed {s}" for s in (3, 4, 5, 6)},
}
COLUMNS = ("falls_total", "rough_falls", "val_freq_max_abs_deviation_hz", "randomized_deviation_abs_median_hz")


def main(argv=None) -> int:
    import pandas as pd

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None)
    args = parser.parse_args(argv)
    rows = pd.concat([pd.read_csv(SEEDS_3_4), pd.read_csv(SEEDS_5_6)]).set_index("candidate")
    out, stats = [], {}
    for recipe, names in RECIPES.items():
        for seed, name in names.items():
            out.append({"recipe": recipe, "seed": seed, **{c: rows.loc[name, c] for c in COLUMNS}})
    df = pd.DataFrame(out)
    summary = df.groupby("recipe", sort=False).agg(
        falls_per_seed=("falls_total", lambda x: " / ".join(str(int(v)) for v in x)),
        falls_mean=("falls_total", "mean"), falls_std=("falls_total", "std"),
        rough_falls_total=("rough_falls", "sum"),
        worst_val_freq_deviation_hz_mean=("val_freq_max_abs_deviation_hz", "mean"),
        randomized_median_deviation_hz_mean=("randomized_deviation_abs_median_hz", "mean"))
    ship, cand = summary.loc["shipped recipe"], summary.loc["hard ground"]
    bound = max(ship.falls_std, cand.falls_std)
    wins = bool(ship.falls_mean - cand.falls_mean > bound)
    verdict = (f"Mean falls per seed {cand.falls_mean:.2f} (hard ground) against {ship.falls_mean:.2f} "
               f"(shipped recipe), shipped minus candidate {ship.falls_mean - cand.falls_mean:+.2f}, against "
               f"the larger standard deviation {bound:.2f}: "
               + ("the hard-ground recipe replaces the shipped one." if wins else "the shipped recipe stays."))
    text = ("The four-seed rule (docs/protocols.md, declared in a8ccb8a before seeds 5 and 6 were "
            "trained): fine-tune seeds 3-6 of each recipe scored by the 100-episode rule on validation "
            "data only (seeds 3 and 4: `low_level_selection_predicted_100ep_hard_ground.md`; 5 and 6: "
            "`low_level_selection_predicted_100ep_four_seed.md`). `python tools/four_seed_rule.py`. "
            + verdict + "\n\n" + summary.to_markdown(floatfmt=".3f") + "\n\n"
            + df.to_markdown(index=False, floatfmt=".4f") + "\n")
    print(text)
    if args.out:
        Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
