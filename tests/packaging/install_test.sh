#!/usr/bin/env bash
# The package installed as an operator would: builds the .deb of this build (cpack), unpacks a fresh
# Debian 12 root (debootstrap minbase, made by tools/install-deps), and in it, offline:
#   dpkg -i    the programs, the unit, the user rhpos in dialout, the conffile are there, and
#              `rhposd --check` of the installed configuration passes, as the user rhpos too;
#              `rhpos` draws a plot with its text in DejaVu Sans (the font the package depends on);
#   dpkg -r    the programs and the unit are gone, the edited conffile and the user stay;
#   dpkg -P    nothing is left: the root's files, users and groups are as before the install.
# usage: install_test.sh BUILD_DIR ROOT_TAR RHPOSD_PATH CONFIG_FILE UNIT_DIR
set -euo pipefail
build=$(realpath "$1") root_tar=$2 rhposd=$3 config=$4 unit_dir=$5
fail() { echo "INSTALL-TEST: FAIL: $*"; exit 1; }
[[ $(id -u) -eq 0 ]] || fail "needs root (chroot, dpkg into a root of its own)"
[[ -f "$root_tar" ]] || fail "no Debian 12 root at $root_tar (tools/install-deps makes it with debootstrap)"

work=$(mktemp -d /tmp/rhpos-install-test.XXXXXX)
cleanup() {
  for m in proc dev; do umount "$work/root/$m" 2>/dev/null || true; done
  rm -rf "$work"
}
trap cleanup EXIT

# The package of this build.
(cd "$build" && cpack -G DEB -B "$work/cpack" >"$work/cpack.log" 2>&1) || { cat "$work/cpack.log"; fail "cpack failed"; }
deb=$(ls "$work"/cpack/rhpos_*.deb 2>/dev/null | head -n 1)
[[ -n "$deb" ]] || fail "cpack made no .deb"
echo "package: $(basename "$deb"), $(stat -c %s "$deb") bytes"
dpkg-deb --info "$deb" | sed -n 's/^ \(Depends\|Architecture\|Version\):/  \1:/p'
contents=$(dpkg-deb --contents "$deb") conffiles=$(dpkg-deb --ctrl-tarfile "$deb" | tar -xO ./conffiles)
grep -q " \.$config$" <<<"$contents" || fail "the package has no $config"
grep -qx "$config" <<<"$conffiles" || fail "$config is not a conffile"

mkdir "$work/root"
tar -C "$work/root" -xf "$root_tar"
cp "$deb" "$work/root/tmp/rhpos.deb"
mount -t proc proc "$work/root/proc"
mount --bind /dev "$work/root/dev"
in_root() { chroot "$work/root" /usr/bin/env -i PATH=/usr/sbin:/usr/bin:/sbin:/bin "$@"; }
# The state to come back to: every file outside the package database and logs, users and groups
# (the contents of passwd, group, shadow, gshadow; their backups passwd- ... are rewritten by any
# useradd or userdel and so are left out).
snapshot() {
  (cd "$work/root" && find . -xdev \( -path ./proc -o -path ./dev -o -path ./tmp -o -path ./var/lib/dpkg \
     -o -path ./var/log -o -path ./var/cache/debconf -o -path ./run \) -prune -o -print | sort |
     grep -Ev '^\./etc/(passwd|group|shadow|gshadow)-$')
  cat "$work/root/etc/passwd" "$work/root/etc/group" "$work/root/etc/shadow" "$work/root/etc/gshadow"
}
snapshot > "$work/before"

# Install.
in_root dpkg -i /tmp/rhpos.deb > "$work/dpkg-i.log" 2>&1 || { cat "$work/dpkg-i.log"; fail "dpkg -i failed"; }
for f in "$rhposd" "$(dirname "$rhposd")/rhpos" "$config" "$unit_dir/rhposd.service" \
         /usr/lib/sysusers.d/rhpos.conf /usr/share/doc/rhpos/README.md /usr/share/doc/rhpos/docs/rhpos.dbc \
         /usr/share/doc/rhpos/docs/modbus-registers.csv /usr/share/doc/rhpos/copyright; do
  [[ -e "$work/root$f" ]] || fail "not installed: $f"
done
in_root getent passwd rhpos >/dev/null || fail "no user rhpos after install"
in_root id -nG rhpos | tr ' ' '\n' | grep -qx dialout || fail "user rhpos is not in dialout"
grep -q "^ExecStart=$rhposd --config $config$" "$work/root$unit_dir/rhposd.service" || fail "the unit does not start $rhposd"
in_root "$rhposd" --version || fail "rhposd --version"
in_root "$rhposd" --config "$config" --check > "$work/check.log" 2>&1 || { cat "$work/check.log"; fail "rhposd --check of $config"; }
echo "installed: rhposd --check $config: $(head -n 1 "$work/check.log")"
in_root setpriv --reuid=rhpos --regid=rhpos --init-groups "$rhposd" --config "$config" --check >/dev/null 2>&1 ||
  fail "rhposd --check as the user rhpos"

# The tool's plots with only the package's Depends: cairo asks fontconfig for "sans-serif", which must
# be DejaVu Sans (FC_DEBUG=1 makes fontconfig print the file it matched). As the user rhpos with its
# HOME in /tmp, so fontconfig's cache goes there and not into the root's /var/cache.
rhpos_tool="$(dirname "$rhposd")/rhpos"
as_rhpos=(setpriv --reuid=rhpos --regid=rhpos --init-groups env HOME=/tmp/rhpos-home)
# The installed configuration is the paper rig's (the tool's built-in default points into the source tree).
in_root "${as_rhpos[@]}" "$rhpos_tool" simulate s-curve --config "$config" --out /tmp/plot-run --duration 2 \
  > "$work/simulate.log" 2>&1 ||
  { tail -n 20 "$work/simulate.log"; fail "rhpos simulate in the root"; }
in_root "${as_rhpos[@]}" FC_DEBUG=1 "$rhpos_tool" inspect /tmp/plot-run --plot /tmp/plot-run/inspect.png \
  > "$work/inspect.log" 2>&1 || { tail -n 20 "$work/inspect.log"; fail "rhpos inspect (a plot) in the root"; }
font=$(grep -o 'file: "[^"]*"' "$work/inspect.log" | head -n 1 || true)
[[ "$font" == *DejaVuSans.ttf* ]] || fail "the plots' text is not set in DejaVu Sans: fontconfig matched ${font:-no font file}"
plot_bytes=$(stat -c %s "$work/root/tmp/plot-run/inspect.png" 2>/dev/null || echo 0)
[[ $plot_bytes -gt 10000 ]] || fail "rhpos inspect wrote no plot (inspect.png: $plot_bytes bytes)"
echo "plots: inspect.png $plot_bytes bytes, text in $font"

# Remove: the programs go, the (edited) conffile, the user and the black box's recordings stay.
# (systemd makes /var/lib/rhpos, the unit's StateDirectory, when the service starts; it does not
# run here, so the folder is made as it would have.)
mkdir -p "$work/root/var/lib/rhpos/blackbox/rhposd-000001-20261221T120000Z"
echo "recorded" > "$work/root/var/lib/rhpos/blackbox/rhposd-000001-20261221T120000Z/manifest.yaml"
echo "# commissioned" >> "$work/root$config"
in_root dpkg -r rhpos > "$work/dpkg-r.log" 2>&1 || { cat "$work/dpkg-r.log"; fail "dpkg -r failed"; }
[[ ! -e "$work/root$rhposd" ]] || fail "$rhposd left after remove"
[[ ! -e "$work/root$unit_dir/rhposd.service" ]] || fail "the unit left after remove"
grep -q "# commissioned" "$work/root$config" || fail "remove did not keep the edited conffile"
[[ -e "$work/root/var/lib/rhpos/blackbox" ]] || fail "remove did not keep the black box's recordings"

# Purge: nothing left.
in_root dpkg -P rhpos > "$work/dpkg-P.log" 2>&1 || { cat "$work/dpkg-P.log"; fail "dpkg -P failed"; }
in_root dpkg-query -W rhpos >/dev/null 2>&1 && fail "dpkg still knows rhpos after purge"
snapshot > "$work/after"
if ! diff -u "$work/before" "$work/after" > "$work/diff"; then
  cat "$work/diff"
  fail "install, remove and purge left the root changed (diff above)"
fi
echo "INSTALL-TEST: PASS: installed, --check passed, removed, purged; the root is as before"
