#!/bin/sh
# The evaluation behind the README's tables: every annotated sequence in the shared data
# folder (OTB, VOT, MOT15 TUD-Stadtmitte, CDnet; dev and report splits from its README;
# sample_videos has no ground truth and is skipped) plus the project's generated samples.
# For generated clips of many settings, see benchmarks/bench_generated.py.
# Output goes outside the repository. Usage: benchmarks/eval_shared_data.sh [OUT_DIR]
set -eu
here=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-/tmp/eval_out}
data=${PSOTRACK_DATA:-$here/../shared/data}
cd "$here"
exec python -m server.cli eval "$data" samples \
    --trackers psotrack:default,psotrack:paper,psotrack:default+births=detector+detector_every=1,psotrack:default+births=detector+detector_every=5,camshift,meanshift,mil,kcf,csrt,mosse,iou-linker,hog-linker,knn,mog2 \
    --quick --out "$out"
