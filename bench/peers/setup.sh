#!/usr/bin/env bash
# bench/peers/setup.sh [placo] [tsid] — the benchmark peers' virtual environments, at the
# repository root (this script's ../..):
#
#   .venv-placo  PlaCo 0.10.2 on pin 3.8.0             (bench/peers/requirements-placo.txt)
#   .venv-tsid   TSID 1.10.0 on pin 4.0.0, libtsid      (bench/peers/requirements-tsid.txt)
#                built here from its source distribution
#
# Neither can live in viip's .venv (pin 4.1.0). Default: both. Each finished step leaves a stamp
# file in its venv holding a hash of its inputs (requirement files, this script's step version):
# a re-run skips what is done and redoes a step whose inputs changed. Delete a venv to start over.
#
# Environment: PY (the Python that creates the venvs; default python3.11, else python3; the
# wheels used are cp311), CMEEL_JOBS (parallel compile jobs for libtsid, default 2).
# Called by `make bench-peers`. Needs network access to PyPI on the first run.
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
WORKERS="$ROOT/src/viip/bench_peers"
PY="${PY:-$(command -v python3.11 || command -v python3)}"

say() { echo "bench-peers: $*" >&2; }

# inputs_hash FILE... — one hash of the given files' contents (a step's inputs)
inputs_hash() { cat "$@" | sha256sum | cut -d' ' -f1; }

# done_already VENV STEP HASH — true if STEP finished with these inputs
done_already() { [[ -f "$1/.stamp-$2" && "$(cat "$1/.stamp-$2")" == "$3" ]]; }
mark_done() { echo "$3" > "$1/.stamp-$2"; }

make_venv() {
    local venv="$1"
    if [[ ! -x "$venv/bin/python" ]]; then
        [[ -n "$PY" ]] && "$PY" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' || {
            say "needs Python 3.11 (the pinned wheels are cp311): set PY=/path/to/python3.11"
            exit 1
        }
        say "creating $(basename "$venv") with $PY ($("$PY" --version 2>&1))"
        "$PY" -m venv "$venv"
    fi
    mkdir -p "$venv/logs"
}

# pip_install VENV REQFILE [pip args...] — binary wheels only (no surprise source builds)
pip_install() {
    local venv="$1" req="$2"
    shift 2
    "$venv/bin/python" -m pip install --disable-pip-version-check --only-binary=:all: "$@" -r "$req" \
        > "$venv/logs/pip-install.log" 2>&1 || {
        tail -n 30 "$venv/logs/pip-install.log" >&2
        say "pip install failed (log: $venv/logs/pip-install.log)"
        exit 1
    }
}

setup_placo() {
    local venv="$ROOT/.venv-placo" req="$HERE/requirements-placo.txt" h
    make_venv "$venv"
    h="$(inputs_hash "$req")-install-1"
    if done_already "$venv" install "$h"; then
        say ".venv-placo: packages installed (stamp)"
    else
        say ".venv-placo: installing $(grep -c '==' "$req") pinned packages"
        pip_install "$venv" "$req"
        mark_done "$venv" install "$h"
    fi
    smoke "$venv" placo
}

# smoke VENV KIND — the worker's --smoke run on hoap1 (one line; the libraries' chatter goes to
# VENV/logs/smoke.log). TSID's bindings use OpenMP: one thread, as the benchmark times one core.
smoke() {
    local venv="$1" kind="$2"
    say "$(basename "$venv"): smoke check"
    OMP_NUM_THREADS=1 "$venv/bin/python" "$WORKERS/${kind}_worker.py" --smoke \
        "$ROOT/src/viip/robots/hoap1/hoap1.xml" 2> "$venv/logs/smoke.log" || {
        tail -n 20 "$venv/logs/smoke.log" >&2
        say "$kind smoke check failed (log: $venv/logs/smoke.log)"
        exit 1
    }
}

# libtsid: only a source distribution is published. It is compiled (cmeel + CMake, tests off,
# nice 19) into a wheel kept in .venv-tsid/wheels, inside pip's isolated build environment whose
# packages are pinned by constraints-tsid-build.txt (PIP_CONSTRAINT), i.e. against libpinocchio
# 4.0.0; --no-cache-dir so that no libtsid wheel built earlier against another pinocchio (pip's
# wheel cache) is reused. The full build log stays in .venv-tsid/logs/libtsid-build.log.
build_libtsid() {
    local venv="$1" cons="$HERE/constraints-tsid-build.txt" h
    h="$(inputs_hash "$cons")-libtsid-1.10.0-1"
    if done_already "$venv" libtsid-wheel "$h" && ls "$venv"/wheels/libtsid-1.10.0-*.whl > /dev/null 2>&1; then
        say ".venv-tsid: libtsid wheel already built (stamp)"
        return
    fi
    rm -rf "$venv/wheels"
    mkdir -p "$venv/wheels"
    say ".venv-tsid: building libtsid 1.10.0 from source against libpinocchio 4.0.0" \
        "(a long compile at nice 19; log: .venv-tsid/logs/libtsid-build.log)"
    local t0=$SECONDS
    if ! PIP_CONSTRAINT="$cons" CMEEL_RUN_TESTS=OFF CMEEL_JOBS="${CMEEL_JOBS:-2}" \
        nice -n 19 "$venv/bin/python" -m pip wheel --disable-pip-version-check --no-cache-dir -v \
        --no-deps --no-binary libtsid -w "$venv/wheels" libtsid==1.10.0 \
        > "$venv/logs/libtsid-build.log" 2>&1; then
        tail -n 40 "$venv/logs/libtsid-build.log" >&2
        say "libtsid build failed (log: $venv/logs/libtsid-build.log)"
        exit 1
    fi
    say ".venv-tsid: libtsid built in $(( (SECONDS - t0) / 60 )) min"
    mark_done "$venv" libtsid-wheel "$h"
}

setup_tsid() {
    local venv="$ROOT/.venv-tsid" req="$HERE/requirements-tsid.txt" h
    make_venv "$venv"
    build_libtsid "$venv"
    h="$(inputs_hash "$req" "$venv/.stamp-libtsid-wheel")-install-1"
    if done_already "$venv" install "$h"; then
        say ".venv-tsid: packages installed (stamp)"
    else
        say ".venv-tsid: installing $(grep -c '==' "$req") pinned packages"
        pip_install "$venv" "$req" --find-links "$venv/wheels"
        mark_done "$venv" install "$h"
    fi
    smoke "$venv" tsid
}

peers=("$@")
[[ ${#peers[@]} -gt 0 ]] || peers=(placo tsid)
for p in "${peers[@]}"; do
    case "$p" in
        placo) setup_placo ;;
        tsid) setup_tsid ;;
        *) say "unknown peer '$p' (placo, tsid)"; exit 2 ;;
    esac
done
say "done: ${peers[*]}"
