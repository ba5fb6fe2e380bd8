#!/usr/bin/env bash
# Renders a .glb to a PNG with f3d under Xvfb, for looking at models and for the
# README's pictures:  tools/render.sh model.glb out.png [azimuth] [elevation]
# Needs Debian's f3d and xvfb (apt-get install -y f3d xvfb). f3d is a viewer, not a
# check: the Khronos validator (tools/validate.mjs) decides validity.
set -euo pipefail
in=$1 out=$2 az=${3:-35} el=${4:-20}
xvfb-run -a f3d --output="$out" --resolution=960,720 --camera-azimuth-angle="$az" \
  --camera-elevation-angle="$el" --ssao --tone-mapping --bg-color=0.86,0.89,0.93 "$in" >/dev/null 2>&1 \
  || xvfb-run -a f3d --output="$out" --resolution=960,720 --camera-azimuth-angle="$az" \
       --camera-elevation-angle="$el" "$in"
