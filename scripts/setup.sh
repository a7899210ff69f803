#!/usr/bin/env bash
# One set-up step for a fresh machine: Debian packages the tests need (when root), then .venv with
# the pinned PyPI dependencies and the four ROS packages installed editable.
# Rerunning it when nothing changed takes a second: a stamp records what was installed.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v mona >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "setup: installing mona (Debian) for the LTLf differential test"
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq mona >/dev/null
  else
    echo "setup: mona is not installed and this is not root: the ltlf2dfa differential test will skip"
  fi
fi

stamp=.venv/.installed
want=$(cat requirements.txt ros2_ws/src/*/setup.py ros2_ws/src/*/package.xml | sha1sum | cut -d' ' -f1)
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
  exit 0
fi
[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -r requirements.txt
for pkg in ros2_ws/src/*/; do
  .venv/bin/python -m pip install -q --no-deps --no-build-isolation -e "$pkg" >/dev/null 2>&1 \
    || .venv/bin/python -m pip install --no-deps --no-build-isolation -e "$pkg"
done
echo "$want" > "$stamp"
echo "setup: .venv ready"
