-- A level-of-detail policy written in Lua, compared with the built-in hybrid on
-- the bundled CT chest: at matched data reductions (4:1, 8:1, 16:1), each
-- policy's selection is rendered and measured against the CPU reference.
--
--   lodcast samples/lod_policy.lua [OUT]
--
-- OUT defaults to out/lod_policy.png (a labelled sheet: reference / hybrid /
-- custom, one row per reduction); the brick file ct-chest.lcv is made beside it
-- on the first run. The table on stdout gives, per policy and reduction: the
-- threshold that reaches it, the reduction reached, blocks per level, the CIE76
-- Delta E against the reference (mean, p99, max over the image, and the mean over
-- its central quarter, the part the custom policy favours) and the selection's time.
--
-- The custom policy is the hybrid one (TF significance zeta times the data's RMS
-- error times the voxel's screen size) with a bias toward the middle of the view:
-- a block's error counts up to CENTRE_BIAS times more on the view axis, falling
-- off to 1x at the edge of the field of view. Both policies are matched on data
-- reduction by bisection on their threshold (lodcast.select is cheap: no voxel is
-- read), so the comparison is error at equal bytes.

local sheet = lodcast.sheet
local format = string.format

local out = arg[1] or "out/lod_policy.png"
local SIZE = 256
local TF = "ct-skin-bone"
local FOV = 28
local REDUCTIONS = {4, 8, 16}
local CENTRE_BIAS = 4

package.path = lodcast.files.dirname(arg[0]) .. "/?.lua;" .. package.path
local chest = require "chest"
local out_dir = lodcast.files.dirname(out)

local vol = chest.open(out_dir)

local eye, centre, up = chest.front_view(vol)
local camera = lodcast.camera{eye = eye, target = centre, up = up, fov = FOV}

-- The view axis, for the centre bias.
local axis, len = {}, 0
for i = 1, 3 do
  axis[i] = centre[i] - eye[i]
  len = len + axis[i] ^ 2
end
for i = 1, 3 do axis[i] = axis[i] / math.sqrt(len) end
local half_fov = math.rad(FOV / 2)

-- The custom policy, called once per block with its metadata: index, grid_position,
-- centre, min, max, mean, histogram, rms (by level from 0), distance, screen_size,
-- in_view, class and zeta; ctx has nlevels, nblocks and threshold. It returns a
-- level, or nil to cull the block.
local function centre_weighted(block, ctx)
  if block.class == "transparent" or not block.in_view then return nil end -- culled
  if block.class == "homogeneous" then return ctx.nlevels - 1 end           -- one value shows it
  -- angle off the view axis, 0 on it and 1 at the top edge of the view
  local cosine = 0
  for i = 1, 3 do cosine = cosine + (block.centre[i] - eye[i]) * axis[i] end
  local off = math.acos(math.min(1, cosine / block.distance)) / half_fov
  local weight = 1 + (CENTRE_BIAS - 1) * math.max(0, 1 - off) ^ 2
  local error_per_level = weight * block.zeta * block.screen_size
  local k = ctx.nlevels - 1
  while k > 0 and error_per_level * block.rms[k] * 2 ^ k > ctx.threshold do k = k - 1 end
  return k
end

local function select(policy, threshold)
  return lodcast.select(vol, {camera = camera, tf = TF, width = SIZE, height = SIZE, policy = policy,
                              threshold = threshold})
end

-- The smallest threshold (to 0.1 %) whose selection reaches `target`:1; the
-- reduction only grows with the threshold.
local function threshold_for(policy, target)
  local lo, hi = -10, 3 -- log10 of the threshold
  for _ = 1, 44 do
    local mid = (lo + hi) / 2
    if select(policy, 10 ^ mid).data_reduction < target then lo = mid else hi = mid end
  end
  return 10 ^ hi
end

-- The central SIZE/2 x SIZE/2 of an image (blit clips).
local function middle(img)
  local crop = lodcast.image.new(SIZE // 2, SIZE // 2, {0, 0, 0})
  crop:blit(img, -SIZE // 4, -SIZE // 4)
  return crop
end

local reference = assert(lodcast.reference(vol, {camera = camera, tf = TF, width = SIZE, height = SIZE}))
print(format("reference (CPU, L0, double precision): %.0f ms", reference.stats.ms.total))
local renderer = lodcast.renderer{width = SIZE, height = SIZE}
print(format("renderer: %s, %dx%d, %s, %d blocks of %d^3", renderer.device, SIZE, SIZE, TF, vol.nblocks, vol.block))

local policies = {{name = "hybrid", policy = "hybrid"}, {name = "custom", policy = centre_weighted}}
local level_head = {}
for k = 0, vol.nlevels - 1 do level_head[#level_head + 1] = format("%5s", "L" .. k) end
print(format("\n%-7s %6s %11s %9s %s %6s %8s %8s %8s %9s %9s", "policy", "target", "threshold", "reduction",
             table.concat(level_head, " "), "culled", "dE mean", "dE p99", "dE max", "dE middle", "select ms"))
local reference_middle = middle(reference)

local images, labels = {}, {}
for _, target in ipairs(REDUCTIONS) do
  images[#images + 1] = reference
  labels[#labels + 1] = format("reference (L0)\n%d:1 row", target)
  for _, p in ipairs(policies) do
    local threshold = threshold_for(p.policy, target)
    -- time the selection as the median of a few runs
    local sel, times = nil, {}
    for r = 1, 5 do
      sel = select(p.policy, threshold)
      times[r] = sel.ms
    end
    table.sort(times)
    local img = renderer:render(vol, {camera = camera, tf = TF, levels = sel.levels})
    local d = lodcast.diff(img, reference).de76
    local dm = lodcast.diff(middle(img), reference_middle).de76
    local per_level = {}
    for k = 0, vol.nlevels - 1 do per_level[#per_level + 1] = format("%5d", sel.blocks_per_level[k]) end
    print(format("%-7s %5d:1 %11.4g %8.2f:1 %s %6d %8.3f %8.3f %8.3f %9.3f %9.3f", p.name, target, threshold,
                 sel.data_reduction, table.concat(per_level, " "), sel.culled, d.mean, d.p99, d.max, dm.mean,
                 times[3]))
    images[#images + 1] = img
    labels[#labels + 1] = format("%s %.1f:1\ndE76 mean %.2f p99 %.1f middle %.2f", p.name, sel.data_reduction, d.mean,
                                 d.p99, dm.mean)
  end
end

assert(sheet{images = images, labels = labels, columns = 3, label_scale = 1,
             title = "CT chest: reference / hybrid / centre-weighted Lua policy at equal data reduction"}:save(out))
print("wrote " .. out)
