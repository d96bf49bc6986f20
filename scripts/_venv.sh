# Shared by scripts/demo and scripts/test: make (once) and activate the project's virtual
# environment in .venv, installing hil with the extras named in $HIL_EXTRAS. Re-installs only when
# pyproject.toml changed since the last install.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${HIL_VENV:-$root/.venv}"
py="${PYTHON:-python3}"
if [ ! -x "$venv/bin/python" ]; then
  "$py" -m venv "$venv"
fi
stamp="$venv/.hil-installed-${HIL_EXTRAS//,/-}"
if [ ! -f "$stamp" ] || [ "$root/pyproject.toml" -nt "$stamp" ]; then
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -e "$root[$HIL_EXTRAS]"
  touch "$stamp"
fi
export PATH="$venv/bin:$PATH"
cd "$root"
