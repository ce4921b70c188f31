#!/bin/sh
# Debian's chromium (or $TANDEM_CHROMIUM) for the browser tests and `tandem bench console`,
# confined to the last CPU at a low priority: its software WebGL (SwiftShader) must not starve
# the processes under test on a 2-core machine. Run as root, Chromium raises its GPU process's
# display threads to nice -8 and its foreground renderers to nice 0 (measured: the GPU process
# at -8 next to the simulator at -10 made the simulator's clock 100-190 ms late and the pair
# HALT when a page opened), so CAP_SYS_NICE is dropped from its bounding set: it cannot raise
# any priority above nice 15. (SCHED_IDLE once left a test waiting on a starved renderer.)
last=$(($(nproc) - 1))
exec setpriv --bounding-set=-sys_nice taskset -c "$last" nice -n 15 \
    "${TANDEM_CHROMIUM:-/usr/bin/chromium}" "$@"
