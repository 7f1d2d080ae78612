#!/usr/bin/env bash
# Installs what crto needs on Debian 12, once: MuJoCo 2.2.2
# (libmujoco-dev) and libclang (bindgen generates the MuJoCo bindings from
# its headers), python3-venv for the local LLM server's venv, tmux for
# the terminal-UI test, and EGL with Mesa's software OpenGL driver for
# `crto render` and the UI's scene panel (MuJoCo's renderer, offscreen; a
# GPU driver is used instead where there is one). ffmpeg is optional: only
# `crto render --out FILE.mp4` needs it. Safe to run
# again: it installs nothing already there.
set -euo pipefail

# Arguments are further packages a script needs (scripts/slurm/check.sh:
# slurm-wlm munge).
packages=(libmujoco-dev libclang-dev pkg-config python3-venv tmux
  libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri "$@")
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  sudo=""
  [ "$(id -u)" = 0 ] || sudo="sudo"
  echo "crto: installing ${missing[*]}" >&2
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}" >/dev/null
fi
command -v cargo >/dev/null || {
  echo "crto: cargo not found; install Rust from https://rustup.rs and run this again" >&2
  exit 1
}
