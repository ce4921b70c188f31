#!/bin/sh
# Debian's chromium at a low CPU priority: its software WebGL must not starve the processes
# under test on a 2-core machine (the robot side's 200 ms staleness rule would halt the pair).
exec nice -n 15 /usr/bin/chromium "$@"
