#!/usr/bin/env bash
# Run every example spec and the demo into OUT/<name>/ (for scripts/compare_results.py).
set -u
out="${1:?usage: scripts/run_examples.sh OUT}"
cd "$(dirname "$0")/.."
mkdir -p "$out"
for spec in examples/*.yaml examples/sweeps/fopdt_pi.pidsynth.yaml; do
  name="$(basename "$spec" .yaml)"
  pidsynth run "$spec" --out "$out/$name" > "$out/$name.log" 2>&1
  echo "$name: exit $?"
done
pidsynth demo --out "$out/demo" > "$out/demo.log" 2>&1
echo "demo: exit $?"
