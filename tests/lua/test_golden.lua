-- Golden images: a few small fixed views rendered and compared with the PNGs
-- in tests/lua/golden/ by CIE76 Delta E. Prints "ok NAME" / "FAIL NAME: why"
-- and "N passed, N failed"; exits non-zero on a failure.
--
--   lodcast tests/lua/test_golden.lua            compare (a missing golden fails)
--   lodcast tests/lua/test_golden.lua --update   (re)write every golden; look at
--                                               each before committing it
--
-- A view passes when dE76 mean < 0.5 and max < 10 against its golden:
--  - mean < 0.5: DESIGN's bound for the float kernel against the double
--    reference. Between two correct float renders (another OpenCL driver, other
--    FMA contraction or math library) the difference is smaller still, so a
--    correct device passes; a wrong level, a camera off by a pixel or a shifted
--    TF raises the mean over the whole image well past it (the last test shows
--    that the bound catches such changes).
--  - max < 10: dE 2.3 is a just-noticeable difference; 10 lets a handful of
--    pixels differ where a grazing ray or the early-termination threshold flips
--    one sample on another device, while a seam, a hole or a NaN pixel (dE of
--    tens) fails.
-- On a failure the new render is written as $LODCAST_TMP/NAME.new.png next to
-- the golden's path in the message (`lodcast diff GOLDEN NEW --heatmap H.png`
-- shows where they differ).
--
-- Environment (set by tests/run.sh): LODCAST_TEST_DATA (tests/data), LODCAST_TMP.

local format = string.format

local MEAN_TOLERANCE, MAX_TOLERANCE = 0.5, 10

local update = arg[1] == "--update"
if arg[1] ~= nil and not update then error("usage: lodcast test_golden.lua [--update]", 0) end

package.path = lodcast.files.dirname(arg[0]) .. "/?.lua;" .. package.path
local harness = require "harness"
local test, expect = harness.test, harness.expect


local function exists(file)
  local f = io.open(file, "rb")
  if f then f:close() end
  return f ~= nil
end

local GOLDEN = (arg[0]:match("^(.*)/[^/]*$") or ".") .. "/golden"
local DATA = harness.data
local TMP = harness.scratch("golden"):match("^(.*)/golden$")

local function brick(input, name)
  local file = TMP .. "/golden/" .. name .. ".lcv"
  assert(lodcast.preprocess{input = DATA .. "/" .. input, output = file, quiet = true})
  return assert(lodcast.open(file))
end

local head = brick("ct-head-64x64x93-i16/quarter.nhdr", "head")
local chest = brick("ct-chest-256x256x133-u8/LIDC2.mha", "chest")

-- The views below are set in each volume's own frame, voxel units times
-- spacing (the box [0, dims * spacing)); in_world maps a camera from there to
-- world through the file's affine (identity for the head, flips for the chest),
-- so each sees the volume as its golden does.
local function in_world(vol, cam)
  local A, o, s = vol.affine, vol.origin, vol.spacing
  local function map(p, point)
    local w = {}
    for r = 1, 3 do
      w[r] = point and o[r] or 0
      for c = 1, 3 do w[r] = w[r] + A[r][c] * (p[c] / s[c] - (point and 0.5 or 0)) end
    end
    return w
  end
  local out = {}
  for k, v in pairs(cam) do out[k] = v end
  out.eye, out.target, out.up = map(cam.eye, true), map(cam.target, true), map(cam.up, false)
  return out
end

-- Centre of a volume's box in its own frame.
local function centre(vol)
  local c = {}
  for i = 1, 3 do c[i] = vol.dims[i] * vol.spacing[i] / 2 end
  return c
end

local function offset(p, d) return {p[1] + d[1], p[2] + d[2], p[3] + d[3]} end

-- Skin and bone of the VTK "quarter" head in its own units (skin from ~500,
-- bone from ~1150, as in VTK's Medical examples): a raw-unit TF.
local head_tf = lodcast.tf{
  {0, 0, 0, 0, 0}, {450, 0.9, 0.6, 0.5, 0}, {600, 0.95, 0.7, 0.6, 0.04}, {1000, 0.95, 0.7, 0.6, 0.04},
  {1150, 1, 0.95, 0.85, 0}, {1300, 1, 0.97, 0.9, 0.7}, {3926, 1, 1, 1, 0.9},
  raw = true,
}

-- Blocks alternating between levels a and b like a 3D checkerboard (row-major
-- grid order), so that the II weights are exercised across level changes.
local function checkerboard(vol, a, b)
  local levels, grid = {}, {}
  for i = 1, 3 do grid[i] = (vol.dims[i] + vol.block - 1) // vol.block end
  for z = 0, grid[3] - 1 do
    for y = 0, grid[2] - 1 do
      for x = 0, grid[1] - 1 do levels[#levels + 1] = (x + y + z) % 2 == 0 and a or b end
    end
  end
  assert(#levels == vol.nblocks)
  return levels
end

-- Both scans, in their own frames: the head's top is toward -z and its face
-- toward -y; the chest's head end toward -z and its front toward +y.
local hc, cc = centre(head), centre(chest)
local VIEWS = {
  {name = "head-persp-ii", vol = head, size = 96,
   opts = {camera = in_world(head, {eye = offset(hc, {-230, -380, -110}), target = hc, up = {0, 0, -1}, fov = 32}),
           tf = head_tf, sampling = "ii"}},
  {name = "head-ortho-nb-l1", vol = head, size = 96,
   opts = {camera = in_world(head, {eye = offset(hc, {-450, 0, 0}), target = hc, up = {0, 0, -1}, ortho_height = 230}),
           tf = head_tf, sampling = "nb", level = 1}},
  {name = "chest-persp-ii", vol = chest, size = 128,
   opts = {camera = in_world(chest, {eye = offset(cc, {300, 820, -160}), target = cc, up = {0, 0, -1}, fov = 28}),
           tf = "ct-skin-bone", sampling = "ii"}},
  {name = "chest-ortho-ii-mixed", vol = chest, size = 128,
   opts = {camera = in_world(chest, {eye = offset(cc, {-250, -700, -200}), target = cc, up = {0, 0, -1},
                             ortho_height = 400}),
           tf = "ct-skin-bone", sampling = "ii", levels = checkerboard(chest, 0, 2)}},
}

local renderers = {}
local function render(view, opts)
  local r = renderers[view.size]
  if not r then
    r = lodcast.renderer{width = view.size, height = view.size}
    renderers[view.size] = r
  end
  return r:render(view.vol, opts or view.opts)
end

local function check(name, img, golden_file)
  expect(exists(golden_file), "no golden %s (generate it with `lodcast tests/lua/test_golden.lua --update`)",
         golden_file)
  local golden = assert(lodcast.image.load(golden_file))
  expect(golden.width == img.width and golden.height == img.height, "golden %s is %dx%d, the render %dx%d",
         golden_file, golden.width, golden.height, img.width, img.height)
  local d = lodcast.diff(img, golden).de76
  if not (d.mean < MEAN_TOLERANCE and d.max < MAX_TOLERANCE) then
    local new = TMP .. "/" .. name .. ".new.png"
    assert(img:save(new))
    error(format("dE76 mean %.3f (tolerance %g), max %.2f (tolerance %g); golden %s, new render %s", d.mean,
                 MEAN_TOLERANCE, d.max, MAX_TOLERANCE, golden_file, new), 0)
  end
  return d
end

for _, view in ipairs(VIEWS) do
  local golden_file = GOLDEN .. "/" .. view.name .. ".png"
  test(view.name, function()
    local img = render(view)
    if update then
      lodcast.files.mkdir(GOLDEN)
      assert(img:save(golden_file))
      print("wrote " .. golden_file)
      return
    end
    check(view.name, img, golden_file)
  end)
end

-- The tolerance must fail renders that are visibly wrong: each change below
-- to the first view, against that view rendered as it should be, has to
-- exceed it.
if not update then
  test("the tolerance rejects wrong renders", function()
    local view = VIEWS[1]
    local right = render(view)
    local function variant(change)
      local opts = {}
      for k, v in pairs(view.opts) do opts[k] = v end
      local cam = {}
      for k, v in pairs(view.opts.camera) do cam[k] = v end
      opts.camera = cam
      change(opts)
      return lodcast.diff(render(view, opts), right).de76
    end
    local cases = {
      {"level 1", function(o) o.level = 1 end},
      {"nb sampling at level 1", function(o) o.level, o.sampling = 1, "nb" end},
      {"target moved by one pixel", function(o)
        local e, t = o.camera.eye, o.camera.target
        local distance = math.sqrt((t[1] - e[1]) ^ 2 + (t[2] - e[2]) ^ 2 + (t[3] - e[3]) ^ 2)
        local pixel = 2 * distance * math.tan(math.rad(o.camera.fov / 2)) / view.size -- at the target
        o.camera.target = offset(o.camera.target, {pixel * 0.75, -pixel * 0.66, 0})
      end},
      {"bone threshold 5% lower", function(o)
        local points = head_tf.points
        for _, p in ipairs(points) do
          if p[1] >= 1150 then p[1] = p[1] - 0.05 * 1150 end
        end
        points.raw = true
        o.tf = lodcast.tf(points)
      end},
    }
    for _, case in ipairs(cases) do
      local d = variant(case[2])
      expect(not (d.mean < MEAN_TOLERANCE and d.max < MAX_TOLERANCE),
             "%s passes as the golden (dE76 mean %.3f, max %.2f)", case[1], d.mean, d.max)
      print(format("   %-26s dE76 mean %6.3f  max %6.2f", case[1], d.mean, d.max))
    end
  end)
end

harness.finish()
