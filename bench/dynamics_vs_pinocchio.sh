#!/usr/bin/env bash
# Side-by-side benchmark: `teleskill bench dynamics` vs Pinocchio's pipeline in C++
# (header-only from the pip wheel's cmeel prefix, -O3 -march=native), same machine, same run.
# Prints both JSON objects and the teleskill/Pinocchio ratio per key. Needs pip `pin` and
# `example-robot-data` (scripts/install-deps.sh). The Pinocchio binary takes ~3 min to compile;
# it is cached under build/bench/.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON="${PYTHON:-python3}"
PREFIX=$("$PYTHON" -c 'import sysconfig, os; print(os.path.join(sysconfig.get_paths()["purelib"], "cmeel.prefix"))')
URDF="$PREFIX/share/example-robot-data/robots/panda_description/urdf/panda.urdf"
OUT=build/bench
mkdir -p "$OUT"
EXE="$OUT/pinocchio_pipeline"
"$PYTHON" bench/pinocchio_panda_model.py "$URDF" "$OUT/panda_model.hpp.new"
cmp -s "$OUT/panda_model.hpp.new" "$OUT/panda_model.hpp" || mv "$OUT/panda_model.hpp.new" "$OUT/panda_model.hpp"
if [ ! -x "$EXE" ] || [ bench/pinocchio_pipeline.cpp -nt "$EXE" ] || [ "$OUT/panda_model.hpp" -nt "$EXE" ]; then
  echo "compiling Pinocchio benchmark (takes a few minutes)..." >&2
  # header-only: the model is built by generated code (see bench/pinocchio_panda_model.py)
  g++ -O3 -march=native -DNDEBUG -std=c++17 bench/pinocchio_pipeline.cpp -o "$EXE" -w -I"$OUT" \
    -I"$PREFIX/include" -I/usr/include/eigen3 \
    -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS \
    -DBOOST_FUSION_INVOKE_MAX_ARITY=12
fi
cargo build --release -q -p teleskill-cli
OURS=$(./target/release/teleskill bench dynamics)
THEIRS=$("$EXE")
echo "teleskill: $OURS"
echo "pinocchio: $THEIRS"
"$PYTHON" - "$OURS" "$THEIRS" <<'PY'
import json, sys
ours, theirs = json.loads(sys.argv[1]), json.loads(sys.argv[2])
for k in ("mass_matrix", "nonlinear_effects", "jacobian", "pipeline"):
    print(f"{k:>18}: teleskill {ours[k]:8.1f} ns  pinocchio {theirs[k]:8.1f} ns  ratio {ours[k] / theirs[k]:.2f}")
PY

