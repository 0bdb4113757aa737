#!/usr/bin/env bash
# The whole recipe of the shipped `tiny` depth weights (docs/depth.md): data, the ten training stages chained
# checkpoint to checkpoint, the test evaluation on unseen objects and, with EXPORT=1, the export into the package.
# The last stage's config is configs/tiny_depth_stage12.toml; the stages before it are in configs/history/.
# Run from the repository root:
#
#   bash scripts/tiny_depth_recipe.sh
#
# Environment (defaults = the shipped recipe):
#   WORKERS=2      generator processes
#   DEVICE=        override train.device: cpu | cuda (default: auto)
#   EXPORT=0       1: overwrite src/byogg/depth/weights/tiny_depth.onnx + .json with stage 12
# Layout: data/depth/{train,val,test} and the extra training folders; runs/tiny_depth (stage 1), runs/tiny_depth_ft
# (stage 2), runs/tiny_depth_sN (stage N), each stage from the previous stage's best.pt. Stages 3-12 train in bf16
# autocast (2.1x faster steps on an AMX-BF16 CPU; elsewhere set precision = "fp32" in a config if it is slower).
# Stage 12 starts from stage 11 exported to ONNX and imported back (runs/tiny_depth_s11_import/best.pt), as the
# shipped weights were made. Stage numbers 6 and 7 are experiments outside the chain (configs/experiments/).
# Every step resumes: existing images and runs are kept.
set -euo pipefail
WORKERS=${WORKERS:-2}
EXTRA=()
if [[ -n "${DEVICE:-}" ]]; then EXTRA+=(--device "$DEVICE"); fi
gen() { byogg synth depth-dataset --views handcam --workers "$WORKERS" --no-progress "$@"; }
train() { byogg train depth --val data/depth/val --no-progress "${EXTRA[@]}" "$@"; }
gen --n 8000 --seed 11 --split-objects known   --out data/depth/train
gen --n 300  --seed 12 --split-objects known   --out data/depth/val
gen --n 400  --seed 13 --split-objects unknown --out data/depth/test
train --data data/depth/train --config configs/history/tiny_depth.toml --out runs/tiny_depth           # stage 1: 8000 images
gen --n 16000 --seed 11 --split-objects known --out data/depth/train                          # the same 8000 + 8000 more
train --data data/depth/train --config configs/history/tiny_depth_finetune.toml --out runs/tiny_depth_ft  # stage 2: 16000 images
train --data data/depth/train --config configs/history/tiny_depth_stage3.toml --out runs/tiny_depth_s3     # stage 3: long, bf16
train --data data/depth/train --config configs/history/tiny_depth_stage4.toml --out runs/tiny_depth_s4     # stage 4: 160x120
train --data data/depth/train --config configs/history/tiny_depth_stage5.toml --out runs/tiny_depth_s5     # stage 5: 20000 more steps
gen --n 8000 --seed 31 --split-objects known+procedural --out data/depth/train_proc              # + procedural objects
train --data data/depth/train --data data/depth/train_proc --config configs/history/tiny_depth_stage8.toml --out runs/tiny_depth_s8  # stage 8
train --data data/depth/train --data data/depth/train_proc --config configs/history/tiny_depth_stage9.toml --out runs/tiny_depth_s9  # stage 9
gen --n 10000 --seed 32 --split-objects known+procedural --out data/depth/train_proc2             # more scenes
train --data data/depth/train --data data/depth/train_proc --data data/depth/train_proc2 \
    --config configs/history/tiny_depth_stage10.toml --out runs/tiny_depth_s10                                  # stage 10
gen --n 12000 --seed 33 --split-objects known+procedural --out data/depth/train_proc3             # more scenes
train --data data/depth/train --data data/depth/train_proc --data data/depth/train_proc2 --data data/depth/train_proc3 \
    --config configs/history/tiny_depth_stage11.toml --out runs/tiny_depth_s11                                  # stage 11
byogg eval depth --model tiny --weights runs/tiny_depth_s11/model.onnx --data data/depth/test --out runs/tiny_depth_s11/test_eval
byogg train export runs/tiny_depth_s11/best.pt --out runs/tiny_depth_s11/export/tiny_depth.onnx \
    --test-metrics runs/tiny_depth_s11/test_eval/metrics.json                                      # = the stage-11 file
gen --n 8000 --seed 33 --split-objects known+procedural --out data/depth/train_proc3_8000          # the first 8000 of train_proc3
byogg train import-onnx runs/tiny_depth_s11/export/tiny_depth.onnx --data data/depth/train_proc3_8000 \
    --out runs/tiny_depth_s11_import/best.pt                                                       # BatchNorm unfolded
seed=41
for f in 380 460 760 900; do                                                                       # four other cameras
    gen --n 3000 --seed "$seed" --split-objects known+procedural --camera "configs/cameras/f$f.txt" --out "data/depth/train_f$f"
    seed=$((seed + 1))
done
train --data data/depth/train_proc3_8000 --data data/depth/train_f380 --data data/depth/train_f460 \
    --data data/depth/train_f760 --data data/depth/train_f900 \
    --config configs/tiny_depth_stage12.toml --out runs/tiny_depth_s12                                  # stage 12
byogg eval depth --model tiny --weights runs/tiny_depth_s12/model.onnx --data data/depth/test --out runs/tiny_depth_s12/test_eval
if [[ "${EXPORT:-0}" == 1 ]]; then
    byogg train export runs/tiny_depth_s12/best.pt --out src/byogg/depth/weights/tiny_depth.onnx \
        --test-metrics runs/tiny_depth_s12/test_eval/metrics.json
fi
