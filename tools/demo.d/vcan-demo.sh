#!/bin/sh
# Runs inside tools/vcan-vm (vcan0 exists): tvs-gatewayd as node 1, candump showing the bus,
# and the lines a CANopen user types with cansend. Called by tools/demo.
set -eu
bin=${1:?usage: vcan-demo.sh BUILD_BIN_DIR}
log=/tmp/tvs-demo-candump.txt
candump -t z -a vcan0 > "$log" &
dump=$!
sleep 0.3
"$bin/tvs-gatewayd" --can vcan0 --node-id 1 --heartbeat-ms 500 &
gw=$!
sleep 0.5
say() { printf '\n# %s\n' "$*"; }
send() { printf '$ cansend vcan0 %s\n' "$1"; cansend vcan0 "$1"; sleep 0.15; }
say "SDO upload 0x1000 device type, 0x1018 identity, 0x1008 name (segmented)"
send 601#4000100000000000
send 601#4018100200000000
send 601#4008100000000000
send 601#6000000000000000
send 601#7000000000000000
send 601#6000000000000000
send 601#7000000000000000
say "SDO upload of an object that does not exist: abort 0x06020000"
send 601#4099990000000000
say "NMT start node 1: the heartbeat changes from 7F (pre-operational) to 05 (operational)"
send 000#0101
sleep 1.2
kill -TERM "$gw"; wait "$gw" || true
kill "$dump" 2>/dev/null || true
sleep 0.2
say "candump -t z -a vcan0 (time since start, data, ASCII)"
cat "$log"
