#!/usr/bin/env bash
# Regenerate reports/hidden_heat_loss.html: the example correlation report of the bundled
# hidden-effect campaign after the whole loop (calibrate the baseline, diagnose, add the
# top effect, recalibrate).  The loop runs on a COPY of the campaign in a temporary folder,
# so nothing is written into test_data/.  Usage: bash reports/make_example.sh
set -euo pipefail
cd "$(dirname "$0")/.."
PY=.venv/bin/python
CLI=".venv/bin/correlate"
[ -x "$CLI" ] || CLI="$PY -m correlate.cli"
WORK=$(mktemp -d -t correlate-example.XXXXXX)
trap 'rm -rf "$WORK"' EXIT
cp -r test_data/hidden_heat_loss "$WORK/hidden_heat_loss"
CAMP="$WORK/hidden_heat_loss"
$CLI calibrate "$CAMP"                      # ladder step 0: the calibrated baseline
$CLI diagnose "$CAMP"                       # which effect is missing (heat_loss)
$CLI add-effect "$CAMP" heat_loss           # ladder step 1
$CLI ladder "$CAMP"
$CLI report "$CAMP" -o reports/hidden_heat_loss.html --title "Correlation report: hidden_heat_loss (example)"
