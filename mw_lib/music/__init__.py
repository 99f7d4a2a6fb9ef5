"""Music analysis for the music-driven walker: offline features, an online (causal) beat tracker,
tempo folding, and the music data (synthesized stand-ins, rendered real music, AIST++ loader,
10-s training segments). Definitions: docs/conventions.md and docs/metrics.md."""

from mw_lib.music.audio import load_audio
from mw_lib.music.envelope import FPS, onset_envelope
from mw_lib.music.features import BEAT_PHASE, MusicFeatures, analyze, beat_phase, smoothed_beat_train
from mw_lib.music.tempo import estimate_tempo, tempo_to_step_freq

__all__ = ["FPS", "BEAT_PHASE", "MusicFeatures", "analyze", "beat_phase", "smoothed_beat_train",
           "estimate_tempo", "tempo_to_step_freq", "load_audio", "onset_envelope"]

from mw_lib.music.online import OnlineBeatTracker, track_online  # noqa: E402
from mw_lib.music.synth import synthesize_track  # noqa: E402
from mw_lib.music.standins import standin_track, music_track, aist_files, official_tempo  # noqa: E402
from mw_lib.music.segments import SegmentSampler, sample_segments  # noqa: E402
from mw_lib.music.realmusic import real_music  # noqa: E402

__all__ += ["OnlineBeatTracker", "track_online", "synthesize_track", "standin_track", "music_track",
            "aist_files", "official_tempo", "SegmentSampler", "sample_segments", "real_music"]
