"""Choosing the shipped modulator of each reward among its training seeds, on validation tracks.

Every reward is trained with `SEEDS` on the same budget. Each seed is scored on
`mw_lib.music.training_music.validation_bank(N_STARTS)`: the five validation tempos (steady synthetic beats,
84-176 BPM, seeded apart from the training music), each from N_STARTS start phases spread evenly
over a beat period, so that starts near antiphase are scored too; neither Table I nor the real
music is used. One rule for every reward (`choose`): the smallest worst dt_max over all starts
(the robot's worst beat, rounded to 0.1 ms), ties broken by the mean omega_std. `ship_selection`
ships every seed as results/checkpoints/high_level_<reward>_s<seed>/ (notebook 07 reports their
spread) and copies the chosen one to high_level_<reward>/, the scores of every candidate in its
sidecar.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from mw_lib import REPO_ROOT

# Where the scores of the candidates are written (one JSON per reward and seed).
SCORES_DIR = REPO_ROOT / "runs" / "selection"
# Start phases per validation tempo (a start every 45 degrees of the beat period).
N_STARTS = 8
SEEDS = (1, 2, 3)
RULE = (f"smallest worst dt_max_s over the validation tracks (5 tempos x {N_STARTS} start phases, "
        "rounded to 0.1 ms), ties broken by the mean omega_std")


def score(folder, n_starts: int = N_STARTS, scores_dir=SCORES_DIR) -> dict:
    """Scores the modulator in `folder` on the validation tracks; writes
    <scores_dir>/<reward>_s<seed>.json and returns the scores."""
    from mw_lib.evaluation.rhythm import evaluate_bank
    from mw_lib.music.training_music import VALIDATION_SECONDS, validation_bank
    from mw_lib.policies.high_level import load_high_level
    from mw_lib.policies.registry import low_level_for

    folder = Path(folder)
    high = load_high_level(folder=folder)
    side = high.sidecar
    rows = evaluate_bank(high, low_level_for(high), validation_bank(n_starts), VALIDATION_SECONDS)
    result = summarize(rows)
    result.update({"reward": side["reward"], "seed": side["seed"], "folder": str(folder),
                   "per_track": per_track(rows)})
    scores_dir = Path(scores_dir)
    scores_dir.mkdir(parents=True, exist_ok=True)
    (scores_dir / f"{result['reward']}_s{result['seed']}.json").write_text(
        json.dumps(result, indent=1, default=float))
    return result


def per_track(rows) -> list[dict]:
    """Returns the per-track metrics kept with a candidate's scores."""
    return [{k: r[k] for k in ("track", "dt_max_s", "dt_mean_s", "omega_std", "fell")} for r in rows]


def summarize(rows) -> dict:
    """Returns the selection scores of one candidate from its per-track metrics."""
    return {"max_dt_max_s": float(max(r["dt_max_s"] for r in rows)),
            "mean_dt_mean_s": float(np.mean([r["dt_mean_s"] for r in rows])),
            "max_omega_std": float(max(r["omega_std"] for r in rows)),
            "mean_omega_std": float(np.mean([r["omega_std"] for r in rows])),
            "starts_over_0.05_s": int(sum(r["dt_max_s"] > 0.05 for r in rows)),
            "falls": int(sum(r["fell"] for r in rows))}


def choose(scores: dict) -> int:
    """Returns the seed chosen among `scores` {seed: summary} by RULE (a fall disqualifies)."""
    if not scores:
        raise ValueError("no candidates to choose from")
    return min(scores, key=lambda s: (scores[s]["falls"] > 0, round(scores[s]["max_dt_max_s"], 4),
                                      scores[s]["mean_omega_std"], s))


def _relative(path) -> str:
    """Returns `path` relative to the repository when it is inside it."""
    path = Path(path).resolve()
    return str(path.relative_to(REPO_ROOT)) if path.is_relative_to(REPO_ROOT) else str(path)


def load_scores(reward: str, seeds=SEEDS, scores_dir=SCORES_DIR) -> dict:
    """Returns {seed: scores} of `reward` from <scores_dir> (FileNotFoundError names a missing one)."""
    out = {}
    for seed in seeds:
        path = Path(scores_dir) / f"{reward}_s{seed}.json"
        if not path.exists():
            raise FileNotFoundError(f"{path} is missing: score the {reward} seed-{seed} run first "
                                    "(python tools/select_modulator.py --evaluate RUN)")
        out[seed] = json.loads(path.read_text())
    return out


def ship_selection(run_pattern: str, rewards=None, seeds=SEEDS, scores_dir=SCORES_DIR):
    """Ships every seed and the chosen one of each reward (runs at run_pattern.format(reward=,
    seed=)); returns the selection table as a DataFrame and writes it to results/tables/."""
    import pandas as pd

    from mw_lib.policies.high_level import HIGH_LEVEL_DIRS, seed_dir
    from mw_lib.tasks.phase_modulation import REWARDS
    from mw_lib.training.low_level import ship

    rows = []
    for reward in rewards or REWARDS:
        scores = load_scores(reward, seeds, scores_dir)
        chosen = choose(scores)
        summary = {s: {k: v for k, v in sc.items() if k not in ("per_track", "folder")}
                   for s, sc in scores.items()}
        for seed in seeds:
            ship(Path(run_pattern.format(reward=reward, seed=seed)), seed_dir(reward, seed))
        main = ship(Path(run_pattern.format(reward=reward, seed=chosen)), HIGH_LEVEL_DIRS[reward])
        sidecar = json.loads((main / "policy.json").read_text())
        sidecar["selection"] = {"rule": RULE, "chosen_seed": chosen,
                                "candidates": {str(s): v for s, v in summary.items()},
                                "command": f"python tools/select_modulator.py --ship '{run_pattern}'"
                                           + ("" if Path(scores_dir) == SCORES_DIR else
                                              f" --scores-dir {_relative(scores_dir)}")}
        (main / "policy.json").write_text(json.dumps(sidecar, indent=1, default=float))
        rows += [{"reward": reward, "seed": s, "chosen": s == chosen,
                  **{k: v for k, v in summary[s].items() if k not in ("reward", "seed")}} for s in seeds]
    table = pd.DataFrame(rows).round(4)
    out = REPO_ROOT / "results" / "tables"
    table.to_csv(out / "modulator_selection.csv", index=False)
    (out / "modulator_selection.md").write_text(table.to_markdown(index=False) + "\n")
    return table
