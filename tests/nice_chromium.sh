#!/bin/sh
# Debian's chromium for the browser tests, as an idle-class process confined to the last CPU:
# its software WebGL (SwiftShader) must not starve the processes under test on a 2-core
# machine. Chromium re-prioritises its own children (some to nice -8), so `nice` is not
# enough; SCHED_IDLE is inherited by every child and survives their setpriority calls.
last=$(($(nproc) - 1))
exec chrt --idle 0 taskset -c "$last" /usr/bin/chromium "$@"
