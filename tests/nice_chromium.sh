#!/bin/sh
# Debian's chromium for the browser tests, confined to the last CPU at a low priority: its
# software WebGL (SwiftShader) must not starve the processes under test on a 2-core machine,
# and chromium re-prioritises its own child processes (some to nice -8), so `nice` alone is
# not enough.
last=$(($(nproc) - 1))
exec taskset -c "$last" nice -n 15 /usr/bin/chromium "$@"
