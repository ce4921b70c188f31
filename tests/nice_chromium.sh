#!/bin/sh
# Debian's chromium (or $TANDEM_CHROMIUM) for the browser tests, confined to the last CPU at a
# low priority: its software WebGL (SwiftShader) must not starve the processes under test on a
# 2-core machine. (Chromium re-prioritises some of its children; SCHED_IDLE avoided that but
# once left a test waiting on a starved renderer, so the tests use nice.)
last=$(($(nproc) - 1))
exec taskset -c "$last" nice -n 15 "${TANDEM_CHROMIUM:-/usr/bin/chromium}" "$@"
