#!/usr/bin/env bash
# Meta-World 3.1.1's own scene files, for the custom-task workflows in
# workflows/metaworld/: installs the `metaworld` wheel with `pip --no-deps`
# into the project's venv (only its MJCF assets are used; nothing of it is
# imported, so none of its Python dependencies are needed) and links its
# assets folder at .venv/metaworld-assets, where those workflows look.
#
#   scripts/metaworld.sh     # idempotent; prints the assets folder
set -euo pipefail
cd "$(dirname "$0")/.."

VENV=.venv
WHEEL="metaworld==3.1.1"
LINK="$VENV/metaworld-assets"

installed() {
  "$VENV/bin/python" -m pip show metaworld 2>/dev/null | grep -qx "Version: 3.1.1"
}

[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
if ! installed; then
  echo "crto: installing $WHEEL into $VENV (pip --no-deps; its scene files only)" >&2
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-deps "$WHEEL"
fi
location=$("$VENV/bin/python" -m pip show metaworld | sed -n 's/^Location: //p')
assets="$location/metaworld/assets"
[ -f "$assets/sawyer_xyz/sawyer_drawer.xml" ] || {
  echo "crto: $assets has no sawyer_xyz/sawyer_drawer.xml; is $WHEEL installed?" >&2
  exit 1
}
ln -sfn "$assets" "$LINK"
echo "$LINK"
