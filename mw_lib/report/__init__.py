"""The reproduction report: every paper figure and table beside ours, with a verdict decided by code.

`build_report(inputs_root, own_root, out_path)` reads the files the notebooks wrote under
`inputs_root` (results/: tables/, metrics/, figures/) and notebook 09's own figures and metrics
under `own_root` (results/ in a full run, a scratch folder in a smoke run), and writes one
Markdown page. Every number in it is read from those files; the only numbers typed in are the
paper's claims (`mw_lib.paper.PAPER`, each with where the paper states it) and the thresholds that
turn a comparison into a verdict (`mw_lib.report.thresholds`, each with its reason).

**Modules**, in the order of the report's stages (every public name is re-exported here, so
`from mw_lib.report import X` works for all of them):

- `verdicts`: the verdict levels (VERDICTS, SEVERITY, MARKS), Setup, Verdict, worst(), Section,
  MissingInputError;
- `thresholds`: the thresholds that turn comparisons into verdicts, each with its reason;
- `inputs`: Inputs (reads the input files, remembers each one) and the setup labels read from the
  shipped sidecars (seeds_text, modulator_arm, low_level_label, modulator_label);
- `markdown`: fmt, md_table;
- `sections_low_level`: Fig. 2, Fig. 4, Fig. 5, 6, 7 (the low level, freq_verdict) and section
  III-C (the GRF estimator, the initial phases);
- `sections_table1`: Table I (paper arm, ours arm; table1_cells, table1_claims) and Fig. 8;
- `sections_controller`: the real-time loop (section IV-C) and notebook 09's Fig. 1, 9, 3;
- `sections_beyond`: what we measured beyond the paper (no verdicts);
- `readme_numbers`: README.md's numbers that come from sidecars and executed notebooks, written
  from them (README_MARKER, README_QUANTITIES, fill_readme, stale_readme_numbers; the tool
  tools/sync_readme_numbers.py);
- `build`: the sections in report order (collect_sections), the page (render_markdown),
  build_report.

**Verdicts.** Each claim of the paper gets a `Verdict(level, reason, setup)`. The levels:

- `reproduced`: a claim of the paper, a number it gives or a behaviour it states, was tested on
  ours and holds by the stated criterion;
- `close`: it holds by the looser criterion given beside it;
- `not reproduced`: it was tested and holds by neither;
- `not tested`: the claim was not tested under the setup it is about (Table I's claims when the
  paper arm, `mw_lib.training.high_level.arm_configs('paper')`, has no results in
  `tables/table1_arms.csv`); the reason says what is missing;
- `illustration`: a diagram or figure with no claim to test (Fig. 2, 3, 4): the reason says what
  ours shows, and nothing is claimed reproduced.

A section's verdict is the worst of its claims' verdicts, in the order reproduced < close < not
tested < not reproduced; illustrations do not count unless a section has nothing else (then it is
an illustration), so an illustration never masks a failure.

**Setups.** Every verdict names its deciding setup (`Setup`: the arm or model, the data, the
seeds), shown beside it; a verdict whose setup names no data is refused (ValueError). The models
and seeds are read from the shipped sidecars (`checkpoints/*/policy.json`) and the tables.

**Table I's two arms.** `tables/table1_arms.csv` (columns arm, reward, seed, track, dt_max_s,
dt_mean_s, beat_f_measure, omega_std, fell) holds seeds of both arms: `paper` (the paper's setup,
nothing added) and `ours` (this project's additions). The Table I section's verdicts come from the
paper arm's means over seeds; the ours arm gets its own section, labelled as our improvement
(from that file, or from the shipped modulators of `tables/table1_rhythm_sync.csv` without it).

**Missing inputs.** Every input a section reads is required: a missing file raises
`MissingInputError` naming it, so a report can never carry a stale or invented number. A few
inputs are optional, because their absence is a documented state rather than a failure:
`tables/table1_arms.csv` (the two arms' seeds; without it Table I is `not tested` under the paper's
setup), `tables/rhythm_seeds.csv` (notebook 07 writes it only when extra training seeds are
shipped), `tables/frequency_tracking_plain.csv` (the plain-PPO low-level ablation, written by
notebook 04 only when that checkpoint is shipped), `tables/modulator_selection.csv` and
`tables/table1_start_phases.csv`; the report then says so in their place or leaves that table out.
`build_report(..., allow_missing=True)` instead replaces a section whose inputs are missing with a
visible "not available: <file> missing" line (for drafts; the notebook's default is False).

**Regenerating** the committed page: `python -m mw_lib report --committed` (the same call as
notebook 09: `build_report(RESULTS_DIR, RESULTS_DIR, RESULTS_DIR / "REPORT.md")`);
tests/test_report.py checks that it reproduces the committed page apart from its "Generated" line.
"""

from __future__ import annotations

from mw_lib.conventions import REWARDS
from mw_lib.paper import PAPER
from mw_lib.report.build import (EXTRA_SECTIONS, GENERATED_PREFIX, SECTIONS, build_report,
                                 collect_sections, render_markdown)
from mw_lib.report.inputs import (ARMS_FILE, TABLE1_DATA, Inputs, low_level_label, modulator_arm,
                                  modulator_label, seeds_text)
from mw_lib.report.markdown import fmt, md_table
from mw_lib.report.readme_numbers import (EXECUTED_ROOT, README_MARKER, README_QUANTITIES, SIDECAR_ROOT,
                                          fill_readme, notebook_minutes, readme_value_of,
                                          stale_readme_numbers)
from mw_lib.report.sections_beyond import section_beyond
from mw_lib.report.sections_controller import section_own_figures, section_realtime
from mw_lib.report.sections_low_level import (freq_verdict, paper_freqs_data, section_fig2, section_fig4,
                                              section_fig5, section_fig6, section_fig7, section_grf)
from mw_lib.report.sections_table1 import (T1_METRICS, T1_TRACKS, section_fig8, section_table1,
                                           table1_cells, table1_claims, table1_seed_table)
from mw_lib.report.thresholds import (ABLATION_OMEGA_FACTOR, ABLATION_OMEGA_REL_TOL, BASE_HEIGHT_RHO,
                                      BEAT_F_CLOSE, BEAT_F_REPRODUCED, CONSTANT_G_FREQ_TOL_HZ,
                                      DEADLINE_MISS_SHARE_MAX, DISTINCT_GAIT_RATIO, DT_MAX_CLOSE_S,
                                      DT_MAX_TOL_S, FIG8_F_CLOSE, FIG8_F_REPRODUCED, FIG9_SHARE_CLOSE,
                                      FIG9_SHARE_REPRODUCED, FREQ_CLOSE_FACTOR, OMEGA_STD_CLOSE,
                                      OMEGA_STD_TOL, RANK_DT_TOL_S, REAL_TIME_FACTOR_MIN,
                                      STAND_ERROR_RAD)
from mw_lib.report.verdicts import (MARKS, NO_DATA, SEVERITY, VERDICTS, MissingInputError, Section,
                                    Setup, Verdict, worst)

__all__ = [
    # the paper's claims and rewards (from mw_lib.paper, mw_lib.conventions)
    "PAPER", "REWARDS",
    # verdicts
    "VERDICTS", "SEVERITY", "MARKS", "NO_DATA", "Setup", "Verdict", "worst", "Section", "MissingInputError",
    # thresholds
    "FREQ_CLOSE_FACTOR", "BASE_HEIGHT_RHO", "DISTINCT_GAIT_RATIO", "DT_MAX_TOL_S", "DT_MAX_CLOSE_S",
    "OMEGA_STD_TOL", "OMEGA_STD_CLOSE", "RANK_DT_TOL_S", "ABLATION_OMEGA_REL_TOL", "ABLATION_OMEGA_FACTOR",
    "FIG8_F_REPRODUCED", "FIG8_F_CLOSE", "FIG9_SHARE_REPRODUCED", "FIG9_SHARE_CLOSE", "REAL_TIME_FACTOR_MIN",
    "DEADLINE_MISS_SHARE_MAX", "BEAT_F_REPRODUCED", "BEAT_F_CLOSE", "STAND_ERROR_RAD", "CONSTANT_G_FREQ_TOL_HZ",
    # inputs and setup labels
    "Inputs", "TABLE1_DATA", "ARMS_FILE", "seeds_text", "modulator_arm", "low_level_label", "modulator_label",
    # Markdown
    "fmt", "md_table",
    # sections
    "section_fig2", "section_fig4", "paper_freqs_data", "section_fig5", "freq_verdict", "section_fig6",
    "section_fig7", "section_grf", "T1_METRICS", "T1_TRACKS", "table1_cells", "table1_seed_table",
    "table1_claims", "section_table1", "section_fig8", "section_realtime", "section_own_figures",
    "section_beyond",
    # README.md's numbers from sidecars and executed notebooks
    "SIDECAR_ROOT", "EXECUTED_ROOT", "README_MARKER", "README_QUANTITIES", "notebook_minutes",
    "readme_value_of", "fill_readme", "stale_readme_numbers",
    # the page
    "SECTIONS", "EXTRA_SECTIONS", "collect_sections", "GENERATED_PREFIX", "render_markdown", "build_report",
]
