"""Choosing a shipped low-level policy among candidates, on validation data only.

`compare_candidates({name: folder})` scores each candidate policy on

- the validation frequencies (`low_level.VALIDATION_FREQS_HZ`, between the paper's six test ones;
  `low_level.validation_score`: worst |mean deviation|, falls, speed error), and
- randomized worlds drawn with the validation seed (`robustness.VALIDATION_SEED`, never the test
  seed), in the sets `SETS` (`mw_lib.evaluation.robustness`),

and `choose` picks by the rule `RULE`. `ship_candidate` copies the chosen folder to the shipped
location with a `selection` record (candidates, data, rule) added to its sidecar. The test
evaluation (the six paper frequencies, settling, the test draws) runs afterwards, once, in
notebooks 04 and 05.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

# Rough ground joined the sets when a rough-ground fine-tune became a candidate (issue 18); the
# older tables (low_level_selection_sim.md, _predicted.md) were scored on the first three.
SETS = ("train", "wide", "slope", "rough")
EPISODES = 40
SECONDS = 20.0
RULE = ("fewest falls (validation frequencies + randomized validation draws), then the smallest "
        "worst |mean deviation| at the validation frequencies, then the smallest median |deviation| "
        "in the randomized worlds")


def score_candidate(folder, grf: str, episodes: int = EPISODES, seconds: float = SECONDS, sets=SETS,
                    progress: bool = False) -> dict:
    """Validation metrics of one policy folder (G source `grf`: 'sim', 'predicted', 'constant')."""
    from mw_lib.evaluation import robustness as rb
    from mw_lib.policies.low_level import LowLevelPolicy
    from mw_lib.policies.registry import attach_grf_estimator
    from mw_lib.training.low_level import validation_score

    policy = LowLevelPolicy.load(Path(folder))
    attach_grf_estimator(policy, Path(folder), required=grf == "predicted")
    freq = validation_score(policy)
    row = {"folder": str(folder), "grf": grf, "val_freq_falls": int(freq["falls"]),
           "val_freq_max_abs_deviation_hz": float(freq["max_abs_deviation_hz"]),
           "val_freq_speed_error_sum_mps": float(freq["speed_error_sum_mps"])}
    falls, medians = row["val_freq_falls"], []
    for name in sets:
        table = rb.robustness_episodes(policy, rb.randomization_set(name, policy), episodes, seconds=seconds,
                                       seed=rb.VALIDATION_SEED, progress=progress)
        s = rb.summarize(table)
        row[f"{name}_falls"] = s["falls"]
        row[f"{name}_deviation_abs_median_hz"] = s["deviation_abs_median_hz"]
        falls += s["falls"]
        medians.append(s["deviation_abs_median_hz"])
    row["falls_total"] = falls
    row["randomized_deviation_abs_median_hz"] = float(sum(medians) / len(medians))
    return row


def choose(rows: list) -> dict:
    """The best row by `RULE`."""
    return min(rows, key=lambda r: (r["falls_total"], round(r["val_freq_max_abs_deviation_hz"], 4),
                                    r["randomized_deviation_abs_median_hz"]))


def _score_job(job) -> dict:
    """Worker: one candidate's row (torch on one thread, so that workers share the cores)."""
    import torch

    torch.set_num_threads(1)
    name, folder, grf, episodes, seconds, sets = job
    return {"candidate": name, **score_candidate(folder, grf, episodes, seconds, sets)}


def compare_candidates(candidates: dict, grf: str, table_path=None, episodes: int = EPISODES,
                       seconds: float = SECONDS, sets=SETS, progress: bool = True,
                       workers: int = 1) -> dict:
    """Scores {name: folder} (in `workers` processes) and chooses; writes the table (csv + md)
    when table_path is given. The scores do not depend on `workers` (each episode's world and
    command come from the validation seed)."""
    import pandas as pd
    from tqdm.auto import tqdm

    jobs = [(name, str(folder), grf, episodes, seconds, tuple(sets)) for name, folder in candidates.items()]
    desc = f"low-level candidates ({grf})"
    if workers <= 1:
        rows = [_score_job(j) for j in tqdm(jobs, desc=desc, disable=not progress)]
    else:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=workers) as pool:
            rows = list(tqdm(pool.map(_score_job, jobs), total=len(jobs), desc=desc, disable=not progress))
    best = choose(rows)
    for r in rows:
        r["chosen"] = r is best
    if table_path is not None:
        from mw_lib.evaluation.robustness import VALIDATION_SEED
        from mw_lib.training.low_level import VALIDATION_FREQS_HZ

        table = pd.DataFrame(rows)
        table_path = Path(table_path)
        table_path.parent.mkdir(parents=True, exist_ok=True)
        table.to_csv(table_path.with_suffix(".csv"), index=False)
        head = (f"Low-level candidates ({grf} G) on validation data only: the validation frequencies "
                f"{list(VALIDATION_FREQS_HZ)} Hz (12 s each) and {episodes} randomized {seconds:g}-s episodes per "
                f"set {list(sets)} drawn with the validation seed {VALIDATION_SEED} "
                f"(`mw_lib.training.low_level_selection`). Rule: {RULE}.\n\n")
        table_path.write_text(head + table.drop(columns=["folder"]).to_markdown(index=False, floatfmt=".4f") + "\n")
    return {"chosen": best["candidate"], "rows": rows}


def ship_candidate(folder, dest, selection: dict, table: str) -> Path:
    """Copies a candidate's files into `dest` (replacing what is there) and adds the selection
    record to its policy.json."""
    folder, dest = Path(folder), Path(dest)
    if folder.resolve() == dest.resolve():
        raise ValueError("the chosen candidate is already the shipped folder")
    if dest.exists():
        shutil.rmtree(dest)
    dest.mkdir(parents=True)
    for f in folder.iterdir():
        if f.is_file():
            shutil.copy2(f, dest / f.name)
    sidecar = json.loads((dest / "policy.json").read_text())
    sidecar["shipped_selection"] = {
        "rule": RULE, "table": table, "chosen": selection["chosen"],
        "data": "validation frequencies and randomized validation draws (never the six test frequencies "
                "or the test seed)",
        "candidates": [{k: v for k, v in r.items()} for r in selection["rows"]]}
    (dest / "policy.json").write_text(json.dumps(sidecar, indent=2, default=float))
    return dest
