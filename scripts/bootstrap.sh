#!/usr/bin/env bash
# Create .venv/ at the repository root with Python 3.12 and install kdpe-gym into it with its
# extras. Idempotent: a second run with unchanged metadata installs nothing.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv"
stamp="$venv/.kdpe-gym-installed"

works() { [ -n "$1" ] && "$1" -c 'import sys; assert sys.version_info[:2] == (3, 12)' >/dev/null 2>&1; }

find_python() {
  local candidate
  for candidate in "${KDPE_GYM_PYTHON:-}" "$(command -v python3.12 || true)"; do
    if works "$candidate"; then echo "$candidate"; return 0; fi
  done
  if command -v pyenv >/dev/null 2>&1; then
    local version
    for version in $(pyenv versions --bare 2>/dev/null | grep -E '^3\.12(\.[0-9]+)?$' | sort -rV); do
      candidate="$(pyenv prefix "$version")/bin/python3.12"
      if works "$candidate"; then echo "$candidate"; return 0; fi
    done
  fi
  for candidate in "$HOME"/.pyenv/versions/3.12*/bin/python3.12 /usr/local/bin/python3.12 /usr/bin/python3.12; do
    if works "$candidate"; then echo "$candidate"; return 0; fi
  done
  return 1
}

if ! works "$venv/bin/python"; then
  python="$(find_python)" || {
    echo "kdpe-gym needs Python 3.12 (lerobot 0.6 requires it) and found none." >&2
    echo "Install it (e.g. 'pyenv install 3.12' or your system's python3.12 package)," >&2
    echo "or point KDPE_GYM_PYTHON at a python3.12 interpreter, then run this again." >&2
    exit 1
  }
  echo "Creating $venv with $python"
  rm -rf "$venv"
  "$python" -m venv "$venv"
fi

want="$(cat "$root/setup.cfg" "$root/pyproject.toml" | sha256sum | cut -d' ' -f1)"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
  exit 0
fi
echo "Installing kdpe-gym and its dependencies into $venv (first run: a few minutes)"
"$venv/bin/python" -m pip install --quiet --upgrade pip
"$venv/bin/python" -m pip install --quiet -e "$root[dev]"
echo "$want" > "$stamp"
