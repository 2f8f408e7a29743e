#!/usr/bin/env bash
# `make package-check`: the publishable packages build, install and work.
#  1. cargo package (with verification builds) for the four library crates;
#  2. cargo doc --workspace --no-deps with warnings as errors;
#  3. maturin build --release (wheel) and maturin sdist;
#  4. each installed into its own fresh venv (the sdist is compiled there),
#     then scripts/package/smoke.py run from outside the checkout.
# Prints the time of each step. Needs: cargo, python3 (venv, pip reaching PyPI
# for numpy and maturin).
set -euo pipefail
cd "$(dirname "$0")/../.."
root=$PWD
PYTHON=${PYTHON:-python3}
work=$(mktemp -d "${TMPDIR:-/tmp}/lanempc-package.XXXXXX")
trap 'rm -rf "$work"' EXIT
step() { echo; echo "== $1"; start=$SECONDS; }
took() { echo "-- $1: $((SECONDS - start)) s"; }

step "cargo package (vehicle-models, mpc-core, lanekit, testbed)"
# In a target folder of its own: cargo treats the packaged crates as
# registry crates, which it never rebuilds for the same version, so a shared
# target folder would verify against the build of an earlier run.
CARGO_TARGET_DIR="$work/target" cargo package --allow-dirty -p vehicle-models -p mpc-core -p lanekit -p testbed
took "cargo package"

step "cargo doc --workspace --no-deps (warnings are errors)"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --quiet
took "cargo doc"

step "maturin build --release and maturin sdist"
"$PYTHON" -m venv "$work/build"
"$work/build/bin/pip" install --quiet --upgrade pip 'maturin>=1.9.4,<2'
"$work/build/bin/maturin" build --release --out "$work/dist"
"$work/build/bin/maturin" sdist --out "$work/dist"
ls -l "$work/dist"
took "maturin"

for kind in whl tar.gz; do
    step "install the $kind into a fresh venv and run the smoke test"
    "$PYTHON" -m venv "$work/venv-$kind"
    "$work/venv-$kind/bin/pip" install --quiet "$work"/dist/*."$kind"
    (cd "$work" && "$work/venv-$kind/bin/python" "$root/scripts/package/smoke.py")
    took "$kind install + smoke"
done
echo; echo "package-check: ok"
