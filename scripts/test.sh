#!/usr/bin/env bash
# Every test of the project: the Rust workspace, then the Python package's tests (pytest, in a
# virtual environment of pinned packages under target/, made on first use), which include the
# EPICS test against a caproto soft IOC on loopback (SMESC_EPICS=0 leaves it out).
#
#   scripts/test.sh            everything
#   scripts/test.sh --rust     the Rust tests only (`cargo test --workspace`)
#   scripts/test.sh --python   the Python tests only
#   scripts/test.sh --envs     only make (or refresh) the three virtual environments
set -euo pipefail
cd "$(dirname "$0")/.."

what=${1:-all}
case "$what" in
  all | --rust | --python | --envs) ;;
  *)
    echo "usage: scripts/test.sh [--rust | --python | --envs]" >&2
    exit 2
    ;;
esac

# A virtual environment of pinned packages, made again when its requirements file changes.
#   venv DIR REQUIREMENTS [PACKAGE installed with --no-deps]
venv() {
  local dir=$1 req=$2 nodeps=${3:-}
  if [[ -x $dir/bin/python ]] && cmp -s "$req" "$dir/requirements.txt"; then
    return
  fi
  rm -rf "$dir"
  python3 -m venv "$dir"
  if [[ -n $nodeps ]]; then
    "$dir/bin/pip" install -q --no-deps "$nodeps"
  fi
  "$dir/bin/pip" install -q -r "$req"
  cp "$req" "$dir/requirements.txt"
}

venv=target/venv-py
if [[ $what != --python ]]; then
  # Bounded ES is checked step for step against Xopt's own generator.
  venv target/xopt-venv crates/smesc-core/tests/xopt/requirements.txt xopt==2.6.5
  # The connectors are tested against real servers: pymodbus, asyncua, a caproto IOC, p4p.
  venv target/connect-venv crates/smesc-connect/tests/requirements.txt
fi
if [[ $what == --envs ]]; then
  venv "$venv" crates/smesc-py/requirements-test.txt
  exit 0
fi
if [[ $what != --python ]]; then
  cargo test --workspace
fi
[[ $what == --rust ]] && exit 0

venv "$venv" crates/smesc-py/requirements-test.txt
export PATH="$PWD/$venv/bin:$PATH"
# The package as a user installs it: a wheel built once by the pinned maturin, installed here
# and, by tests/test_cli.py, in a fresh environment of its own (SMESC_WHEEL). Built with the dev
# profile (optimized as the Rust tests are, debug assertions on) and the feature
# `reuse-test-build`, which turns on in the dependencies the features the test build has, so that
# only the extension module is compiled again; a user's pip builds it as a release, without the
# feature. (Not the test profile: `cargo rustc --profile test` makes the library a test harness,
# which Python cannot load.)
rm -f target/wheels/smesc-*.whl
MATURIN_PEP517_ARGS="--profile dev --features reuse-test-build" \
  pip wheel -q --no-deps --no-build-isolation -w target/wheels ./crates/smesc-py
wheel=$(echo target/wheels/smesc-*.whl)
pip install -q --force-reinstall --no-deps "$wheel"
export SMESC_WHEEL=$PWD/$wheel

# The Rust programs the Python tests compare with: those `cargo test` built (test profile).
if [[ $what == --python ]]; then
  cargo test --no-run -q -p smesc-cli -p smesc-py
fi
export SMESC_BIN=$PWD/target/debug/smesc
export SMESC_DRIVE_PLANT=$PWD/target/debug/examples/drive_plant

# Channel Access on loopback only: no address lists from the interfaces, no broadcasts.
export EPICS_CA_ADDR_LIST=127.0.0.1 EPICS_CA_AUTO_ADDR_LIST=NO
export EPICS_CAS_INTF_ADDR_LIST=127.0.0.1 EPICS_CAS_BEACON_ADDR_LIST=127.0.0.1
export EPICS_CAS_AUTO_BEACON_ADDR_LIST=NO
# SMESC_EPICS=0 leaves out the EPICS test (a soft IOC on loopback, about a minute);
# SMESC_PYTEST_ARGS: more pytest arguments.
skip=()
[[ ${SMESC_EPICS:-1} == 0 ]] && skip=(--ignore=crates/smesc-py/tests/test_epics.py)
# shellcheck disable=SC2086
python -m pytest -q crates/smesc-py/tests "${skip[@]}" ${SMESC_PYTEST_ARGS:-}
