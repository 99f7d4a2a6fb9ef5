"""`python -m mw_lib train-beats [--variant offline|online] [--epochs N] [--out DIR] --json`: training
of the beat activation TCN on the generated MMA data (`mw_lib.music.train_beats.train`), then the
choice of its HMM decoder, timing offset and low-confidence threshold on the validation split
(`select_decoder`, written to hmm.json beside the weights). With one of --select-only, --choose,
--compare or --select-dance-fold, no training: only that choice on the validation split.

Every field of `mw_lib.music.train_beats.BeatTrainConfig` is a flag, with the dataclass's default
and docstring (`--diff-input`, `--no-diff-input` or `--diff-input true|false`, as the commands
recorded in the shipped sidecars spell it). Training writes weights.npz, config.json, sidecar.json
and hmm.json into --out, a scratch folder by default, and TensorBoard logs into --log-dir;
results/ only with --allow-results. --choose and --compare ship their winner to
results/checkpoints/beat_tracker/<variant> and write their tables under results/tables/ (that is
what they are for); --select-dance-fold writes results/tables/dance_fold_selection.{csv,md}. The
test set (the real-music set) is never read. The old entry point `python -m mw_lib.music.train_beats
...` runs this command (with --allow-results and its old default --out, the shipped folder).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mw_lib.commands._common import RepoPath

NAME = "train-beats"
HELP = ("train the beat activation TCN and choose its decoder on validation, or choose among "
        "trained models (mw_lib.music.train_beats)")
VARIANTS = ("offline", "online")
# `{variant}` in --out and --log-dir is replaced by --variant.
DEFAULT_OUT = RepoPath("scratch/train_beats/{variant}")
DEFAULT_LOG_DIR = RepoPath("runs/beat_tracker/{variant}")
MODEL_FILES = ("weights.npz", "config.json", "sidecar.json")
# Fields of BeatTrainConfig that must be at least 1.
POSITIVE_FIELDS = ("channels", "n_blocks", "kernel", "epochs", "batch_size", "seq_frames", "n_train",
                   "n_validation", "eval_every", "threads")


def name_and_folder(text: str) -> tuple[str, Path]:
    """A --compare item NAME=FOLDER (a usage error when it is not one)."""
    name, sep, folder = text.partition("=")
    if not sep or not name or not folder:
        raise argparse.ArgumentTypeError(f"expected NAME=FOLDER, got {text!r}")
    return name, Path(folder)


name_and_folder.__name__ = "NAME=FOLDER"


def add_arguments(parser):
    from mw_lib import RESULTS_DIR
    from mw_lib.commands._common import add_config_arguments, add_out_arguments, repo_relative
    from mw_lib.music.train_beats import BeatTrainConfig

    add_out_arguments(parser, DEFAULT_OUT, "the model ({variant} stands for --variant): "
                                           "weights.npz, config.json, sidecar.json, hmm.json "
                                           "(with --select-only: the model read, its hmm.json rewritten)")
    parser.add_argument("--log-dir", type=Path, default=DEFAULT_LOG_DIR, metavar="DIR",
                        help="TensorBoard folder of the training ({variant} is replaced by --variant; "
                             "the default is relative to the repository)")
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True,
                        help="show progress bars (on stderr) while training and choosing")
    mode = parser.add_argument_group(
        "instead of training (one at most; each chooses on the validation split, never the test set)")
    only = mode.add_mutually_exclusive_group()
    only.add_argument("--select-only", action="store_true",
                      help="choose the HMM, timing offset and threshold for the model in --out "
                           "(rewrites its hmm.json)")
    only.add_argument("--choose", nargs="+", default=None, type=Path, metavar="FOLDER",
                      help="choose among these trained candidate folders by validation F, ship the "
                           "winner to results/checkpoints/beat_tracker/<variant>, write "
                           "results/tables/beat_model_selection.{csv,md}, then choose its HMM and "
                           "threshold (unless it has its hmm.json)")
    only.add_argument("--compare", nargs="+", default=None, type=name_and_folder, metavar="NAME=FOLDER",
                      help="choose each candidate's decoder on validation, then the candidate with "
                           "the highest validation F; ship it to "
                           "results/checkpoints/beat_tracker/<variant> and write --table")
    only.add_argument("--ensemble", nargs="+", default=None, type=name_and_folder, metavar="NAME=FOLDER",
                      help="no training: write into --out the ensemble of these trained model folders "
                           "(the mean of their activations, mw_lib.music.activation."
                           "EnsembleActivationModel), then choose its HMM, threshold and level "
                           "chooser on validation as after training")
    only.add_argument("--fit-meter", action="store_true",
                      help="fit the metrical-level chooser (mw_lib.music.meter) of the model in --out "
                           "on the training split and keep it only if it raises the validation F; "
                           "writes meter.json there and its table (the shipped folder's: "
                           "results/tables/beat_meter_selection.{csv,md}; others: beside it)")
    only.add_argument("--select-dance-fold", action="store_true",
                      help="choose the dance's lowest stepping frequency (tempo.DANCE_FMIN_HZ) with "
                           "the shipped offline tracker; write results/tables/dance_fold_selection.{csv,md}")
    from mw_lib.music.meter_ablation import TRAINING_SUBSETS

    mode.add_argument("--meter-training", default="all", choices=list(TRAINING_SUBSETS), metavar="NAME",
                      help="with --fit-meter: the training subset the chooser is fit on ("
                           + "; ".join(f"{k}: {d}" for k, (_, d) in TRAINING_SUBSETS.items()) + ")")
    mode.add_argument("--mix-validation", type=int, default=0, metavar="N",
                      help="with --fit-meter: also score on the first N meter-mix validation tunes "
                           "(data/beat_training/dance_validation_mix.json; 0: the two sets the "
                           "shipped models were chosen on)")
    mode.add_argument("--keep-decoders", action="store_true",
                      help="with --compare: decode each candidate with the HMM its hmm.json holds "
                           "instead of choosing it again, when that choice was made on the same "
                           "validation sets (its validation_f_sets names them; refused otherwise)")
    mode.add_argument("--table", type=Path, metavar="PATH",
                      default=repo_relative(RESULTS_DIR / "tables" / "beat_recipe_selection.md"),
                      help="comparison table of --compare (.md, and .csv beside it; rows of other "
                           "variants kept; the default is relative to the repository)")
    add_config_arguments(parser, BeatTrainConfig(), dest="cfg", choices={"variant": VARIANTS},
                         bool_values=True)


def _with_variant(path: Path, variant: str) -> Path:
    """`path` with `{variant}` replaced (a RepoPath default stays one)."""
    text = str(path)
    return type(path)(text.replace("{variant}", variant)) if "{variant}" in text else path


def _check_model(folder: Path, what: str, variant: str, files=MODEL_FILES) -> Path:
    """Raises CheckpointError (naming `what`, the flag and its value) unless `folder` holds a
    trained model of `variant`."""
    import json

    from mw_lib.errors import CheckpointError

    folder = Path(folder)
    if not folder.is_dir():
        raise CheckpointError(f"{what}: {folder} is not a folder")
    if (folder / "ensemble.json").is_file():  # an ensemble: its members hold the weights
        files = tuple(f for f in files if f not in ("weights.npz", "config.json"))
    missing = [name for name in files if not (folder / name).is_file()]
    if missing:
        raise CheckpointError(f"{what}: {folder} holds no trained beat model "
                              f"(lacks {', '.join(missing)})")
    side = folder / "sidecar.json"
    if side.is_file():
        trained = json.loads(side.read_text()).get("variant")
        if trained not in (None, variant):
            raise CheckpointError(f"{what}: {folder} holds an {trained} model, not --variant {variant}")
    return folder


def run(args) -> dict:
    from mw_lib.commands._common import check_out_dir, config_from_args, repo_path, stdout_to_stderr
    from mw_lib.errors import MwError
    from mw_lib.music.train_beats import BeatTrainConfig

    cfg = config_from_args(args, BeatTrainConfig(), dest="cfg")
    bad = [f"--{name.replace('_', '-')} {getattr(cfg, name)}" for name in POSITIVE_FIELDS
           if getattr(cfg, name) < 1]
    if bad:
        raise MwError(f"must be at least 1: {', '.join(bad)}")
    if not 0.0 <= cfg.dropout < 1.0:
        raise MwError(f"--dropout must be in [0, 1), got {cfg.dropout}")
    if args.keep_decoders and not args.compare:
        raise MwError("--keep-decoders goes with --compare only")
    if (args.meter_training != "all" or args.mix_validation) and not args.fit_meter:
        raise MwError("--meter-training and --mix-validation go with --fit-meter only")
    if args.mix_validation < 0:
        raise MwError(f"--mix-validation must be at least 0, got {args.mix_validation}")
    with stdout_to_stderr():
        if args.select_dance_fold:
            return _select_dance_fold()
        if args.compare:
            return _compare(args, cfg, repo_path(args.table))
        if args.choose:
            return _choose(args, cfg)
        out = check_out_dir(_with_variant(args.out, cfg.variant), args.allow_results)
        if args.select_only:
            return _select_only(args, cfg, out)
        if args.ensemble:
            return _ensemble(args, cfg, out)
        if args.fit_meter:
            return _fit_meter(args, cfg, out)
        return _train(args, cfg, out, repo_path(_with_variant(args.log_dir, cfg.variant)))


def _select_dance_fold() -> dict:
    from mw_lib.music import beatdata
    from mw_lib.music.train_beats import DANCE_FOLD_TABLE, select_dance_fold

    res = select_dance_fold(beatdata.validation_examples(progress=False))
    return {"mode": "select-dance-fold", **res, "table": str(DANCE_FOLD_TABLE)}


def _compare(args, cfg, table: Path) -> dict:
    from mw_lib.errors import MwError
    from mw_lib.music.train_beats import CHECKPOINT_DIR, compare_and_ship

    folders = {}
    for name, folder in args.compare:
        if name in folders:
            raise MwError(f"--compare names {name!r} twice")
        folders[name] = _check_model(folder, f"--compare {name}={folder}", cfg.variant)
    if table.exists() and table.is_dir():
        raise MwError(f"--table {table} is a folder; give the path of the .md file")
    if args.keep_decoders:
        _check_decoders_chosen_on_validation(folders)
    res = compare_and_ship(folders, cfg.variant, table, rechoose_decoders=not args.keep_decoders)
    return {"mode": "compare", "variant": cfg.variant, "chosen": res["chosen"], "rows": res["rows"],
            "table": str(table), "shipped": str(CHECKPOINT_DIR / cfg.variant)}


def _check_decoders_chosen_on_validation(folders: dict) -> None:
    """--keep-decoders: every candidate's hmm.json was chosen on the validation sets that
    `beatdata.validation_examples` returns now (their names in its validation_f_sets)."""
    import json

    from mw_lib.errors import MwError
    from mw_lib.music.beatdata import DANCE_VALIDATION_SET, VALIDATION_SPLIT_SET

    want = {VALIDATION_SPLIT_SET, DANCE_VALIDATION_SET}
    for name, folder in folders.items():
        path = Path(folder) / "hmm.json"
        sets = set(json.loads(path.read_text()).get("validation_f_sets", {})) if path.is_file() else set()
        if sets != want:
            raise MwError(f"--keep-decoders: {name}'s {path} was not chosen on the validation sets "
                          f"{sorted(want)} (it names {sorted(sets) or 'none'}); leave --keep-decoders "
                          "out to choose its decoder again")


def _choose(args, cfg) -> dict:
    import json

    from mw_lib import RESULTS_DIR
    from mw_lib.errors import MwError
    from mw_lib.music import beatdata
    from mw_lib.music.activation import ActivationModel
    from mw_lib.music.train_beats import CHECKPOINT_DIR, select_decoder, select_model

    candidates = {}
    for folder in args.choose:
        folder = _check_model(folder, f"--choose {folder}", cfg.variant)
        if folder.name in candidates:
            raise MwError(f"--choose has two candidates named {folder.name!r} (folder names)")
        candidates[folder.name] = folder
    table = RESULTS_DIR / "tables" / "beat_model_selection.md"
    res = select_model(candidates, cfg.variant, table)
    out = CHECKPOINT_DIR / cfg.variant
    if (out / "hmm.json").exists():  # chosen for this very model when it was trained
        rec = json.loads((out / "hmm.json").read_text())
    else:
        rec = select_decoder(ActivationModel.load(out),
                             beatdata.validation_examples(cfg.n_validation, cfg.n_dance_validation,
                                                          progress=False),
                             cfg.variant, out, progress=args.progress)
    return {"mode": "choose", "variant": cfg.variant, "chosen": res["chosen"], "rows": res["rows"],
            "table": str(table), "shipped": str(out), "hmm": rec["hmm"],
            "validation_f": rec["validation_f"], "low_confidence": rec["low_confidence"]}


def _select_only(args, cfg, out: Path) -> dict:
    from mw_lib.music import beatdata
    from mw_lib.music.activation import ActivationModel
    from mw_lib.music.train_beats import select_decoder

    _check_model(out, f"--select-only --out {out}", cfg.variant, files=MODEL_FILES[:2])
    model = ActivationModel.load(out)
    rec = select_decoder(model, beatdata.validation_examples(cfg.n_validation, cfg.n_dance_validation,
                                                             progress=args.progress),
                         cfg.variant, out, progress=args.progress)
    return {"mode": "select-only", "variant": cfg.variant, "out": str(out),
            "hmm_file": str(out / "hmm.json"), "hmm": rec["hmm"], "validation_f": rec["validation_f"],
            "low_confidence": rec["low_confidence"]}


def _ensemble(args, cfg, out: Path) -> dict:
    from mw_lib.errors import MwError
    from mw_lib.music import beatdata
    from mw_lib.music.train_beats import build_ensemble, fit_meter, select_decoder

    members = {}
    for name, folder in args.ensemble:
        if name in members:
            raise MwError(f"--ensemble names {name!r} twice")
        folder = _check_model(folder, f"--ensemble {name}={folder}", cfg.variant)
        if folder.resolve() == out.resolve():
            raise MwError(f"--ensemble {name}={folder} is --out itself; the members' folders stay as "
                          "they are")
        members[name] = folder
    if len(members) < 2:
        raise MwError(f"--ensemble needs at least two NAME=FOLDER members, got {len(members)}")
    model = build_ensemble(members, cfg.variant, out)
    val = beatdata.validation_examples(cfg.n_validation, cfg.n_dance_validation, progress=False)
    rec = select_decoder(model, val, cfg.variant, out, progress=args.progress)
    meter = fit_meter(out, cfg.variant, beatdata.build_split("train", cfg.n_train, progress=False),
                      val, out / "meter_selection.md", progress=args.progress)
    return {"mode": "ensemble", "variant": cfg.variant, "out": str(out),
            "members": {n: str(f) for n, f in members.items()}, "sidecar": str(out / "sidecar.json"),
            "hmm_file": str(out / "hmm.json"), "hmm": rec["hmm"], "hmm_validation_f": rec["validation_f"],
            "low_confidence": rec["low_confidence"], "meter": meter["chosen"],
            "meter_file": meter["meter_file"]}


def _fit_meter(args, cfg, out: Path) -> dict:
    from mw_lib.errors import CheckpointError
    from mw_lib.music import beatdata
    from mw_lib.music.train_beats import CHECKPOINT_DIR, METER_TABLE, fit_meter

    _check_model(out, f"--fit-meter --out {out}", cfg.variant)
    if not (out / "hmm.json").is_file():
        raise CheckpointError(f"--fit-meter --out {out}: the model has no hmm.json (its decoder "
                               "is chosen first: --select-only)")
    # The shipped folder's table goes to results/tables/, any other folder's beside it.
    shipped = out.resolve() == (CHECKPOINT_DIR / cfg.variant).resolve()
    table = METER_TABLE if shipped else out / "meter_selection.md"
    res = fit_meter(out, cfg.variant, beatdata.build_split("train", cfg.n_train, progress=False),
                    beatdata.validation_examples(cfg.n_validation, cfg.n_dance_validation,
                                                 progress=False, n_mix=args.mix_validation),
                    table, progress=args.progress, training_subset=args.meter_training)
    return {"mode": "fit-meter", "variant": cfg.variant, "out": str(out), **res, "table": str(table)}


def _train(args, cfg, out: Path, log_dir: Path) -> dict:
    from mw_lib.music import beatdata
    from mw_lib.music.train_beats import fit_meter, select_decoder, train

    model = train(cfg, out, log_dir=log_dir, progress=args.progress)
    val = beatdata.validation_examples(cfg.n_validation, cfg.n_dance_validation, progress=False)
    rec = select_decoder(model, val, cfg.variant, out, progress=args.progress)
    # The metrical-level chooser of the new model (its table beside the folder, not results/).
    meter = fit_meter(out, cfg.variant, beatdata.build_split("train", cfg.n_train, progress=False),
                      val, out / "meter_selection.md", progress=args.progress)
    side = model.sidecar
    return {"mode": "train", "variant": cfg.variant, "out": str(out),
            "weights": str(out / "weights.npz"), "sidecar": str(out / "sidecar.json"),
            "hmm_file": str(out / "hmm.json"), "log_dir": str(log_dir),
            "validation_f": side["validation_f"], "chosen_epoch": side["chosen_epoch"],
            "wall_clock_s": side["wall_clock_s"], "frames_per_s": side["frames_per_s"],
            "n_parameters": side["n_parameters"], "seed": side["seed"],
            "git_commit": side["git_commit"], "hmm": rec["hmm"],
            "hmm_validation_f": rec["validation_f"], "low_confidence": rec["low_confidence"],
            "meter": meter["chosen"], "meter_file": meter["meter_file"]}
