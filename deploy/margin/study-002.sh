#!/usr/bin/env bash
# Study 002's time-delay margin tables (Wang, Hovakimyan, Wise, Lavretsky, Tables 2-3) on
# deploy/linear-l1.toml: the delay inserted at the plant input, one loop per virtual control
# (aileron/p, elevator/q, rudder/r), broken one, two and all at a time, for the low-pass filter
# C(s) (the scenario's, k = 60) and the shaped C1(s) = C(s) (6s + 1)^2 / (8s + 1)^2 of the paper's
# Figure 7, each at Gamma = 1e5 and 1e4.
#
# C1 as the scenario's D(s): C1 = w k D / (1 + w k D) at w = 1, k = 60 gives
# D(s) = (6s + 1)^2 / (s (8s + 1)^2 + 60 ((8s + 1)^2 - (6s + 1)^2)) = (36s^2 + 12s + 1) / (64s^3 + 1696s^2 + 241s).
# C1 fails the sufficient L1-gain condition on this plant (||G|| (L_g + L_x) = 5.31), so its runs
# leave `lipschitz` out (no check) — as the paper flew C1 regardless.
#
# The divergence guard is widened to the largest norm the projection sets allow (270 < 273.9):
# the margin is the loop's, not the guard's. Unstable: the tracking error's peak over the last
# 2.5 s above 0.2 rad/s or growing 5 % over the 2.5 s before. Usage: deploy/margin/study-002.sh [OUT]
set -euo pipefail
out="${1:-runs/study-002-margins}"
aeroloop="${AEROLOOP:-target/release/aeroloop}"
[ -x "$aeroloop" ] || cargo build --release --quiet
mkdir -p "$out"
common=(--channels 0,1,2 --signal controller_telemetry.e --window 2.5 --ceiling 0.2 --max-delay 0.2
        --set 'controller.l1.divergence={ max_weight_norm = 270.0, max_u_ad = 100000.0 }')
c1=(--set 'controller.l1.filter={ kind = "transfer_function", num = [36.0, 12.0, 1.0], den = [64.0, 1696.0, 241.0, 0.0] }'
    --unset controller.l1.lipschitz)
for variant in c-1e5 c-1e4 c1-1e5 c1-1e4; do
  extra=()
  case "$variant" in *1e4) extra+=(--set controller.l1.gamma=1e4) ;; esac
  case "$variant" in c1-*) extra+=("${c1[@]}") ;; esac
  echo "== $variant"
  "$aeroloop" margin deploy/linear-l1.toml "${common[@]}" "${extra[@]}" \
    --out "$out/$variant" --json "$out/$variant.json" --csv "$out/$variant.csv"
done
