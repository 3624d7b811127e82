-- TFs in the data's own units (src/histogram.c, src/tf.c, lua/lodcast/tf_helpers.lua):
-- the whole-volume histogram and percentiles, HU by default on a CT in HU and
-- fractions on data without units (through real renders), presets made for a
-- volume, tf.window, the colour maps' published end points, lodcast.tfplot.
-- Run as `lodcast tests/lua/test_tf_units.lua` from the repository root.

package.path = lodcast.files.dirname(arg[0]) .. "/?.lua;" .. package.path
local harness = require "harness"
local test, expect, expect_error = harness.test, harness.expect, harness.expect_error

local DATA, TMP = harness.data, harness.scratch("tf_units")
local SIZE = 64

local ct = lodcast.files.prepped(DATA .. "/ct-abdomen-122x101x112-i32/example_ct.nii.gz", TMP .. "/abdomen.lcv")
local chest = lodcast.files.prepped(DATA .. "/ct-chest-256x256x133-u8/LIDC2.mha", TMP .. "/chest.lcv")
local head = lodcast.files.prepped(DATA .. "/ct-head-64x64x93-i16/quarter.nhdr", TMP .. "/head.lcv")
local renderer = lodcast.renderer{width = SIZE, height = SIZE}

-- A camera on the whole volume from +y, around its world centre.
local function front(vol)
  local c, half_y = vol.center, (vol.bounds[2][2] - vol.bounds[1][2]) / 2
  return lodcast.camera{eye = {c[1], c[2] + 4 * half_y + 600, c[3]}, target = c, up = {0, 0, 1}, fov = 30}
end

local function render(vol, tf) return renderer:render(vol, {camera = front(vol), tf = tf}) end

-- Pixels brighter than 40 of 255 in red, green or blue.
local function lit(img)
  local n = 0
  for y = 0, img.height - 1 do
    for x = 0, img.width - 1 do
      local r, g, b = img:pixel(x, y)
      if math.max(r, g, b) > 40 then n = n + 1 end
    end
  end
  return n
end

local function same(a, b) return lodcast.diff(a, b).de76.max == 0 end

-- The TF's RGBA at value v (its own scale), linear between points, held beyond the ends.
local function eval(tf, v)
  local p = tf.points
  if v <= p[1][1] then return p[1] end
  for i = 2, #p do
    if v <= p[i][1] then
      local a, b = p[i - 1], p[i]
      local t = b[1] > a[1] and (v - a[1]) / (b[1] - a[1]) or 1
      local out = {v}
      for c = 2, 5 do out[c] = a[c] + t * (b[c] - a[c]) end
      return out
    end
  end
  return p[#p]
end

test("vol.units: HU on the int32 abdomen, none on u8 and on the head with air at 0", function()
  expect(ct.units == "HU", "abdomen: %s", ct.units)
  expect(chest.units == "none" and head.units == "none", "chest %s, head %s", chest.units, head.units)
end)

test("vol:histogram sums to the voxel count, edges in input units", function()
  for _, vol in ipairs{ct, chest, head} do
    local counts, edges = vol:histogram()
    local sum = 0
    for _, c in ipairs(counts) do sum = sum + c end
    expect(sum == vol.dims[1] * vol.dims[2] * vol.dims[3], "%s: %d of %d voxels", vol.path, sum,
           vol.dims[1] * vol.dims[2] * vol.dims[3])
    expect(#counts == 32 and #edges == 33, "%s: %d bins, %d edges", vol.path, #counts, #edges)
    expect(edges[1] == vol.range[1] and edges[33] > vol.range[2], "%s: edges %g .. %g, range %g .. %g", vol.path,
           edges[1], edges[33], vol.range[1], vol.range[2])
    for i = 2, #edges do expect(edges[i] >= edges[i - 1], "%s: edge %d decreases", vol.path, i) end
    local c8, e8 = vol:histogram(8)
    expect(#c8 == 8 and #e8 == 9 and e8[9] == edges[33], "%s: 8 bins", vol.path)
    for j = 1, 8 do
      local merged = 0
      for i = 4 * j - 3, 4 * j do merged = merged + counts[i] end
      expect(c8[j] == merged, "%s: bin %d of 8 is %d, its 4 file bins %d", vol.path, j, c8[j], merged)
    end
  end
  expect_error(function() ct:histogram(33) end, {"33 bins", "32 per block", ct.path}, "more bins than the file")
  expect_error(function() ct:histogram(-1) end, "bins must be", "negative bins")
end)

test("vol:percentile: ordered, inside the range, air and soft tissue where HU puts them", function()
  local p1, p50, p99 = ct:percentile(1, 50, 99)
  expect(p1 <= p50 and p50 <= p99, "%g %g %g", p1, p50, p99)
  expect(p1 < -950 and p1 >= ct.range[1], "p1 %g is air", p1)
  expect(p99 > 100 and p99 < 1000, "p99 %g is bone", p99)
  expect(ct:percentile(0) == ct.range[1], "p0")
  expect_error(function() ct:percentile(101) end, "0..100", "p > 100")
  expect_error(function() ct:percentile() end, "at least one", "no p")
end)

-- Bone from 300 HU: white, opaque. Its points are in the data's units (no raw=).
local BONE = {{299, 1, 1, 1, 0}, {300, 1, 1, 1, 0.9}}

test("a TF point at 300 HU renders bone on the CT in HU (its default units)", function()
  local tf = lodcast.tf(BONE)
  expect(tf.units == "data" and tf.raw == false, "units %s", tf.units)
  local img = render(ct, tf)
  local bone = lit(img)
  expect(bone > SIZE * SIZE / 20, "%d of %d pixels show bone", bone, SIZE * SIZE)
  expect(same(img, render(ct, lodcast.tf{raw = true, table.unpack(BONE)})), "default is not input units on HU")
  local normalised = lodcast.tf{raw = false, table.unpack(BONE)}
  expect(normalised.units == "normalised", "raw = false: %s", normalised.units)
  expect(lit(render(ct, normalised)) == 0, "raw = false: 300 as a fraction of the range shows nothing")
  -- 1000 HU instead of 300 shows less: the TF really is read in HU
  local dense = lit(render(ct, lodcast.tf{{999, 1, 1, 1, 0}, {1000, 1, 1, 1, 0.9}}))
  expect(dense < bone / 2, "1000 HU shows %d pixels, 300 HU %d", dense, bone)
end)

test("data without units keeps the normalised default (u8 chest, head)", function()
  local points = {{0.55, 1, 1, 1, 0}, {0.6, 1, 1, 1, 0.9}}
  for _, vol in ipairs{chest, head} do
    local default = render(vol, lodcast.tf(points))
    expect(lit(default) > 0, "%s: the fraction TF shows something", vol.path)
    expect(same(default, render(vol, lodcast.tf{raw = false, table.unpack(points)})), "%s: default is not fractions",
           vol.path)
    expect(lit(render(vol, lodcast.tf(BONE))) == 0, "%s: 300 as a fraction shows nothing", vol.path)
  end
  -- the same points in input units do show on the chest (0..255): the units matter there
  expect(lit(render(chest, lodcast.tf{raw = true, {149, 1, 1, 1, 0}, {150, 1, 1, 1, 0.9}})) > 0, "raw on the chest")
end)

test("presets made for the volume: HU on the CT in HU, fractions elsewhere", function()
  local hu, fractions = lodcast.tf.preset("ct-bone", ct), lodcast.tf.preset("ct-bone")
  expect(hu.units == "input" and hu.points[2][1] == 150, "ct-bone on HU: %s at %g", hu.units, hu.points[2][1])
  expect(fractions.units == "normalised" and fractions.points[2][1] == 0.5, "ct-bone without a volume")
  expect(lodcast.tf.preset("ct-bone", chest).points[2][1] == 0.5, "ct-bone on the chest: fractions")
  expect(lodcast.tf.preset("ct-bone", "HU").points[2][1] == 150, "ct-bone in \"HU\"")
  expect_error(function() lodcast.tf.preset("ct-bone", "mm") end, "\"HU\" or \"none\"", "bad units")
  expect_error(function() lodcast.tf.preset("ct-lung", chest) end, {"ct-lung", "HU", chest.path}, "HU-only on u8")
  expect_error(function() lodcast.tf.preset("auto-bone") end, "give the volume", "auto without a volume")
  -- a preset name in render options is made for that volume
  expect(same(render(ct, "ct-bone"), render(ct, hu)), "tf = \"ct-bone\" on the CT is not the HU preset")
  expect(same(render(chest, "ct-bone"), render(chest, fractions)), "tf = \"ct-bone\" on the chest is not fractions")
  -- auto-*: the fraction shape between the 1st and 99.9th percentiles
  local lo, hi = chest:percentile(1, 99.9)
  local auto = lodcast.tf.preset("auto-bone", chest).points
  for i, p in ipairs(fractions.points) do
    expect(math.abs(auto[i][1] - (lo + p[1] * (hi - lo))) < 1e-9, "auto-bone point %d at %g", i, auto[i][1])
  end
  for _, name in ipairs{"ct-soft-tissue", "ct-lung", "ct-vessels", "ct-skin", "ct-skin-bone"} do
    expect(lit(render(ct, name)) > 0, "%s renders nothing on the CT", name)
  end
end)

test("tf.window: 0 at center - width/2, `opacity` at center + width/2, in the data's units", function()
  local w = lodcast.tf.window{center = 300, width = 200, opacity = 0.6}
  expect(w.units == "data", "units %s", w.units)
  local points = w.points
  expect(points[1][1] == 200 and points[#points][1] == 400, "window spans %g .. %g", points[1][1], points[#points][1])
  expect(math.abs(eval(w, 200)[5]) < 1e-12 and math.abs(eval(w, 400)[5] - 0.6) < 1e-12, "end opacities")
  expect(math.abs(eval(w, 300)[5] - 0.3) < 1e-9 and math.abs(eval(w, 300)[2] - 0.5) < 0.01, "middle")
  expect(eval(w, -1000)[5] == 0 and eval(w, 3000)[5] == 0.6, "held beyond the window")
  local lung = lodcast.tf.window{window = "lung", raw = true}
  expect(lung.points[1][1] == -1350 and lung.points[#lung.points][1] == 150 and lung.units == "input", "lung window")
  local vir = lodcast.tf.window{center = 0, width = 10, colormap = "viridis", opacity = {0.2, 0.4}}
  expect(vir.points[1][5] == 0.2 and math.abs(vir.points[#vir.points][5] - 0.4) < 1e-12, "opacity {lo, hi}")
  -- through a render: the grey window is the two-point ramp it stands for
  local ramp = lodcast.tf{{200, 0, 0, 0, 0}, {400, 1, 1, 1, 0.6}}
  local d = lodcast.diff(render(ct, w), render(ct, ramp))
  expect(d.de76.mean < 0.5 and d.de76.max < 3, "window vs ramp: Delta E mean %g, max %g", d.de76.mean, d.de76.max)
  local shifted = lodcast.diff(render(ct, lodcast.tf.window{center = 400, width = 200, opacity = 0.6}), render(ct, w))
  expect(shifted.de76.mean > 3 * d.de76.mean + 0.5, "a window 100 HU higher differs by only %g", shifted.de76.mean)
  expect_error(function() lodcast.tf.window{center = 1} end, "width", "no width")
  expect_error(function() lodcast.tf.window{center = 1, width = 0} end, "positive", "zero width")
  expect_error(function() lodcast.tf.window{center = 1, width = 2, colormap = "jet"} end, {"jet", "viridis"}, "map")
  expect_error(function() lodcast.tf.window{window = "spleen"} end, {"spleen", "lung"}, "window name")
  expect_error(function() lodcast.tf.window{center = 1, width = 2, level = 3} end, "unknown option 'level'", "key")
end)

test("colour maps: 256 entries in [0, 1], the published end points", function()
  local ends = {viridis = {"#440154", "#fde725"}, magma = {"#000004", "#fcfdbf"}, inferno = {"#000004", "#fcffa4"},
                plasma = {"#0d0887", "#f0f921"}, cividis = {"#00224e", "#fee838"}, grey = {"#000000", "#ffffff"},
                hot = {"#0b0000", "#ffffff"}, ["cool-warm"] = {"#3b4cc0", "#b40426"}}
  local function hex(c)
    return string.format("#%02x%02x%02x", math.floor(c[1] * 255 + 0.5), math.floor(c[2] * 255 + 0.5),
                         math.floor(c[3] * 255 + 0.5))
  end
  local n = 0
  for name, map in pairs(lodcast.tf.colormaps) do
    n = n + 1
    expect(ends[name], "unexpected map %s", name)
    expect(#map == 256, "%s: %d entries", name, #map)
    for i, c in ipairs(map) do
      for k = 1, 3 do expect(c[k] >= 0 and c[k] <= 1, "%s[%d][%d] = %g", name, i, k, c[k]) end
    end
    expect(hex(map[1]) == ends[name][1] and hex(map[256]) == ends[name][2], "%s runs %s .. %s", name, hex(map[1]),
           hex(map[256]))
  end
  expect(n == 8, "%d maps", n)
  local w = lodcast.tf.window{center = 0, width = 1, colormap = "viridis", raw = false}
  expect(hex({w.points[1][2], w.points[1][3], w.points[1][4]}) == "#440154", "the window starts at viridis' start")
end)

test("lodcast.tfplot: an image of the asked size; bad sizes and ranges refused", function()
  local img = lodcast.tfplot(ct, lodcast.tf.window{window = "bone"}, {width = 300, height = 160, title = "bone"})
  expect(img.width == 300 and img.height == 160, "%dx%d", img.width, img.height)
  local file = TMP .. "/plot.png"
  assert(img:save(file))
  local back = assert(lodcast.image.load(file))
  expect(back.width == 300 and same(back, img), "the saved plot reads back the same")
  expect(lodcast.tfplot(chest, "auto-skin").width == 640, "default size")
  expect_error(function() lodcast.tfplot(ct, "ct-bone", {width = 100}) end, "width 240", "too small")
  expect_error(function() lodcast.tfplot(ct, "ct-bone", {range = {5, 5}}) end, "lo < hi", "empty range")
  expect_error(function() lodcast.tfplot(ct, "ct-bone", {bins = 300}) end, "bins", "bins")
  expect_error(function() lodcast.tfplot(ct, "ct-bone", {colour = 1}) end, "unknown option 'colour'", "option")
  expect_error(function() lodcast.tfplot(chest, "ct-lung") end, "not a CT in HU", "HU preset on u8")
end)

harness.finish()
