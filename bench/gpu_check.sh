#!/usr/bin/env bash
# GPU check of the reference trainer, for a machine with a CUDA device:
#   1. trains the smoke preset on CUDA (AMP and channels-last on), on sample_data/cornell;
#   2. predicts with the best checkpoint and scores the predictions;
#   3. prints batch-1 FPS of the paper configuration (ResNet50, eca-cbam, gsconv) at 512 px,
#      fp32 and AMP (the paper: 53 FPS on an RTX 2080 Ti);
#   4. with a Cornell folder: the full `paper` run on it (image-wise fold 0 of 5, AMP,
#      channels-last, DataLoader workers), printing steps/s, the time an epoch takes and the
#      final and best held-out accuracy. EPOCHS (200, the paper's), WORKERS (4) and
#      CURRICULUM (0, the paper's free rotation throughout) override the run.
# Without CUDA it stops at once with one error line and exit status 1.
#
#   bash bench/gpu_check.sh [CORNELL_DIR]   # PYTHON=/path/to/python to choose the interpreter
set -euo pipefail

PY=${PYTHON:-python}
cd "$(dirname "$0")/.."

if ! "$PY" -c "import torch, sys; sys.exit(0 if torch.cuda.is_available() else 1)"; then
    echo "error: no CUDA device visible to torch ($("$PY" -c 'import torch; print(torch.__version__)' 2>&1 | tail -1)); this check needs a GPU" >&2
    exit 1
fi

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

"$PY" -c "import torch; print('# GPU:', torch.cuda.get_device_name(), '| torch', torch.__version__, '| CUDA', torch.version.cuda)"

echo "# 1. smoke training on CUDA"
"$PY" -m graspdata train sample_data/cornell --out "$work/run" --preset smoke --json \
    > "$work/train.json" 2> "$work/train.log"
tail -n 3 "$work/train.log"
if ! grep -q "process(es) on cuda" "$work/train.log"; then
    echo "error: training did not run on CUDA (see the log above)" >&2
    exit 1
fi
"$PY" -c "import json, sys; s = json.load(open(sys.argv[1])); print(f\"trained {s['epochs']} epochs, {s['steps']} steps in {s['time_s']} s, best validation accuracy {s['best_acc']}\")" "$work/train.json"

echo "# 2. predict and score"
"$PY" -m graspdata predict "$work/run/best.pt" sample_data/cornell --out "$work/preds.json" --top-k 5
"$PY" -m graspdata score "$work/preds.json" --gt sample_data/cornell

echo "# 3. batch-1 FPS, paper configuration, 512 px"
"$PY" - <<'PYEOF'
import sys

sys.path.insert(0, "bench")
from bench_model import gpu_fps  # noqa: E402

from graspdata.train.model import ModelConfig  # noqa: E402

fp32, amp = gpu_fps(ModelConfig("resnet50", "eca-cbam", "gsconv", "theta"), 512)
print(f"paper configuration, batch 1, 512 px: {fp32:.1f} FPS fp32, {amp:.1f} FPS AMP")
PYEOF

if [ $# -ge 1 ]; then
    echo "# 4. the paper's run on $1: ${EPOCHS:-200} epochs, workers ${WORKERS:-4}, curriculum ${CURRICULUM:-0}"
    "$PY" -m graspdata train "$1" --out "$work/paper" --preset paper --epochs "${EPOCHS:-200}" \
        --workers "${WORKERS:-4}" --curriculum "${CURRICULUM:-0}" --pictures 0 --json \
        > "$work/paper.json" 2> "$work/paper.log"
    tail -n 2 "$work/paper.log"
    "$PY" - "$work/paper/log.json" <<'PYEOF'
import json
import sys

log = json.load(open(sys.argv[1]))
rows = [r for r in log["history"] if r.get("val_acc") is not None]
steps, secs, epochs = log["steps"], log["time_s"], log["epochs"]
print(
    f"paper run: {epochs} epochs, {steps} steps in {secs / 60:.1f} min: {steps / secs:.2f} "
    f"steps/s, {secs / epochs:.1f} s an epoch (validation included); held-out accuracy "
    f"{100 * rows[-1]['val_acc']:.1f} % at the end, best {100 * log['best_acc']:.1f} %"
)
PYEOF
fi
