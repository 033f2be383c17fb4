#!/usr/bin/env bash
# Installs what the build needs and is missing: Debian packages (when root) and the .venv.
# Idempotent and quiet when everything is present. --venv-only: the .venv alone (make check,
# which needs no Debian package beyond gcc, cmocka and python3).
set -euo pipefail
cd "$(dirname "$0")/.."

missing=()
while read -r pkg; do
    [[ -z "$pkg" || "$pkg" == \#* ]] && continue
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
done < <(if [[ ${1:-} == --venv-only ]]; then :; else cat scripts/apt-packages.txt; fi)

if ((${#missing[@]})); then
    if [[ $(id -u) -eq 0 ]]; then
        echo "installing Debian packages: ${missing[*]}"
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
    else
        echo "missing Debian packages (run as root or install them): ${missing[*]}" >&2
        exit 1
    fi
fi

stamp=.venv/.requirements
if [[ ! -f $stamp ]] || ! cmp -s scripts/requirements.txt "$stamp"; then
    echo "setting up .venv from scripts/requirements.txt"
    python3 -m venv .venv
    .venv/bin/pip install -q --disable-pip-version-check -r scripts/requirements.txt
    cp scripts/requirements.txt "$stamp"
fi
