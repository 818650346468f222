#!/bin/sh
# The evaluation behind the numbers reported for issue 6: every annotated sequence in the
# shared data folder (OTB Crossing, MOT15 TUD-Stadtmitte, CDnet highway and pedestrians;
# sample_videos has no ground truth and is skipped) plus the project's generated samples.
# Output goes outside the repository. Usage: benchmarks/eval_shared_data.sh [OUT_DIR]
set -eu
here=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-/tmp/eval_out}
data=${PSOTRACK_DATA:-/work/shared/data}
cd "$here"
exec python -m core.evaluation.cli "$data" samples \
    --trackers psotrack:default,psotrack:paper,psotrack:default+detector=mog2,camshift,meanshift,mil,kcf,csrt,mosse,iou-linker \
    --out "$out"
