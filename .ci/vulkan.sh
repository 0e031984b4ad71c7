#!/usr/bin/env bash
# Rendering for the render tests (tests/test_render.py): a CPU Vulkan device, Mesa >= 24.3's
# lavapipe (Debian 12 ships 22.3, which SAPIEN cannot use; bookworm-backports has 25.x), and Xvfb
# for the viewer test. Idempotent and quiet, and never fails the caller: without root, apt or the
# network the render tests skip and say why.
set -u
lavapipe_ok() {
  local v
  v=$(dpkg-query -W -f='${Version}' mesa-vulkan-drivers 2>/dev/null) || return 1
  dpkg --compare-versions "$v" ge 24.3 && dpkg-query -W libvulkan1 >/dev/null 2>&1
}
if lavapipe_ok && command -v xvfb-run >/dev/null; then
  echo "render: mesa-vulkan-drivers $(dpkg-query -W -f='${Version}' mesa-vulkan-drivers) and xvfb present"
  exit 0
fi
if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null || ! grep -qs bookworm /etc/os-release; then
  echo "render: not root on Debian 12, nothing installed; render tests skip without a Vulkan device"
  exit 0
fi
grep -rqs "bookworm-backports" /etc/apt/sources.list /etc/apt/sources.list.d/ \
  || echo "deb http://deb.debian.org/debian bookworm-backports main" > /etc/apt/sources.list.d/bookworm-backports.list
log=$(mktemp)
export DEBIAN_FRONTEND=noninteractive
if timeout 300 apt-get update -qq >"$log" 2>&1 \
  && timeout 600 apt-get install -y -qq --no-install-recommends -t bookworm-backports \
       mesa-vulkan-drivers libvulkan1 >>"$log" 2>&1 \
  && timeout 300 apt-get install -y -qq --no-install-recommends xvfb xauth >>"$log" 2>&1; then
  echo "render: installed mesa-vulkan-drivers $(dpkg-query -W -f='${Version}' mesa-vulkan-drivers) and xvfb"
else
  echo "render: apt-get failed, render tests will skip; last lines:"
  tail -n 5 "$log"
fi
rm -f "$log"
exit 0
