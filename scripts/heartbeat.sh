# Sourced by setup.sh and test.sh: `with_heartbeat WHAT CMD...` runs CMD and says every 30 s that it is
# still WHAT, since cargo prints nothing while it compiles one large crate (minutes for ours).
with_heartbeat() {
  local what=$1 t=0 pid
  shift
  "$@" &
  pid=$!
  while kill -0 "$pid" 2>/dev/null; do
    sleep 1
    t=$((t + 1))
    if [ $((t % 30)) = 0 ] && kill -0 "$pid" 2>/dev/null; then
      echo "  ... still $what ($((t / 60)) min $((t % 60)) s so far)" >&2
    fi
  done
  wait "$pid"
}
