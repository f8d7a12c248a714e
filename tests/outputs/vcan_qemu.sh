#!/usr/bin/env bash
# SocketCAN for real: boots Debian 12's kernel under QEMU (TCG, no KVM needed) with a small initramfs,
# creates vcan0, runs the rhpos CAN publisher while candump (can-utils) logs, and compares what candump
# saw with what the publisher sent. A second phase takes vcan0 down and up under the publisher and
# checks it counts the failure, reopens, and that candump sees every frame sent after the reopen; a
# third sends CAN FD frames; a fourth injects a bus-off error frame and checks the reopen.
#
# usage: vcan_qemu.sh PUBLISHER WORK_DIR KERNEL_CACHE
#   PUBLISHER     the can_vcan_publisher executable (links rhpos_can)
#   WORK_DIR      scratch folder in the build tree, removed at the end
#   KERNEL_CACHE  the kernel folder of the test cache (tools/install-deps fills it)
# Needs: qemu-system-x86_64, busybox-static, cpio, iproute2, can-utils. Prints "VCAN-TEST: PASS" or FAIL.
set -euo pipefail

publisher=$(realpath "$1")
work=$(realpath -m "$2")
kernel_cache=$3
mkdir -p "$work"
trap 'rm -rf "$work"' EXIT  # the initramfs, its root and the console log: nothing is left behind

for tool in qemu-system-x86_64 cpio ip candump cansend; do
  command -v "$tool" >/dev/null || { echo "VCAN-TEST: FAIL: $tool not found (tools/install-deps installs it)"; exit 1; }
done
[[ -x /bin/busybox ]] || { echo "VCAN-TEST: FAIL: /bin/busybox (busybox-static) not found"; exit 1; }

# The kernel: tools/install-deps unpacks Debian 12's (the package linux-image-amd64 names) into
# KERNEL_CACHE/<package>/: vmlinuz and the CAN modules. Nothing is fetched here.
kdir=$(find "$kernel_cache" -mindepth 2 -maxdepth 2 -name vmlinuz -printf '%h\n' 2>/dev/null | sort | tail -n 1)
[[ -n "$kdir" ]] || { echo "VCAN-TEST: FAIL: no kernel in $kernel_cache (tools/install-deps unpacks Debian's there)"; exit 1; }
for m in can can-raw can-dev vcan; do
  [[ -f "$kdir/$m.ko" ]] || { echo "VCAN-TEST: FAIL: $kdir/$m.ko missing (rerun tools/install-deps)"; exit 1; }
done

# The initramfs: busybox, the modules, ip, candump, the publisher and their shared libraries.
root="$work/root"
rm -rf "$root" && mkdir -p "$root"/{bin,sbin,usr/bin,modules,proc,sys,dev,tmp}
cp /bin/busybox "$root/bin/busybox"
cp "$kdir"/*.ko "$root/modules/"
ip_bin=$(command -v ip)
candump_bin=$(command -v candump)
cansend_bin=$(command -v cansend)
cp "$ip_bin" "$root/sbin/ip"
cp "$candump_bin" "$root/usr/bin/candump"
cp "$cansend_bin" "$root/usr/bin/cansend"
cp "$publisher" "$root/can_vcan_publisher"
for b in "$ip_bin" "$candump_bin" "$cansend_bin" "$publisher"; do
  for lib in $(ldd "$b" | grep -o '/[^ ]*'); do
    mkdir -p "$root$(dirname "$lib")"
    cp -L "$lib" "$root$lib"
  done
done

cat > "$root/init" <<'EOF'
#!/bin/busybox sh
/bin/busybox --install -s /bin
export PATH=/bin:/sbin:/usr/bin
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
result() { echo "VCAN-TEST: $* (guest uptime $(cut -d" " -f1 /proc/uptime) s)"; poweroff -f; }
for m in can can-raw can-dev vcan; do insmod /modules/$m.ko || result "FAIL: insmod $m.ko"; done
ip link add dev vcan0 type vcan || result "FAIL: ip link add dev vcan0 type vcan"
ip link set dev vcan0 up || result "FAIL: ip link set dev vcan0 up"
untime() { sed 's/^([0-9.]*) //' "$1"; }

# Phase 1: 50 cycles (350 frames); candump must see exactly what was sent.
candump -L vcan0 > /tmp/seen1.log &
dump=$!
sleep 0.3
/can_vcan_publisher vcan0 50 /tmp/sent1.log || result "FAIL: publisher phase 1 exited $?"
sleep 0.3
kill -INT $dump; wait $dump
untime /tmp/seen1.log > /tmp/seen1.txt
sent1=$(wc -l < /tmp/sent1.log); seen1=$(wc -l < /tmp/seen1.txt)
echo "vcan: phase 1 sent $sent1 frames, candump saw $seen1"
cmp -s /tmp/sent1.log /tmp/seen1.txt || { diff /tmp/sent1.log /tmp/seen1.txt | head -n 20; result "FAIL: phase 1 candump differs"; }
[ "$sent1" -eq 350 ] || result "FAIL: phase 1 sent $sent1 frames, expected 350"

# Phase 2: vcan0 goes down and up under the publisher. candump stops on ENETDOWN; restart it.
( while :; do candump -L vcan0 >> /tmp/seen2.log 2>/dev/null; sleep 0.01; done ) &
loop=$!
sleep 0.3
/can_vcan_publisher vcan0 40 /tmp/sent2.log --bounce || result "FAIL: publisher phase 2 exited $?"
sleep 0.3
kill $loop; killall -INT candump; sleep 0.1
untime /tmp/seen2.log > /tmp/seen2.txt
sent2=$(wc -l < /tmp/sent2.log); seen2=$(wc -l < /tmp/seen2.txt)
echo "vcan: phase 2 sent $sent2 frames around a down/up, candump saw $seen2"
cmp -s /tmp/sent2.log /tmp/seen2.txt || { diff /tmp/sent2.log /tmp/seen2.txt | head -n 20; result "FAIL: phase 2 candump differs"; }
# Phase 3: CAN FD frames on an FD-capable vcan (MTU 72).
ip link set dev vcan0 down && ip link set dev vcan0 mtu 72 && ip link set dev vcan0 up || result "FAIL: vcan0 mtu 72"
candump -L vcan0 > /tmp/seen3.log &
dump=$!
sleep 0.3
/can_vcan_publisher vcan0 10 /tmp/sent3.log --fd || result "FAIL: publisher phase 3 exited $?"
sleep 0.3
kill -INT $dump; wait $dump
untime /tmp/seen3.log > /tmp/seen3.txt
sent3=$(wc -l < /tmp/sent3.log); seen3=$(wc -l < /tmp/seen3.txt)
echo "vcan: phase 3 sent $sent3 CAN FD frames, candump saw $seen3"
cmp -s /tmp/sent3.log /tmp/seen3.txt || { diff /tmp/sent3.log /tmp/seen3.txt | head -n 20; result "FAIL: phase 3 candump differs"; }
# Phase 4: a bus-off error frame (CAN_ERR_FLAG | CAN_ERR_BUSOFF) injected by cansend from another
# socket; the publisher must count it, close, and reopen.
ip link set dev vcan0 down && ip link set dev vcan0 mtu 16 && ip link set dev vcan0 up || result "FAIL: vcan0 mtu 16"
/can_vcan_publisher vcan0 20 /tmp/sent4.log --bus-off > /tmp/pub4.log 2>&1 &
pub=$!
sleep 0.5
cansend vcan0 20000040#0000000000000000 || result "FAIL: cansend of the bus-off error frame"
wait $pub || { cat /tmp/pub4.log; result "FAIL: publisher phase 4 (bus-off)"; }
cat /tmp/pub4.log
echo "vcan: phase 4 bus-off counted and reopened"
result "PASS: candump saw all $sent1 + $sent2 + $sent3 frames exactly as sent; down/up and bus-off detected and reopened; CAN FD sent"
EOF
chmod +x "$root/init"
(cd "$root" && find . | cpio -o -H newc --quiet) | gzip -1 > "$work/initramfs.gz"

# TCG on purpose: CI runners have no /dev/kvm. -no-reboot turns a panic into an exit.
log="$work/console.log"
timeout 240 qemu-system-x86_64 -accel tcg -m 512M -nographic -no-reboot -nic none \
  -kernel "$kdir/vmlinuz" -initrd "$work/initramfs.gz" \
  -append "console=ttyS0 panic=-1 quiet loglevel=3" < /dev/null > "$log" 2>&1 || true
tr -d '\r' < "$log" | grep -E '^(vcan|VCAN-TEST|can_vcan_publisher)' || true
if grep -q 'VCAN-TEST: PASS' "$log"; then
  exit 0
fi
grep -q 'VCAN-TEST: FAIL' "$log" || { echo "VCAN-TEST: FAIL: no result from the guest; console:"; tail -n 30 "$log"; }
exit 1
