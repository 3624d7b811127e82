-- Eight transfer functions on the bundled CT chest, one view, tiled into one
-- labelled contact sheet.
--
--   lodcast samples/tf_batch.lua [OUT]
--
-- OUT defaults to out/tf_batch.png; the brick file ct-chest.lcv is made beside
-- it on the first run. Three presets, then variations built from them with
-- lodcast.tf{...}: the bone threshold moved down and up, the skin recoloured,
-- the opacity scaled, and a hand-made TF that picks out the heart.

local sheet = lodcast.sheet

local out = arg[1] or "out/tf_batch.png"
local SIZE = 192

package.path = lodcast.files.dirname(arg[0]) .. "/?.lua;" .. package.path
local chest = require "chest"
local out_dir = lodcast.files.dirname(out)

local vol = chest.open(out_dir)

---------------------------------------------------------------------------
-- Variations of a TF's points {value, r, g, b, a}, each a new list.

local function points_of(name) return lodcast.tf.preset(name).points end

local function clamp01(x) return math.max(0, math.min(1, x)) end

-- Every point with a value >= from moves by dv (kept in [0, 1] and in order).
local function shift(points, from, dv)
  local out, prev = {}, 0
  for i, p in ipairs(points) do
    local v = p[1] >= from and clamp01(p[1] + dv) or p[1]
    v = math.max(v, prev)
    out[i], prev = {v, p[2], p[3], p[4], p[5]}, v
  end
  return out
end

-- Opacity times k (clamped to 1).
local function scale_opacity(points, k)
  local out = {}
  for i, p in ipairs(points) do out[i] = {p[1], p[2], p[3], p[4], clamp01(p[5] * k)} end
  return out
end

-- The colour of the points with values in [lo, hi] replaced by rgb.
local function recolour(points, lo, hi, rgb)
  local out = {}
  for i, p in ipairs(points) do
    if p[1] >= lo and p[1] <= hi then out[i] = {p[1], rgb[1], rgb[2], rgb[3], p[5]}
    else out[i] = {p[1], p[2], p[3], p[4], p[5]} end
  end
  return out
end

local skin_bone = points_of("ct-skin-bone")
local variations = {
  {"ct-skin (preset)", lodcast.tf.preset("ct-skin")},
  {"ct-bone (preset)", lodcast.tf.preset("ct-bone")},
  {"ct-skin-bone (preset)", lodcast.tf.preset("ct-skin-bone")},
  {"bone threshold -0.12", lodcast.tf(shift(points_of("ct-bone"), 0.5, -0.12))},
  {"bone threshold +0.15", lodcast.tf(shift(points_of("ct-bone"), 0.5, 0.15))},
  {"skin coloured blue", lodcast.tf(recolour(skin_bone, 0.2, 0.5, {0.35, 0.6, 1.0}))},
  {"opacity x4", lodcast.tf(scale_opacity(skin_bone, 4))},
  -- Soft tissue of the heart and great vessels (~0.47..0.53 here) in red, bone faint.
  {"heart red, bone faint", lodcast.tf{
    {0.00, 0, 0, 0, 0}, {0.40, 0.8, 0.1, 0.1, 0}, {0.46, 0.9, 0.15, 0.12, 0.25},
    {0.54, 0.95, 0.25, 0.2, 0.25}, {0.58, 1.0, 1.0, 1.0, 0.0}, {0.70, 1.0, 1.0, 1.0, 0.04},
    {1.00, 1.0, 1.0, 1.0, 0.12},
  }},
}

-- From the front, a little to the side and above (chest.lua).
local eye, centre, up = chest.front_view(vol)
local camera = lodcast.camera{eye = eye, target = centre, up = up, fov = 28}

local renderer = lodcast.renderer{width = SIZE, height = SIZE}
local images, labels = {}, {}
for i, v in ipairs(variations) do
  local img = renderer:render(vol, {camera = camera, tf = v[2]})
  images[i], labels[i] = img, v[1]
  print(string.format("%d/%d  %-24s %7.1f ms", i, #variations, v[1], img.stats.ms.total))
end
assert(sheet{images = images, labels = labels, columns = 4, label_scale = 1,
             title = "CT chest: eight transfer functions"}:save(out))
print("wrote " .. out)
