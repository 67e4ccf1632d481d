#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# Installs onnxruntime-node (pinned in package-lock.json) into bench/peers/ort/node_modules with
# `npm ci --ignore-scripts`: the package's postinstall script, which would download the CUDA
# execution-provider libraries from another registry, never runs; the CPU libonnxruntime.so.1 is
# inside the npm tarball. Idempotent: does nothing when the pinned version is already there.
# Node and npm: the ones on PATH; where either is missing, Debian's nodejs / npm (needs root or sudo).
# A benchmark dependency only: the test command does not use it.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
cd "$here"

need=()
command -v node >/dev/null || need+=(nodejs)
command -v npm >/dev/null || need+=(npm)
if [ ${#need[@]} -gt 0 ]; then
  as_root=()
  if [ "$(id -u)" -ne 0 ]; then
    command -v sudo >/dev/null || { echo "ort peer: run as root (or install sudo) to install ${need[*]}" >&2; exit 1; }
    as_root=(sudo)
  fi
  echo "ort peer: installing Debian packages ${need[*]}"
  export DEBIAN_FRONTEND=noninteractive
  "${as_root[@]}" apt-get update -qq
  "${as_root[@]}" apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
fi

want=$(node -p "require('./package-lock.json').packages['node_modules/onnxruntime-node'].version")
have=$(node -p "try { require('./node_modules/onnxruntime-node/package.json').version } catch (e) { '' }")
lib="node_modules/onnxruntime-node/bin/napi-v6/$(node -p 'process.platform + "/" + process.arch')/libonnxruntime.so.1"
if [ "$have" = "$want" ] && [ -f "$lib" ]; then
  exit 0
fi
echo "ort peer: npm ci --ignore-scripts (onnxruntime-node $want)"
npm ci --ignore-scripts --no-audit --no-fund --loglevel=error
[ -f "$lib" ] || { echo "ort peer: $lib is missing after npm ci" >&2; exit 1; }
node -e "const o = require('onnxruntime-node'); console.log('ort peer: onnxruntime-node ' + o.env.versions.node + ' installed')"
