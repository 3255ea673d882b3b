#!/bin/sh
# End-to-end test of `hybridmodal view` under Xvfb (docs/VIEWER.md):
#   run_viewer_test.sh HYBRIDMODAL CHECK_VIEWER_RUN SCENE.json OUT_DIR
# Plays a script through the viewer's input path (the same as GLFW callbacks):
# stop the scene's actions, screenshot, drag the rigid handle up with the left
# button (hard position constraint), screenshot while holding it, let go, twist
# the handle with the right button, press '+' (background rebake with more modes),
# screenshot, quit. Validation layers on. check_viewer_run then checks the JSON
# summary and the PNGs (see tests/viewer/check_viewer_run.cpp).
set -u
TOOL=$1
CHECK=$2
SCENE=$3
OUT=$4
command -v xvfb-run >/dev/null 2>&1 || { echo "xvfb-run not found"; exit 1; }
mkdir -p "$OUT"
rm -f "$OUT/before.png" "$OUT/during.png" "$OUT/after.png" "$OUT/twist.png" "$OUT/summary.json" "$OUT/stderr.txt"
cat > "$OUT/script.txt" <<SCRIPT
# 320x240 window; the bar lies across the view, its blue rigid handle on the right.
wait 2
key a                                   # stop the scene's keyframed actions
wait 10
screenshot $OUT/before.png
drag 0.74 0.60 0.74 0.26 20 hold        # left-drag the handle up, keep holding
wait 5
screenshot $OUT/during.png
release left
wait 10
key r                                   # reset: back at rest (the actions play again)
key a
wait 2
rdrag 0.74 0.61 0.95 0.61 15 hold       # right-drag the handle: twist it about the view axis
wait 5
screenshot $OUT/twist.png
release right
key plus                                # more modes: rebake in the background
wait_bake 2000
resize 400 300                          # the swapchain is re-created
wait 5
screenshot $OUT/after.png
quit
SCRIPT
start=$(date +%s)
timeout 150 xvfb-run -a -s "-screen 0 800x600x24" "$TOOL" view "$SCENE" --validation --size 320x240 \
    --steps-per-frame 1 ${HM_VIEW_EXTRA:-} --script "$OUT/script.txt" >"$OUT/summary.json" 2>"$OUT/stderr.txt"
rc=$?
end=$(date +%s)
echo "hybridmodal view exited with $rc after $((end - start)) s"
if [ "$rc" -ne 0 ]; then
    echo "stderr:"
    grep -v XDG_RUNTIME_DIR "$OUT/stderr.txt" | tail -20
    exit 1
fi
"$CHECK" "$OUT/summary.json" "$OUT/stderr.txt" 60 0.08 "$OUT/before.png" "$OUT/during.png" "$OUT/twist.png" "$OUT/after.png"
