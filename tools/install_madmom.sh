#!/bin/bash
# Optional: madmom 0.16.1 (RNN + DBN beat tracker) in its own venv, for the comparison in
# notebook 01 (set MW_MADMOM_PYTHON=VENV/bin/python). madmom is BSD-licensed, its models are
# CC BY-NC-SA 4.0; it is never a dependency of mw_lib. Needs python3.11 with venv.
# Usage: tools/install_madmom.sh [VENV]   (default /tmp/mmvenv; created if missing)
set -euo pipefail
VENV=${1:-/tmp/mmvenv}
[ -x "$VENV/bin/python" ] || python3.11 -m venv "$VENV"
PY=$VENV/bin/python
SRC=${SRC:-/tmp/madmom_src}

# build/runtime deps (no-op if already present)
$PY -m pip install -q wheel "numpy<2" "cython<3" scipy mido soundfile

rm -rf "$SRC" && mkdir -p "$SRC" && cd "$SRC"
$PY -m pip download -q --no-build-isolation --no-deps --no-binary :all: madmom==0.16.1 -d .
tar xzf madmom-0.16.1.tar.gz
cd madmom-0.16.1

# 1) drop stale Cython-0.28-generated C files (include longintrepr.h) -> setup.py's cythonize() regenerates them
rm -f madmom/audio/comb_filters.c madmom/features/beats_crf.c madmom/ml/hmm.c madmom/ml/nn/layers.c
# 2) don't pull pytest-runner via setup_requires (easy_install)
sed -i "/setup_requires=\['pytest-runner'\],/d" setup.py
# 3) Python 3.10+: MutableSequence lives in collections.abc
sed -i 's/^from collections import MutableSequence/from collections.abc import MutableSequence/' madmom/processors.py
# 4) numpy>=1.24 removed np.float/np.int/np.bool/... aliases (patch sources BEFORE build: .pyx and layers.py get compiled)
grep -rlE 'np\.(float|int|bool|object|complex|str)\b' --include='*.py' --include='*.pyx' madmom bin | \
  xargs sed -i -E 's/\bnp\.(float|int|bool|object|complex|str)\b([^_0-9]|$)/\1\2/g'
# 5) np.fromstring (deprecated) -> np.frombuffer (copying astype)
sed -i "s/np.fromstring(data, 'float32').astype(self.dtype, copy=False)/np.frombuffer(data, 'float32').astype(self.dtype)/" madmom/audio/signal.py

$PY -m pip install --no-build-isolation --no-deps --force-reinstall --no-cache-dir .
cd /
$PY -c "import madmom, os; print('madmom', madmom.__version__, 'models:', len(madmom.models.BEATS_LSTM), os.path.dirname(madmom.__file__))"
