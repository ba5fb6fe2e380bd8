#!/usr/bin/env bash
# Same output from two fnt binaries: builds every rule file and example (on 1 and 2
# threads, and with --instancing never), the district on its lots, every şadırvan preset
# and the 16x city with both, and compares the files byte for byte. For a change that
# must not change what fnt writes (a speed-up, a refactoring):
#
#     cp target/release/fnt /tmp/fnt-old      # before the change
#     cargo build --release && tools/same-bytes.sh /tmp/fnt-old target/release/fnt
#
# Prints each build that differs (or whose exit code differs) and a count; exits 1 if
# any differ, 2 on bad usage.
set -u
if [ $# -ne 2 ] || [ ! -x "$1" ] || [ ! -x "$2" ]; then
  echo "usage: tools/same-bytes.sh OLD_FNT NEW_FNT (two fnt binaries)" >&2
  exit 2
fi
old=$(realpath "$1"); new=$(realpath "$2")
cd "$(dirname "$0")/.."
d=$(mktemp -d "${TMPDIR:-/tmp}/same-bytes.XXXXXX")
trap 'rm -rf "$d"' EXIT
export FNT_CACHE_DIR="$d/cache"
n=0; fails=0
run() { # name, then the build's arguments
  local name=$1; shift
  "$old" build "$@" -o "$d/old-$name.glb" -q --no-cache >/dev/null 2>&1; local ro=$?
  "$new" build "$@" -o "$d/new-$name.glb" -q --no-cache >/dev/null 2>&1; local rn=$?
  n=$((n + 1))
  if [ $ro != $rn ] || ! cmp -s "$d/old-$name.glb" "$d/new-$name.glb"; then
    echo "differs: $name (exit $ro / $rn): fnt build $*"
    fails=$((fails + 1))
  fi
}
for f in rules/*.fnt examples/*.fnt; do
  b=$(basename "$f" .fnt)
  [ "$b" = district ] && continue # built on its lots below
  for t in 1 2; do run "$b-t$t" "$f" --threads $t; done
  run "$b-never" "$f" --instancing never
done
run district examples/district.fnt --lots examples/lots.geojson
for p in $("$old" params rules/shadirvan.fnt --json | node -e 'let s="";process.stdin.on("data",d=>s+=d).on("end",()=>console.log(JSON.parse(s).presets.map(p=>p.name).join(" ")))'); do
  run "shadirvan-$p" rules/shadirvan.fnt --preset "$p" --threads 2
done
run city16 examples/city.fnt --set blocks_x=84 --set blocks_z=80 --max-shapes 10000000 --max-memory 4G --textures none --threads 2
echo "$n builds compared, $fails differ"
[ $fails = 0 ]
