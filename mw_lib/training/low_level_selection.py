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


# Validation frequency sets a selection can score on (`--validation-freqs`): the standard six,
# or those plus 1.4 and 1.6 Hz, where the slow-gait diagnosis found the extra RF touchdown.
def validation_freq_sets() -> dict:
    from mw_lib.training.low_level import VALIDATION_FREQS_HZ, VALIDATION_FREQS_SLOW_BAND_HZ

    return {"standard": VALIDATION_FREQS_HZ, "slow-band": VALIDATION_FREQS_SLOW_BAND_HZ}


def score_candidate(folder, grf: str, episodes: int = EPISODES, seconds: float = SECONDS, sets=SETS,
                    progress: bool = False, freqs_hz=None) -> dict:
    """Validation metrics of one policy folder (G source `grf`: 'sim', 'predicted', 'constant';
    freqs_hz: the validation frequencies, `low_level.VALIDATION_FREQS_HZ` unless given)."""
    from mw_lib.evaluation import robustness as rb
    from mw_lib.policies.low_level import LowLevelPolicy
    from mw_lib.policies.registry import attach_grf_estimator
    from mw_lib.training.low_level import validation_score

    policy = LowLevelPolicy.load(Path(folder))
    attach_grf_estimator(policy, Path(folder), required=grf == "predicted")
    freq = validation_score(policy) if freqs_hz is None else validation_score(policy, freqs_hz=tuple(freqs_hz))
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
    name, folder, grf, episodes, seconds, sets, freqs_hz = job
    return {"candidate": name, **score_candidate(folder, grf, episodes, seconds, sets, freqs_hz=freqs_hz)}


def compare_candidates(candidates: dict, grf: str, table_path=None, episodes: int = EPISODES,
                       seconds: float = SECONDS, sets=SETS, progress: bool = True,
                       workers: int = 1, freqs_hz=None, scores_dir=None) -> dict:
    """Scores {name: folder} (in `workers` processes) and chooses; writes the table (csv + md)
    when table_path is given. The scores do not depend on `workers` (each episode's world and
    command come from the validation seed). freqs_hz: the validation frequencies
    (`low_level.VALIDATION_FREQS_HZ` unless given). scores_dir: a folder that keeps each
    candidate's row (one JSON per candidate, with the protocol it was scored by); a candidate
    already scored there by the same protocol and folder is read, not scored again (candidates
    trained at different times, chosen together)."""
    from tqdm.auto import tqdm

    freqs = None if freqs_hz is None else tuple(freqs_hz)
    protocol = {"grf": grf, "episodes": episodes, "seconds": seconds, "sets": list(sets),
                "validation_freqs_hz": None if freqs is None else list(freqs)}
    kept = {}
    if scores_dir is not None:
        scores_dir = Path(scores_dir)
        scores_dir.mkdir(parents=True, exist_ok=True)
        for name, folder in candidates.items():
            path = _score_path(scores_dir, name)
            if path.exists():
                rec = json.loads(path.read_text())
                if rec["protocol"] == protocol and rec["row"]["folder"] == str(folder):
                    kept[name] = rec["row"]
    jobs = [(name, str(folder), grf, episodes, seconds, tuple(sets), freqs)
            for name, folder in candidates.items() if name not in kept]
    desc = f"low-level candidates ({grf})"
    if workers <= 1:
        new = [_score_job(j) for j in tqdm(jobs, desc=desc, disable=not progress)]
    else:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=workers) as pool:
            new = list(tqdm(pool.map(_score_job, jobs), total=len(jobs), desc=desc, disable=not progress))
    if scores_dir is not None:
        for row in new:
            _score_path(scores_dir, row["candidate"]).write_text(
                json.dumps({"protocol": protocol, "row": row}, indent=1, default=float))
    scored = {r["candidate"]: r for r in new} | kept
    rows = [scored[name] for name in candidates]
    return selection_from_rows(rows, grf, table_path, episodes, seconds, sets, freqs)


def _score_path(scores_dir: Path, name: str) -> Path:
    return scores_dir / ("".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in name) + ".json")


def selection_from_rows(rows: list, grf: str, table_path=None, episodes: int = EPISODES,
                        seconds: float = SECONDS, sets=SETS, freqs_hz=None) -> dict:
    """Chooses among scored candidate rows (`score_candidate` plus 'candidate': scored in one
    call of `compare_candidates`, or one by one with the same episodes, seconds, sets and
    frequencies) and writes the table (csv + md) when table_path is given."""
    import pandas as pd

    from mw_lib.training.low_level import VALIDATION_FREQS_HZ

    freqs = VALIDATION_FREQS_HZ if freqs_hz is None else tuple(freqs_hz)
    rows = [dict(r) for r in rows]
    best = choose(rows)
    for r in rows:
        r["chosen"] = r is best
    if table_path is not None:
        from mw_lib.evaluation.robustness import VALIDATION_SEED

        table = pd.DataFrame(rows)
        table_path = Path(table_path)
        table_path.parent.mkdir(parents=True, exist_ok=True)
        table.to_csv(table_path.with_suffix(".csv"), index=False)
        head = (f"Low-level candidates ({grf} G) on validation data only: the validation frequencies "
                f"{list(freqs)} Hz (12 s each) and {episodes} randomized {seconds:g}-s episodes per "
                f"set {list(sets)} drawn with the validation seed {VALIDATION_SEED} "
                f"(`mw_lib.training.low_level_selection`). Rule: {RULE}.\n\n")
        table_path.write_text(head + table.drop(columns=["folder"]).to_markdown(index=False, floatfmt=".4f") + "\n")
    return {"chosen": best["candidate"], "rows": rows, "validation_freqs_hz": list(freqs)}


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
        "validation_freqs_hz": selection.get("validation_freqs_hz"),
        "candidates": [{k: v for k, v in r.items()} for r in selection["rows"]]}
    (dest / "policy.json").write_text(json.dumps(sidecar, indent=2, default=float))
    return dest


# -- probes: recipe changes scored on validation frequencies only ---------------------------------
# Columns of `probe_rows` before the per-frequency deviations.
PROBE_COLUMNS = ("probe", "changes", "seed", "best_checkpoint", "env_steps", "score",
                 "max_abs_deviation_hz", "falls", "speed_min_mps", "n_checkpoints")


def recipe_changes(sidecar: dict) -> str:
    """The flags of a run's recorded command that change the recipe: every one but --out, --seed,
    the thread counts, the progress bar (those do not change what is learned) and --total-steps
    8000000 (the recipe's budget); '' for none."""
    import shlex

    words = shlex.split(sidecar["command"].split("  #")[0])
    # After the entry point (`python -m mw_lib train-low`, or an older module's).
    words = words[next((i for i, w in enumerate(words) if w.startswith("--")), len(words)):]
    if "--total-steps" in words and words[words.index("--total-steps") + 1] == "8000000":
        del words[words.index("--total-steps"):words.index("--total-steps") + 2]
    skip = {"--out": 1, "--seed": 1, "--n-threads": 1, "--torch-threads": 1, "--no-progress-bar": 0}
    kept, i = [], 0
    while i < len(words):
        if words[i] in skip:
            i += 1 + skip[words[i]]
            continue
        kept.append(words[i])
        i += 1
    return " ".join(kept)


def probe_rows(runs: dict, freqs_hz=None, progress: bool = True) -> list:
    """Scores every checkpoint (and the final policy) of each run {probe name: run folder} at the
    validation frequencies `freqs_hz` (default `low_level.VALIDATION_FREQS_SLOW_BAND_HZ`) and
    returns one row per run, its best checkpoint by `low_level.validation_score`'s score: the
    PROBE_COLUMNS and 'dev_<f>' (mean deviation, Hz) per frequency. Validation data only."""
    from tqdm.auto import tqdm

    from mw_lib.policies.low_level import task_config_from_dict
    from mw_lib.training import low_level as ll

    freqs_hz = ll.VALIDATION_FREQS_SLOW_BAND_HZ if freqs_hz is None else tuple(freqs_hz)
    out = []
    for name, run in tqdm(runs.items(), desc="probes", disable=not progress):
        sidecar = json.loads((Path(run) / "policy.json").read_text())
        scored = ll.select_checkpoint(run, task_config_from_dict(sidecar["task_config"]), freqs_hz=freqs_hz)
        best = scored[0]
        out.append({"probe": name, "changes": recipe_changes(sidecar), "seed": int(sidecar["seed"]),
                    "best_checkpoint": Path(best["folder"]).name if best["folder"] != str(run) else "final",
                    "env_steps": int(best["env_steps"]), "score": float(best["score"]),
                    "max_abs_deviation_hz": float(best["max_abs_deviation_hz"]),
                    "falls": int(best["falls"]),
                    "speed_min_mps": float(min(r["speed_mps"] for r in best["per_freq"])),
                    "n_checkpoints": len(scored),
                    **{f"dev_{r['freq_hz_cmd']:g}": float(r["deviation_mean_hz"]) for r in best["per_freq"]}})
    return out
