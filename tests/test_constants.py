"""One home for each shared constant: the paper's numbers (mw_lib.paper) and the conventions
(mw_lib.conventions); every other module refers to the same objects."""

import numpy as np

from mw_lib import conventions, paper


def test_conventions_have_one_home():
    from mw_lib.music import features
    from mw_lib.tasks import phase_modulation as pm
    from mw_lib.tasks import rewards

    assert conventions.BEAT_PHASE == 1.5 * np.pi
    assert rewards.BEAT_PHASE is conventions.BEAT_PHASE and features.BEAT_PHASE is conventions.BEAT_PHASE
    assert pm.REWARDS is conventions.REWARDS and pm.RF == conventions.MUSIC_LEG == 0


def test_the_papers_numbers_have_one_home():
    from mw_lib import report
    from mw_lib.evaluation import frequency_tracking as ft
    from mw_lib.music import standins
    from mw_lib.tasks import phase_modulation as pm

    assert report.PAPER is paper.PAPER and report.REWARDS is conventions.REWARDS
    assert ft.PAPER_FREQS_HZ is paper.TEST_FREQS_HZ and ft.PAPER_VX_MPS == paper.TEST_VX_MPS == pm.VX_MPS
    assert standins.PAPER_TEMPOS is paper.TABLE1_BPM
    assert set(paper.TABLE1) == {(t, r) for t in paper.TABLE1_BPM for r in conventions.REWARDS}
    assert paper.TABLE1_IDS == tuple(paper.TABLE1_BPM)  # the three tracks, in the paper's order
