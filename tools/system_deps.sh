#!/bin/sh
# Debian packages the tests use: Vulkan (Mesa lavapipe) for the GGUI backend and window, Xvfb and
# xdotool for the real-window test, gcc for the plain C reference (tools/c_step.c, the bench's
# in-turn tests), chromium for the web page's
# browser test (tests/test_page.py, headless). Installed when missing and we are root; otherwise
# those tests skip with a reason.
need=""
for p in libvulkan1 mesa-vulkan-drivers xvfb xdotool gcc chromium; do
  dpkg -s "$p" >/dev/null 2>&1 || need="$need $p"
done
[ -z "$need" ] && exit 0
if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
  echo "installing:$need"
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $need >/dev/null
else
  echo "note: missing Debian packages:$need (GGUI/window/browser tests will be skipped); as root: apt-get install$need"
fi
exit 0
