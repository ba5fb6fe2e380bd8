#!/bin/sh
# Draws examples/textures/bricks.jpg, the brick texture of examples/textured_facade.fnt.
# The pattern is drawn by `bricks()` in tests/textures_image.rs (a running bond of eight
# courses, each brick its own shade), so the image has no licence but the crate's; the
# test `the_example_bricks_are_drawn_by_this_file` checks the committed file against it.
set -e
cd "$(dirname "$0")/.."
FNT_BLESS=1 cargo test --release --test textures_image the_example_bricks_are_drawn_by_this_file
