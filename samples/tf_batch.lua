-- Transfer functions in the data's own units: a CT abdomen in Hounsfield units
-- with HU presets and radiology-style windows, and the bundled u8 chest (which
-- has no units) with fraction and percentile presets; one view each, tiled into
-- one labelled contact sheet, and each HU TF drawn over the abdomen's histogram.
--
--   lodcast samples/tf_batch.lua [OUT]
--
-- OUT defaults to out/tf_batch.png, the plots go to OUT with _plots before .png;
-- the brick files ct-abdomen.lcv and ct-chest.lcv are made beside it on the
-- first run. TF points without raw= are in HU on the abdomen (vol.units is
-- "HU") and fractions of the range on the chest.

local sheet = lodcast.sheet
local tf = lodcast.tf

local out = arg[1] or "out/tf_batch.png"
local plots_out = out:gsub("%.png$", "") .. "_plots.png"
local SIZE = 192

package.path = lodcast.files.dirname(arg[0]) .. "/?.lua;" .. package.path
local abdomen, chest = require "abdomen", require "chest"
local out_dir = lodcast.files.dirname(out)

local ct, cx = abdomen.open(out_dir), chest.open(out_dir)
assert(ct.units == "HU" and cx.units == "none", "the abdomen is in HU, the chest has no units")

-- Every point with a value >= from moved by dv (kept in order).
local function shift(points, from, dv)
  local moved, prev = {}, -math.huge
  for i, p in ipairs(points) do
    local v = math.max(p[1] >= from and p[1] + dv or p[1], prev)
    moved[i], prev = {v, p[2], p[3], p[4], p[5]}, v
  end
  return moved
end

local abdomen_tfs = {
  {"ct-skin-bone (HU preset)", "ct-skin-bone"},
  {"ct-bone (HU preset)", "ct-bone"},
  {"ct-soft-tissue (HU preset)", "ct-soft-tissue"},
  {"ct-vessels (HU preset)", "ct-vessels"},
  {"bone from 0 HU (ct-bone -150)", tf(shift(tf.preset("ct-bone", ct).points, 0, -150))},
  {"window L300 W200 grey", tf.window{center = 300, width = 200, opacity = 0.6}},
  {"window L500 W800 magma", tf.window{center = 500, width = 800, colormap = "magma", opacity = 0.8}},
  {"soft-tissue window, viridis", tf.window{window = "soft-tissue", colormap = "viridis", opacity = {0, 0.06}}},
}
-- On the chest the same kind of TF is in fractions of 0..255 (no units).
local chest_tfs = {
  {"chest: ct-skin-bone (fractions)", "ct-skin-bone"},
  {"chest: auto-skin-bone (percentiles)", "auto-skin-bone"},
  {"chest: ct-bone +0.15", tf(shift(tf.preset("ct-bone").points, 0.5, 0.15))},
  {"chest: heart red, bone faint", tf{
    {0.00, 0, 0, 0, 0}, {0.40, 0.8, 0.1, 0.1, 0}, {0.46, 0.9, 0.15, 0.12, 0.25},
    {0.54, 0.95, 0.25, 0.2, 0.25}, {0.58, 1.0, 1.0, 1.0, 0.0}, {0.70, 1.0, 1.0, 1.0, 0.04},
    {1.00, 1.0, 1.0, 1.0, 0.12},
  }},
}

-- Each from the front, a little to the side (abdomen.lua, chest.lua).
local ct_camera = abdomen.front_camera(ct)
local eye, centre, up = chest.front_view(cx)
local chest_camera = lodcast.camera{eye = eye, target = centre, up = up, fov = 28}

local renderer = lodcast.renderer{width = SIZE, height = SIZE}
local images, labels, plots, plot_labels = {}, {}, {}, {}
local function render(vol, camera, v)
  local img = renderer:render(vol, {camera = camera, tf = v[2]})
  images[#images + 1], labels[#labels + 1] = img, v[1]
  print(string.format("%2d  %-36s %7.1f ms", #images, v[1], img.stats.ms.total))
end
for _, v in ipairs(abdomen_tfs) do
  render(ct, ct_camera, v)
  plots[#plots + 1] = lodcast.tfplot(ct, v[2], {width = 320, height = 170, range = {-1100, 1600}})
  plot_labels[#plot_labels + 1] = v[1]
end
for _, v in ipairs(chest_tfs) do render(cx, chest_camera, v) end
assert(sheet{images = images, labels = labels, columns = 4, label_scale = 1,
             title = "TFs in the data's units: CT abdomen in HU (rows 1-2), u8 CT chest without units (row 3)"}:save(out))
print("wrote " .. out)
assert(sheet{images = plots, labels = plot_labels, columns = 4, label_scale = 1,
             title = "The abdomen's TFs over its histogram (HU, log counts)"}:save(plots_out))
print("wrote " .. plots_out)
