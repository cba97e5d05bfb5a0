#!/usr/bin/env bash
# missing.sh TARGET: the recipe of every step when make checks a finished farm run
# (FARM_STAGE=check): the step should have been made by a job, so nothing runs here.
echo "farm: error: $1 was not made by the farm run (see ${FARM_DIR:-the shot's farm}/logs/)" >&2
exit 1
