# Sourced by the device run scripts (gpu_session6.sh, gpu_second_run.sh): the results folder
# $R and its log, and `step CAP CMD...`, which runs CMD for at most CAP seconds (fewer when
# DEADLINE seconds of the whole run are near: then steps are skipped and logged as such), logs
# its output and packs $R into $OUT/ab.tar.gz after each step, so a run cut short still returns
# what it measured (a lent machine returns at most 8 files).
R=$OUT/r; mkdir -p $R; LOG=$R/log.txt
DEADLINE=${DEADLINE:-300}
step() { local cap=$1; shift; local left=$((DEADLINE - SECONDS))
  if [ "$left" -lt 15 ]; then echo "SKIPPED $*" >> $LOG; return; fi
  [ "$cap" -gt "$left" ] && cap=$left
  echo "=== $* (cap $cap)" | tee -a $LOG
  timeout $cap "$@" 2>&1 | grep -v '^\s*$' | cut -c1-260 | tee -a $LOG
  echo "=== exit ${PIPESTATUS[0]} at $SECONDS s" | tee -a $LOG
  tar -czf $OUT/ab.tar.gz.tmp -C $R . && mv $OUT/ab.tar.gz.tmp $OUT/ab.tar.gz; }
