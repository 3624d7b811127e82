#!/usr/bin/env bash
# make demo: preprocess the bundled CT chest into a brick file and describe it.
# (Until the renderer lands, this is the main job: the on-disk half of the pipeline.)
set -euo pipefail
lodcast=${1:-build/lodcast}
input=samples/data/ct-chest-256x256x133-u8/LIDC2.mha
mkdir -p out
"$lodcast" prep "$input" -o out/ct-chest.lcv
"$lodcast" info out/ct-chest.lcv
