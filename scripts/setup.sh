#!/usr/bin/env bash
# Sets up whatever is missing on this machine: system packages (Java for HermiT and the OWL API,
# libowlapi-java for scripts/owlapi-save.sh and tests/test_ontology_form.py, libusb for open3d, venv support),
# the virtual environment .venv and the project with its Python packages. Idempotent: a second run only checks.
set -euo pipefail
cd "$(dirname "$0")/.."

missing=()
command -v java >/dev/null 2>&1 || missing+=(default-jre-headless)
# grep reads all of ldconfig's output: with -q it would stop early, and pipefail would count the SIGPIPE as failure
ldconfig -p 2>/dev/null | grep 'libusb-1.0.so.0' >/dev/null || missing+=(libusb-1.0-0)
python3 -c 'import ensurepip, venv' >/dev/null 2>&1 || missing+=(python3-venv)
[ -f /usr/share/java/owlapi-distribution.jar ] || missing+=(libowlapi-java)
updated=""
install() {
  echo "setup: installing system packages: $*"
  sudo=""
  [ "$(id -u)" = 0 ] || sudo="sudo"
  [ -n "$updated" ] || $sudo apt-get update -qq
  updated=yes
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "$@" >/dev/null
}
[ ${#missing[@]} -eq 0 ] || install "${missing[@]}"
# scripts/owlapi-save.sh runs a Java source file, which needs the jdk.compiler module: Debian's JRE has it, a
# JRE of another make may not.
java --list-modules 2>/dev/null | grep '^jdk\.compiler@' >/dev/null || install default-jdk-headless

[ -x .venv/bin/python ] || python3 -m venv .venv

# Reinstall only when the project's requirements changed since the last setup.
stamp=.venv/.affordances-installed
wanted=$(sha256sum pyproject.toml | cut -d' ' -f1)
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$wanted" ]; then
  echo "setup: installing the project and its Python packages into .venv"
  .venv/bin/python -m pip install -q --disable-pip-version-check --upgrade pip
  .venv/bin/python -m pip install -q --disable-pip-version-check -e ".[dev]"
  echo "$wanted" > "$stamp"
fi

# Compile the numba loops of the supervoxels once here (10 to 30 s), not in the first perception that needs them;
# again only when their source changed.
compiled=.venv/.supervoxel-loops-compiled
loops=$(sha256sum geometry/perception/supervoxel_loops.py | cut -d' ' -f1)
if [ ! -f "$compiled" ] || [ "$(cat "$compiled")" != "$loops" ]; then
  echo "setup: compiling the supervoxel loops (numba)"
  .venv/bin/python -c "import numpy as np; from geometry.perception.supervoxels import supervoxels; \
supervoxels(np.random.default_rng(0).uniform(-0.1, 0.1, (3000, 3)) + (0.0, 0.0, 1.0))"
  echo "$loops" > "$compiled"
fi
