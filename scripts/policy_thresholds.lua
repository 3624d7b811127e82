-- The useful threshold range of each LOD policy (tf, view, hybrid) on the
-- bundled CT chest (or another volume), for docs/LUA.md: for thresholds a factor of ten apart,
-- the share of the drawn (not culled) blocks at L0 and at the coarsest level,
-- and the data reduction, with lodcast.select (metadata only, no rendering).
-- The range runs from the largest threshold that keeps nearly every drawn
-- block (>= 95 %) at L0 to the smallest that sends nearly every one to the
-- coarsest level.
--
--   lodcast scripts/policy_thresholds.lua [OUT_DIR] [SIZE] [TF] [INPUT]
--
-- OUT_DIR (default out) gets the brick file on the first run; SIZE (512) is
-- the image side the view and hybrid policies measure pixels in; TF
-- (ct-skin-bone) a preset; INPUT a volume file instead of the bundled CT chest
-- (samples/data), seen from -y with the whole volume in a 28 degree view, as
-- `lodcast render` does by default for a file without a named space. The chest is seen from the samples' front
-- view (samples/chest.lua).

local out_dir = arg[1] or "out"
local size = math.tointeger(tonumber(arg[2] or "512"))
local tf = arg[3] or "ct-skin-bone"
local input = arg[4]
assert(size and size >= 1, "SIZE must be a positive integer")

local here = lodcast.files.dirname(arg[0])
package.path = here .. "/../samples/?.lua;" .. package.path
local measure = dofile(here .. "/measure.lua")
local vol, camera, name
if input then
  name = input:match("([^/]+)$"):gsub("%..*$", "")
  vol = lodcast.files.prepped(input, out_dir .. "/" .. name .. ".lcv")
  local c, r = measure.centre_radius(vol)
  camera = lodcast.camera{eye = {c[1], c[2] - r / math.sin(math.rad(14)), c[3]}, target = c, up = {0, 0, 1}, fov = 28}
else
  local chest = require "chest"
  name = "CT chest"
  vol = chest.open(out_dir)
  local eye, centre, up = chest.front_view(vol)
  camera = lodcast.camera{eye = eye, target = centre, up = up, fov = 28}
end
local coarsest = vol.nlevels - 1
local NEARLY = 0.95

print(string.format("%s %dx%dx%d, %d blocks of %d^3, %d levels; %s, %dx%d", name,
                    vol.dims[1], vol.dims[2], vol.dims[3], vol.nblocks, vol.block, vol.nlevels, tf, size, size))
for _, policy in ipairs{"tf", "view", "hybrid"} do
  print(string.format("\n%-7s %10s %7s %7s %7s %10s", policy, "threshold", "culled", "L0", "L" .. coarsest,
                      "reduction"))
  local fine, coarse -- the ends of the useful range
  for e = -18, 8 do -- half decades
    local threshold = 10.0 ^ (e / 2)
    local sel = lodcast.select(vol, {camera = camera, tf = tf, width = size, height = size, policy = policy,
                                     threshold = threshold})
    local drawn = vol.nblocks - sel.culled
    local l0, lc = sel.blocks_per_level[0] / drawn, sel.blocks_per_level[coarsest] / drawn
    if l0 >= NEARLY then fine = threshold end
    if lc >= NEARLY and not coarse then coarse = threshold end
    print(string.format("%-7s %10.1e %7d %6.1f%% %6.1f%% %9.2f:1", "", threshold, sel.culled, 100 * l0, 100 * lc,
                        sel.data_reduction))
  end
  print(string.format("%s: useful range %s .. %s (default %g)", policy, fine and string.format("%.1e", fine) or "-",
                      coarse and string.format("%.1e", coarse) or "-", ({tf = 1e-4, view = 1, hybrid = 1e-3})[policy]))
end
