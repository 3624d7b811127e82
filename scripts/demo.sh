#!/usr/bin/env bash
# make demo: preprocess the bundled CT chest into a brick file, describe it, and
# render the keyframed fly-through of samples/flythrough.lua into out/flythrough.
set -euo pipefail
lodcast=${1:-build/lodcast}
input=samples/data/ct-chest-256x256x133-u8/LIDC2.mha
mkdir -p out
"$lodcast" prep "$input" -o out/ct-chest.lcv
"$lodcast" info out/ct-chest.lcv
"$lodcast" samples/flythrough.lua out/flythrough
