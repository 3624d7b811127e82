-- Tests of the Lua binding (src/lua_api.c) and the runner (src/lua_run.c), run
-- as `lodcast tests/lua/test_api.lua` from the repository root. Prints
-- "ok NAME" / "FAIL NAME: why" and "N passed, N failed"; exits non-zero on a
-- failure.
--
-- Environment (set by tests/run.sh, with fallbacks for a run by hand):
-- LODCAST (the binary), LODCAST_TEST_DATA (tests/data), LODCAST_TMP (scratch).

local format = string.format

package.path = lodcast.files.dirname(arg[0]) .. "/?.lua;" .. package.path
local harness = require "harness"
local test, expect, expect_error = harness.test, harness.expect, harness.expect_error

-- fn must return nil, a message containing `want` and the status name `code`
-- (a failure of the world).
local function expect_fail(want, code, what, ...)
  local value, msg, got = ...
  expect(select("#", ...) == 3, "%s: %d results, expected nil, msg, code", what, select("#", ...))
  expect(value == nil, "%s: returned %s, expected nil", what, tostring(value))
  expect(type(msg) == "string" and msg:find(want, 1, true), "%s: message %q lacks %q", what, tostring(msg), want)
  expect(got == code, "%s: code %s, expected %s", what, tostring(got), code)
end

local shell_quote = lodcast.files.shell_quote

local read_file = harness.read_file

local function write_file(file, data)
  local f = assert(io.open(file, "wb"))
  assert(f:write(data))
  f:close()
end

local LODCAST = os.getenv("LODCAST") or "build/lodcast"
local DATA = harness.data
local TMP = harness.scratch("lua_api")

local HEAD = DATA .. "/ct-head-64x64x93-i16/quarter.nhdr"
local HEAD_LCV = TMP .. "/head.lcv"
local SIZE = 48

-- Shared by the tests below; set by the first one.
local vol, renderer

-- A view of the whole head from the front (-y), slightly above (the top of the
-- head is toward -z in this scan).
local function head_camera()
  return lodcast.camera{eye = {102.4, -420, 10}, target = {102.4, 102.4, 70}, up = {0, 0, -1}, fov = 30}
end

local function render(opts)
  opts.camera = opts.camera or head_camera()
  opts.tf = opts.tf or "ct-skin-bone"
  return renderer:render(vol, opts)
end

---------------------------------------------------------------------------
-- Module and runner

test("require returns the global lodcast", function()
  expect(require("lodcast") == lodcast, "require \"lodcast\" is not the global lodcast")
  expect(lodcast.path == require("lodcast.path"), "lodcast.path is not require \"lodcast.path\"")
  expect(type(lodcast.sheet) == "function", "lodcast.sheet is a %s", type(lodcast.sheet))
  expect(lodcast.no_such_helper == nil, "an unknown helper is not nil")
end)

-- Runs a script through the binary; returns its exit code and stderr.
local function run_script(name, source, ...)
  local script, errfile = TMP .. "/" .. name .. ".lua", TMP .. "/" .. name .. ".stderr"
  write_file(script, source)
  local args = {}
  for i, a in ipairs{...} do args[i] = shell_quote(a) end
  local ok, how, code = os.execute(format("%s %s %s >/dev/null 2>%s", shell_quote(LODCAST), shell_quote(script),
                                          table.concat(args, " "), shell_quote(errfile)))
  expect(how == "exit", "%s ended by %s %s", name, tostring(how), tostring(code))
  return ok and 0 or code, read_file(errfile)
end

test("a script error gives a traceback and a non-zero exit", function()
  local code, stderr = run_script("failing", "local function inner() error('deliberate failure') end\ninner()\n")
  expect(code ~= 0, "exit status 0")
  expect(stderr:find("deliberate failure", 1, true), "stderr lacks the message: %q", stderr)
  expect(stderr:find("stack traceback", 1, true), "stderr lacks a traceback: %q", stderr)
  expect(stderr:find("failing.lua:1", 1, true), "the traceback does not name the line: %q", stderr)
end)

test("a script gets arg and exits 0", function()
  local code, stderr = run_script("args", [[
assert(arg[1] == "one" and arg[2] == "two words" and arg[3] == nil, "arg")
assert(select("#", ...) == 2 and select(2, ...) == "two words", "...")
assert(arg[0]:find("args.lua", 1, true), "arg[0]")
]], "one", "two words")
  expect(code == 0, "exit status %d, stderr %q", code, stderr)
end)

test("a syntax error exits non-zero naming the file", function()
  local code, stderr = run_script("syntax", "local x = = 1\n")
  expect(code ~= 0, "exit status 0")
  expect(stderr:find("syntax.lua:1", 1, true), "stderr does not name the line: %q", stderr)
end)

---------------------------------------------------------------------------
-- Volumes and preprocessing

test("preprocess and open: fields", function()
  os.remove(HEAD_LCV)
  local ok, err = lodcast.preprocess{input = HEAD, output = HEAD_LCV, quiet = true}
  expect(ok == true, "preprocess: %s", tostring(err))
  vol = assert(lodcast.open(HEAD_LCV))
  local d, s, r = vol.dims, vol.spacing, vol.range
  expect(d[1] == 64 and d[2] == 64 and d[3] == 93, "dims %s", table.concat(d, "x"))
  expect(s[1] == 3.2 and s[2] == 3.2 and s[3] == 1.5, "spacing %s", table.concat(s, ", "))
  expect(r[1] == 0 and r[2] == 3926, "range %s", table.concat(r, ".."))
  expect(vol.block == 16, "block %s", tostring(vol.block))
  expect(vol.nlevels == 5, "nlevels %s (log2(16) + 1)", tostring(vol.nlevels))
  expect(vol.nblocks == 4 * 4 * 6, "nblocks %s (4 x 4 x 6)", tostring(vol.nblocks))
  expect(vol.grid[1] == 4 and vol.grid[2] == 4 and vol.grid[3] == 6, "grid %s", table.concat(vol.grid, "x"))
  expect(vol.path == HEAD_LCV, "path %s", tostring(vol.path))
  expect(tostring(vol):find("64x64x93", 1, true), "tostring %s", tostring(vol))
  expect(vol.no_such_field == nil, "an unknown field is not nil")
end)

test("preprocess with block and bins", function()
  local file = TMP .. "/head8.lcv"
  assert(lodcast.preprocess{input = HEAD, output = file, block = 8, bins = 16, quiet = true})
  local v = assert(lodcast.open(file))
  expect(v.block == 8 and v.nlevels == 4, "block %d, nlevels %d", v.block, v.nlevels)
  expect(v.nblocks == 8 * 8 * 12, "nblocks %d (8 x 8 x 12)", v.nblocks)
  v:close()
  expect_error(function() return v.dims end, "attempt to use a closed lodcast.Volume", "a closed volume")
  v:close() -- closing twice is fine
end)

test("open of a missing file returns nil and a message naming it", function()
  local missing = TMP .. "/no-such-file.lcv"
  expect_fail(missing, "io", "missing file", lodcast.open(missing))
  expect_fail(HEAD, "truncated", "a text file shorter than a header", lodcast.open(HEAD))
  local junk = TMP .. "/junk.lcv"
  write_file(junk, string.rep("not a brick file ", 1000))
  expect_fail(junk, "format", "not a brick file", lodcast.open(junk))
  expect_error(function() lodcast.open() end, "bad argument #1 to 'open'", "no argument")
end)

test("preprocess errors", function()
  local out = TMP .. "/bad.lcv"
  expect_error(function() lodcast.preprocess{input = HEAD, output = out, block = 12} end, "block 12", "block 12")
  expect_error(function() lodcast.preprocess{input = HEAD, output = out, block = -16} end,
               "option 'block' must be an integer", "negative block")
  expect_error(function() lodcast.preprocess{input = HEAD, output = out, block = "big"} end, "option 'block'",
               "block as a word")
  expect_error(function() lodcast.preprocess{input = HEAD, output = out, bins = 0} end, "bins", "bins 0")
  expect_error(function() lodcast.preprocess{output = out} end, "needs input= and output=", "no input")
  expect_error(function() lodcast.preprocess(HEAD) end, "table expected", "not a table")
  expect_error(function() lodcast.preprocess{input = HEAD, output = out, quiet = 1} end,
               "option 'quiet' must be a boolean", "quiet a number")
  local missing = TMP .. "/no-such-input.nrrd"
  expect_fail(missing, "io", "missing input", lodcast.preprocess{input = missing, output = out, quiet = true})
  expect_fail("no-such-dir", "io", "output in a missing folder",
              lodcast.preprocess{input = HEAD, output = TMP .. "/no-such-dir/x.lcv", quiet = true})
end)

---------------------------------------------------------------------------
-- Transfer functions and cameras

test("tf points round trip", function()
  local tf = lodcast.tf{{0, 0, 0, 0, 0}, {0.5, 1, 0.5, 0.25, 0.5}, {1, 1, 1, 1, 1}}
  local p = tf.points
  expect(#p == 3 and p[2][1] == 0.5 and p[2][3] == 0.5 and p[3][5] == 1, "points read back wrong")
  expect(tf.raw == false, "raw is %s", tostring(tf.raw))
  expect(lodcast.tf{{0, 0, 0, 0, 0}, {3926, 1, 1, 1, 1}, raw = true}.raw == true, "raw units not kept")
  expect(#lodcast.tf.preset("ct-bone").points >= 2, "preset points")
end)

test("tf{points} validation", function()
  expect_error(function() lodcast.tf(5) end, "tf: expected a table of points", "not a table")
  expect_error(function() lodcast.tf{} end, "tf: needs 1..", "no points")
  expect_error(function() lodcast.tf{{0, 1, 1, 1, 1}, 7} end, "point 2 must be a table", "point not a table")
  expect_error(function() lodcast.tf{{0, 1, 1, 1}} end, "point 1 must have 5 numbers", "4 numbers")
  expect_error(function() lodcast.tf{{0, 1, 1, 1, 1, 1}} end, "point 1 must have 5 numbers", "6 numbers")
  expect_error(function() lodcast.tf{{0, 1, "x", 1, 1}} end, "point 1 component 3 must be a number", "a string")
  expect_error(function() lodcast.tf{{0.5, 1, 1, 1, 1}, {0.2, 1, 1, 1, 1}} end,
               {"point 2", "must not decrease"}, "decreasing values")
  expect_error(function() lodcast.tf{{0, 1.5, 1, 1, 1}} end, {"point 1", "outside [0, 1]"}, "r > 1")
  expect_error(function() lodcast.tf{{0, 1, 1, 1, -0.1}} end, {"point 1", "a = -0.1"}, "a < 0")
  expect_error(function() lodcast.tf{{0 / 0, 1, 1, 1, 1}} end, {"point 1", "not finite"}, "NaN value")
end)

test("tf.preset of an unknown name lists the presets", function()
  local known = {"ct-skin", "ct-bone", "ct-skin-bone", "mri", "ct-soft-tissue", "ct-lung", "ct-vessels",
                 "auto-skin", "auto-bone", "auto-skin-bone", "auto-mri"}
  expect_error(function() lodcast.tf.preset("ct-liver") end, {"ct-liver", table.unpack(known)}, "unknown preset")
  local presets = lodcast.tf.presets
  expect(#presets == #known, "%d presets listed", #presets)
  for i, name in ipairs(presets) do
    -- the auto-* presets are placed on a volume's histogram; the others need none
    expect(lodcast.tf.preset(name, name:sub(1, 5) == "auto-" and vol or nil), "preset %s listed but missing", name)
    expect(known[i] == name, "presets[%d] is %s", i, name)
  end
  local n = 0
  for _ in pairs(presets) do n = n + 1 end
  expect(n == #presets, "presets has %d keys besides its list", n - #presets)
end)

test("camera fields", function()
  local c = lodcast.camera{eye = {1, 2, 3}, target = {1, 5, 3}, up = {0, 0, 1}, fov = 40}
  expect(c.eye[2] == 2 and c.target[2] == 5 and c.up[3] == 1 and c.fov == 40, "perspective fields")
  expect(c.ortho_height == nil, "a perspective camera has ortho_height")
  local o = lodcast.camera{eye = {0, 0, 0}, target = {0, 1, 0}, ortho_height = 50}
  expect(o.ortho_height == 50 and o.fov == nil, "orthographic fields")
  expect(lodcast.camera{eye = {0, 0, 0}, target = {0, 1, 0}}.fov == 30, "default fov")
end)

test("camera{} errors", function()
  local function cam(t) return function() lodcast.camera(t) end end
  expect_error(cam{target = {0, 0, 0}}, "camera needs eye", "missing eye")
  expect_error(cam{eye = {0, 0, 0}}, "camera needs target", "missing target")
  expect_error(cam{eye = {1, 2, 3}, target = {1, 2, 3}}, "eye and target coincide", "eye == target")
  expect_error(cam{eye = {0, 0, 0}, target = {0, 0, 5}}, "parallel", "up parallel to the view (default up)")
  expect_error(cam{eye = {0, 0, 0}, target = {0, 5, 0}, up = {0, -2, 0}}, "parallel", "up parallel")
  expect_error(cam{eye = {0, 0, 0}, target = {0, 5, 0}, up = {0, 0, 0}}, "up is zero", "zero up")
  expect_error(cam{eye = {0, "y", 0}, target = {0, 5, 0}}, "option 'eye'[2] must be a number", "string component")
  expect_error(cam{eye = 5, target = {0, 5, 0}}, "option 'eye' must be a table", "eye a number")
  expect_error(cam{eye = {0, 0, 0}, target = {0, 5, 0}, fov = 180}, "fov must be in (0, 180)", "fov 180")
  expect_error(cam{eye = {0, 0, 0}, target = {0, 5, 0}, ortho_height = -2}, "ortho_height must be positive",
               "negative ortho_height")
  expect_error(cam{eye = {0, 0, 0}, target = {0, 5, 0}, ortho_height = 2, fov = 30}, "not both", "fov and ortho")
  expect_error(function() lodcast.camera() end, "table expected", "no table")
end)

---------------------------------------------------------------------------
-- Renderers and rendering

test("renderer{} errors", function()
  expect_error(function() lodcast.renderer{width = 0} end, "option 'width' must be an integer in 1..8192", "width 0")
  expect_error(function() lodcast.renderer{height = -5} end, "option 'height'", "height -5")
  expect_error(function() lodcast.renderer{width = 10.5} end, "option 'width'", "width 10.5")
  expect_error(function() lodcast.renderer{width = 9000} end, "1..8192", "width 9000")
  expect_error(function() lodcast.renderer{width = "wide"} end, "option 'width' must be an integer", "width a word")
  expect_error(function() lodcast.renderer{verbose = "yes"} end, "option 'verbose' must be a boolean", "verbose a word")
  renderer = lodcast.renderer{width = SIZE, height = SIZE}
  expect(renderer.width == SIZE and renderer.height == SIZE, "renderer size")
  expect(type(renderer.device) == "string" and #renderer.device > 0, "renderer.device")
end)

test("render argument errors", function()
  local cam, tf = head_camera(), lodcast.tf.preset("ct-bone")
  local function r(v, o) return function() renderer:render(v, o) end end
  expect_error(r({}, {camera = cam, tf = tf}), "lodcast.Volume expected", "volume a table")
  expect_error(r(tf, {camera = cam, tf = tf}), "lodcast.Volume expected", "volume a TF")
  expect_error(r(vol, 5), "table expected", "opts a number")
  expect_error(r(vol, nil), "table expected", "no opts")
  expect_error(r(vol, {tf = tf}), "need camera=", "no camera")
  expect_error(r(vol, {camera = cam}), "need tf=", "no tf")
  expect_error(r(vol, {camera = 7, tf = tf}), "option 'camera' must be", "camera a number")
  expect_error(r(vol, {camera = cam, tf = 7}), "option 'tf' must be", "tf a number")
  expect_error(r(vol, {camera = cam, tf = "no-such-preset"}), "unknown transfer function preset", "tf name")
  expect_error(r(vol, {camera = cam, tf = tf, sampling = "xx"}), "option 'sampling' must be \"nb\" or \"ii\", got \"xx\"",
               "sampling xx")
  expect_error(r(vol, {camera = cam, tf = tf, step = 0}), "step", "step 0")
  expect_error(r(vol, {camera = cam, tf = tf, step = "fine"}), "option 'step' must be a number", "step a word")
  expect_error(r(vol, {camera = cam, tf = tf, level = 5}), "option 'level' must be an integer in 0..4", "level 5")
  expect_error(r(vol, {camera = cam, tf = tf, background = {2, 0, 0}}), "background", "background 2")
  local levels = {}
  for i = 1, vol.nblocks do levels[i] = 0 end
  levels[17] = 7
  expect_error(r(vol, {camera = cam, tf = tf, levels = levels}), "block 17 has level 7", "a bad level")
  levels[17] = "coarse"
  expect_error(r(vol, {camera = cam, tf = tf, levels = levels}), "block 17 has level coarse", "a level as a word")
  levels[17] = true
  expect_error(r(vol, {camera = cam, tf = tf, levels = levels}), {"block 17 has level true", "false to cull"},
               "true as a level")
  levels[17] = 0
  levels[#levels] = nil
  expect_error(r(vol, {camera = cam, tf = tf, levels = levels}), {"one level per block", "96 blocks", "95"},
               "levels too short")
  levels[#levels + 1], levels[#levels + 2] = 0, 0
  expect_error(r(vol, {camera = cam, tf = tf, levels = levels}), {"one level per block", "97"}, "levels too long")
  expect_error(r(vol, {camera = cam, tf = tf, levels = 3}), "option 'levels' must be a table", "levels a number")
  levels[#levels] = nil
  expect_error(r(vol, {camera = cam, tf = tf, level = 1, levels = levels}), "one of level, levels and lod",
               "level and levels")
  expect_error(r(vol, {camera = cam, tf = tf, level = 1, lod = {}}), "one of level, levels and lod", "level and lod")
end)

local function level_counts(stats)
  local counts, sum = {}, 0
  for level, n in pairs(stats.blocks_per_level) do
    counts[level], sum = n, sum + n
  end
  return counts, sum
end

test("image fields and stats", function()
  local img = render{tf = "ct-bone"}
  expect(img.width == SIZE and img.height == SIZE, "size %dx%d", img.width, img.height)
  local st = img.stats
  expect(type(st) == "table" and type(st.ms) == "table", "stats.ms missing")
  expect(st.ms.total > 0, "ms.total %s", tostring(st.ms.total))
  for _, k in ipairs{"select", "upload", "render", "readback"} do
    expect(type(st.ms[k]) == "number" and st.ms[k] >= 0, "ms.%s %s", k, tostring(st.ms[k]))
  end
  expect(math.type(st.samples) == "integer" and st.samples > 0, "samples %s", tostring(st.samples))
  expect(st.atlas_bytes > 0, "atlas_bytes %s", tostring(st.atlas_bytes))
  local counts, sum = level_counts(st)
  expect(sum == vol.nblocks, "blocks_per_level sums to %d, the volume has %d", sum, vol.nblocks)
  expect(counts[0] == vol.nblocks, "at level 0 all blocks at L0 (got %s)", tostring(counts[0]))
end)

test("per-block levels are counted per level", function()
  local levels, want = {}, {[0] = 0, 0, 0, 0, 0}
  for i = 1, vol.nblocks do
    levels[i] = (i - 1) % vol.nlevels
    want[levels[i]] = want[levels[i]] + 1
  end
  local counts, sum = level_counts(render{levels = levels}.stats)
  expect(sum == vol.nblocks, "blocks_per_level sums to %d", sum)
  for l = 0, vol.nlevels - 1 do
    expect(counts[l] == want[l], "level %d: %s blocks, expected %d", l, tostring(counts[l]), want[l])
  end
  local uniform = level_counts(render{level = 2}.stats)
  expect(uniform[2] == vol.nblocks, "level = 2 put %s blocks at L2", tostring(uniform[2]))
  -- false culls a block
  levels[1], levels[2] = false, false
  local st = render{levels = levels}.stats
  local _, kept = level_counts(st)
  expect(st.culled == 2 and kept == vol.nblocks - 2, "two blocks at false: %d culled, %d drawn", st.culled, kept)
end)

test("save and load round trip", function()
  local img = render{}
  local file = TMP .. "/roundtrip.png"
  expect(img:save(file) == true, "save did not return true")
  local back = assert(lodcast.image.load(file))
  expect(back.width == img.width and back.height == img.height, "size %dx%d", back.width, back.height)
  expect(back.stats == nil, "a loaded image has stats")
  local lit = 0
  for y = 0, img.height - 1 do
    for x = 0, img.width - 1 do
      local r1, g1, b1, a1 = img:pixel(x, y)
      local r2, g2, b2, a2 = back:pixel(x, y)
      expect(r1 == r2 and g1 == g2 and b1 == b2 and a1 == a2, "pixel (%d, %d) differs", x, y)
      if r1 + g1 + b1 > 0 then lit = lit + 1 end
    end
  end
  expect(lit > img.width * img.height / 10, "only %d pixels show anything: the view misses the head", lit)
  local d = lodcast.diff(img, back)
  expect(d.de76.max == 0 and d.de2000.max == 0 and d.rmse == 0, "diff of the round trip: dE76 max %g", d.de76.max)
end)

test("image load and save failures return nil and a message", function()
  local missing = TMP .. "/no-such.png"
  expect_fail(missing, "io", "missing png", lodcast.image.load(missing))
  expect_fail(HEAD, "format", "not a png", lodcast.image.load(HEAD))
  local img = lodcast.image.new(4, 4)
  expect_fail("no-such-dir", "io", "save into a missing folder", img:save(TMP .. "/no-such-dir/x.png"))
end)

test("image.new, pixel, blit and text", function()
  local a = lodcast.image.new(8, 6, {1, 0.5, 0})
  expect(a.width == 8 and a.height == 6 and a.stats == nil, "new image fields")
  local r, g, b, al = a:pixel(7, 5)
  expect(r == 255 and g == 128 and b == 0 and al == 255, "fill colour %d %d %d %d", r, g, b, al)
  local dst = lodcast.image.new(20, 20)
  dst:blit(a, 10, 12)
  expect(select(1, dst:pixel(10, 12)) == 255 and select(1, dst:pixel(9, 12)) == 0, "blit placement")
  dst:blit(a, 16, 18) -- clipped, not an error
  expect_error(function() dst:blit(dst, 0, 0) end, "onto itself", "blit onto itself")
  expect(dst:text(0, 0, "abc", 2, {1, 1, 1}) == (3 * 6 - 1) * 2, "text width")
  expect_error(function() a:pixel(8, 0) end, "x outside the image", "pixel outside")
  expect_error(function() lodcast.image.new(0, 5) end, "width must be", "width 0")
  expect_error(function() a:text(0, 0, "x", 0) end, "scale must be", "text scale 0")
end)

test("diff of images of different sizes is an error", function()
  local a, b = lodcast.image.new(8, 8), lodcast.image.new(8, 9)
  expect_error(function() lodcast.diff(a, b) end, "diff:", "8x8 against 8x9")
  expect_error(function() lodcast.diff(a, "b") end, "lodcast.Image expected", "diff with a string")
end)

test("reference returns an image close to the L0 render", function()
  local cam = head_camera()
  local ref = lodcast.reference(vol, {camera = cam, tf = "ct-skin-bone", width = SIZE, height = SIZE})
  expect(getmetatable(ref).__name == "lodcast.Image", "reference returned %s", tostring(ref))
  expect(ref.width == SIZE and ref.height == SIZE, "reference size %dx%d", ref.width, ref.height)
  expect(ref.stats.ms.total > 0, "reference stats")
  local d = lodcast.diff(render{camera = cam, tf = "ct-skin-bone"}, ref)
  expect(d.de76.mean < 0.5 and d.de76.max < 3, "L0 against the reference: dE76 mean %g max %g", d.de76.mean,
         d.de76.max)
  expect_error(function() lodcast.reference(vol, {camera = cam, tf = "ct-bone", width = 0}) end,
               "option 'width' must be an integer in 1..8192", "reference width 0")
  expect_error(function() lodcast.reference({}, {camera = cam, tf = "ct-bone"}) end, "lodcast.Volume expected",
               "reference of a table")
end)

test("the same render twice gives identical PNG bytes", function()
  local cam = lodcast.camera{eye = {300, -250, -60}, target = {102.4, 102.4, 70}, up = {0, 0, -1}, fov = 35}
  local opts = {camera = cam, tf = "ct-skin-bone", sampling = "ii", step = 0.7}
  local files = {TMP .. "/det1.png", TMP .. "/det2.png", TMP .. "/det3.png"}
  assert(renderer:render(vol, opts):save(files[1]))
  assert(renderer:render(vol, opts):save(files[2]))
  assert(lodcast.renderer{width = SIZE, height = SIZE}:render(vol, opts):save(files[3]))
  local first = read_file(files[1])
  expect(#first > 100, "PNG of %d bytes", #first)
  expect(read_file(files[2]) == first, "second render differs from the first")
  expect(read_file(files[3]) == first, "a fresh renderer's render differs from the first")
end)

---------------------------------------------------------------------------
-- One idiom: metatables, closers, strict options

test("each type has one metatable: methods first, then properties", function()
  local img = lodcast.image.new(2, 2)
  local objects = {vol, renderer, img, lodcast.tf.preset("mri"), head_camera()}
  local names = {"lodcast.Volume", "lodcast.Renderer", "lodcast.Image", "lodcast.TF", "lodcast.Camera"}
  for i, obj in ipairs(objects) do
    local mt = getmetatable(obj)
    expect(mt.__name == names[i], "object %d is a %s", i, tostring(mt.__name))
    expect(type(mt.__index) == "function" and type(mt.methods) == "table" and type(mt.properties) == "table",
           "%s: __index, methods, properties", names[i])
    for name, fn in pairs(mt.methods) do
      expect(obj[name] == fn, "%s.%s is not its method", names[i], name)
    end
    for name in pairs(mt.properties) do
      expect(mt.methods[name] == nil, "%s.%s is both a method and a property", names[i], name)
      expect(obj[name] ~= nil or name == "fov" or name == "ortho_height" or name == "stats",
             "%s.%s is nil", names[i], name)
    end
    expect(obj.no_such_name == nil and obj[1] == nil, "%s: unknown keys are not nil", names[i])
  end
  expect(vol.close == getmetatable(vol).__close and img.close == getmetatable(img).__gc, "one closer")
end)

test("close: idempotent, <close>, and a closed object is an error naming its type", function()
  local file = TMP .. "/closing.png"
  do
    local img <close> = lodcast.image.new(3, 3, {1, 0, 0})
    assert(img:save(file))
  end
  local img = assert(lodcast.image.load(file))
  expect(tostring(img) == "lodcast.Image (3x3)", "tostring %s", tostring(img))
  img:close()
  img:close()
  expect(tostring(img) == "lodcast.Image (closed)", "tostring of a closed image: %s", tostring(img))
  local closed = "attempt to use a closed lodcast.Image"
  expect_error(function() return img.width end, closed, "width of a closed image")
  expect_error(function() return img.stats end, closed, "stats of a closed image")
  expect_error(function() img:pixel(0, 0) end, closed, "pixel of a closed image")
  expect_error(function() img:save(file) end, closed, "save of a closed image")
  expect_error(function() lodcast.diff(img, img) end, closed, "diff of a closed image")
  expect_error(function() lodcast.image.new(4, 4):blit(img, 0, 0) end, closed, "blit of a closed image")

  local r = lodcast.renderer{width = 8, height = 8}
  expect(tostring(r):find("lodcast.Renderer (", 1, true), "tostring %s", tostring(r))
  r:close()
  r:close()
  expect(tostring(r) == "lodcast.Renderer (closed)", "tostring of a closed renderer: %s", tostring(r))
  expect_error(function() return r.device end, "attempt to use a closed lodcast.Renderer", "device")
  expect_error(function() return r.width end, "attempt to use a closed lodcast.Renderer", "width")
  expect_error(function() r:render(vol, {camera = head_camera(), tf = "mri"}) end,
               "attempt to use a closed lodcast.Renderer", "render on a closed renderer")

  local v = assert(lodcast.open(HEAD_LCV))
  do
    local scoped <close> = v
  end
  expect(tostring(v) == "lodcast.Volume (closed)", "<close> did not close the volume: %s", tostring(v))
  expect_error(function() renderer:render(v, {camera = head_camera(), tf = "mri"}) end,
               "attempt to use a closed lodcast.Volume", "render of a closed volume")
  expect_error(function() lodcast.select(v, {camera = head_camera(), tf = "mri"}) end,
               "attempt to use a closed lodcast.Volume", "select of a closed volume")
  expect_error(function() lodcast.reference(v, {camera = head_camera(), tf = "mri"}) end,
               "attempt to use a closed lodcast.Volume", "reference of a closed volume")
end)

test("unknown options are errors naming the key and the function", function()
  local cam, tf = head_camera(), "ct-bone"
  local cases = {
    {"render", function() renderer:render(vol, {camera = cam, tf = tf, stpe = 0.01}) end, "stpe"},
    {"render", function() renderer:render(vol, {camera = cam, tf = tf, selection = {}}) end, "selection"},
    {"render", function() renderer:render(vol, {cam, tf}) end, "[1]"},
    {"lod", function() renderer:render(vol, {camera = cam, tf = tf, lod = {polcy = "tf"}}) end, "polcy"},
    {"reference", function() lodcast.reference(vol, {camera = cam, tf = tf, level = 1}) end, "level"},
    {"select", function() lodcast.select(vol, {camera = cam, tf = tf, step = 1}) end, "step"},
    {"renderer", function() lodcast.renderer{widht = 8} end, "widht"},
    {"preprocess", function() lodcast.preprocess{input = HEAD, output = TMP .. "/x.lcv", blocks = 8} end, "blocks"},
    {"camera", function() lodcast.camera{eye = {0, 0, 0}, target = {0, 1, 0}, fvo = 20} end, "fvo"},
    {"camera", function() renderer:render(vol, {camera = {eye = {0, 0, 0}, target = {0, 1, 0}, zoom = 2}, tf = tf}) end,
     "zoom"},
    {"tf", function() lodcast.tf{{0, 0, 0, 0, 0}, rwa = true} end, "rwa"},
    {"path.orbit", function() lodcast.path.orbit{frames = 2, radius = 1, target = {0, 0, 0}, elevaton = 3} end,
     "elevaton"},
    {"sheet", function() lodcast.sheet{images = {lodcast.image.new(2, 2)}, colour = {1, 1, 1}} end, "colour"},
  }
  for _, c in ipairs(cases) do
    local fname, fn, key = c[1], c[2], c[3]
    local shown = key:sub(1, 1) == "[" and key or "'" .. key .. "'"
    local err = expect_error(fn, {fname .. ": unknown option " .. shown, "(known: "}, fname .. " " .. key)
    expect(err:find("test_api.lua:", 1, true), "%s: %q does not point at the caller", fname, err)
  end
end)

test("streaming: cache_mb, io_threads, mode, prefetch and img.stats.stream", function()
  local small = assert(lodcast.renderer{width = SIZE, height = SIZE, cache_mb = 0.25, io_threads = 2, mode = "progressive"})
  local opts = {camera = head_camera(), tf = "ct-skin-bone", level = 0}
  local first = assert(small:render(vol, opts))
  local st = first.stats.stream
  expect(st.wanted_fraction < 1, "a progressive first frame shows coarser levels (wanted fraction %s)",
    tostring(st.wanted_fraction))
  for _, k in ipairs{"bytes_read", "cache_hits", "cache_misses", "blocks_uploaded", "bytes_uploaded", "table_writes",
                     "ms_wait_io", "atlas_fill", "wanted_fraction", "cache_bytes"} do
    expect(type(st[k]) == "number", "stats.stream.%s is a %s", k, type(st[k]))
  end
  opts.mode = "complete"
  local full = assert(small:render(vol, opts))
  expect(full.stats.stream.wanted_fraction == 1, "complete mode: every block at its level")
  local ref = assert(render{level = 0})
  local same = true
  for y = 0, SIZE - 1, 3 do
    for x = 0, SIZE - 1, 3 do
      local a, b = {full:pixel(x, y)}, {ref:pixel(x, y)}
      for c = 1, 4 do same = same and a[c] == b[c] end
    end
  end
  expect(same, "a quarter-MB cache renders what the default one does")
  local cams = {head_camera(), head_camera()}
  local ahead = assert(small:render(vol, {camera = head_camera(), tf = "ct-skin-bone", lod = {policy = "tf"},
                                          prefetch = function() return cams end}))
  expect(ahead.stats.lod ~= nil, "prefetch with lod renders")
  harness.expect_error(function() small:render(vol, {camera = head_camera(), tf = "ct-bone", mode = "eventually"}) end,
    "option 'mode' must be", "an unknown mode")
  harness.expect_error(function() small:render(vol, {camera = head_camera(), tf = "ct-bone", prefetch = cams}) end,
    "prefetch needs lod=", "prefetch without lod")
  harness.expect_error(function() lodcast.renderer{cache_mb = -1} end, "cache_mb", "a negative cache")
  small:close()
end)

test("lodcast.check_options", function()
  local known = {"alpha", "beta"}
  lodcast.check_options({alpha = 1, beta = 2}, known, "f")
  lodcast.check_options({}, known, "f")
  expect_error(function() lodcast.check_options({alpha = 1, gamma = 2}, known, "f") end,
               "f: unknown option 'gamma' (known: alpha, beta)", "an unknown key")
  expect_error(function() lodcast.check_options({1, 2}, known, "f") end, "f: unknown option [1]", "a list part")
  lodcast.check_options({1, 2, alpha = 3}, {"alpha", sequence = true}, "f")
  expect_error(function() lodcast.check_options({1, [3] = 2}, {sequence = true}, "f") end, "f: unknown option [3]",
               "a key past the sequence")
  -- level as error()'s: 2 is the caller of the function that checks
  local function helper(opts) lodcast.check_options(opts, known, "helper", 2) end
  local ok, err = pcall(function() helper{delta = 1} end)
  expect(not ok and err:find("^[^:]*test_api.lua:%d+: helper: unknown option 'delta'"), "level 2: %s", tostring(err))
  ok, err = pcall(lodcast.check_options, {x = 1}, known, "f", 0)
  expect(not ok and err:find("^f: unknown"), "level 0 adds no position: %s", tostring(err))
  expect_error(function() lodcast.check_options({}, {1}, "f") end, "option names must be strings", "a bad list")
  expect_error(function() lodcast.check_options(5, known, "f") end, "table expected", "not a table")
end)

---------------------------------------------------------------------------
-- lodcast.sheet

test("sheet layout", function()
  local red, blue = lodcast.image.new(10, 10, {1, 0, 0}), lodcast.image.new(6, 10, {0, 0, 1})
  local s = lodcast.sheet{images = {red, blue, red}, columns = 2, gap = 8, background = {0, 1, 0}}
  expect(s.width == 2 * 10 + 3 * 8 and s.height == 2 * 10 + 3 * 8, "size %dx%d", s.width, s.height)
  expect(select(2, s:pixel(0, 0)) == 255, "background at (0, 0)")
  expect(s:pixel(8, 8) == 255 and s:pixel(17, 17) == 255, "first image at (8, 8)")
  -- The narrower image is centred in its 10-wide cell: x 26 + 2 .. 26 + 7.
  expect(select(3, s:pixel(28, 8)) == 255 and select(3, s:pixel(27, 8)) == 0, "second image centred")
  local wide = lodcast.image.new(40, 10, {1, 0, 0})
  local labelled = lodcast.sheet{images = {wide, blue}, labels = {"a", "two\nlines"}, gap = 8, label_scale = 1}
  -- One row, two label lines below: a gap of 4, then 7 + 3 + 7 pixels.
  expect(labelled.height == 10 + 2 * 8 + 4 + 17, "labelled height %d", labelled.height)
  local lit = false
  for y = 8 + 10 + 4, 8 + 10 + 4 + 6 do
    for x = 8, 12 do lit = lit or labelled:pixel(x, y) > 200 end
  end
  expect(lit, "label 'a' not drawn under the first image")
  -- Cells 6 characters wide: a longer label wraps at spaces, then mid-word.
  local wrapped = lodcast.sheet{images = {wide}, labels = {"ab cd efghijklm"}, gap = 8, label_scale = 1}
  expect(wrapped.height == 10 + 2 * 8 + 4 + 3 * 10 - 3, "wrapped label height %d (3 lines)", wrapped.height)
  local over = lodcast.sheet{images = {red}, label_position = "over", labels = {"x"}, gap = 8, label_scale = 1}
  expect(over.width == 26 and over.height == 26, "labels over the image take no strip: %dx%d", over.width, over.height)
  local white = false
  for y = 9, 15 do
    for x = 9, 13 do
      local r, g = over:pixel(x, y)
      white = white or (r > 200 and g > 200)
    end
  end
  expect(white, "label 'x' not drawn over the image")
end)

test("sheet misuse names the entry", function()
  local img = lodcast.image.new(4, 4)
  local function sheet(t) return function() lodcast.sheet(t) end end
  expect_error(sheet{}, "sheet: images must be a list", "no images")
  expect_error(sheet{images = {}}, "sheet: images is empty", "empty images")
  expect_error(sheet{images = {img, img, "x"}}, "sheet: images[3] is not a lodcast image (got string)", "a string")
  expect_error(sheet{images = {img, {}}}, "sheet: images[2] is not a lodcast image (got table)", "a table")
  expect_error(sheet{images = {img}, columns = 0}, "sheet: columns must be an integer", "columns 0")
  expect_error(sheet{images = {img}, columns = 1.5}, "sheet: columns", "columns 1.5")
  expect_error(sheet{images = {img}, labels = {"a", "b"}}, "sheet: labels", "more labels than images")
  expect_error(sheet{images = {img}, labels = {{}}}, "sheet: labels[1] must be a string", "a table label")
  expect_error(sheet{images = {img}, gap = -1}, "sheet: gap", "negative gap")
  expect_error(sheet{images = {img}, label_scale = 0}, "sheet: label_scale", "label_scale 0")
  expect_error(sheet{images = {img}, background = {0, 2, 0}}, "sheet: background[2]", "background 2")
  expect_error(sheet{images = {img}, label_position = "left"}, "sheet: label_position", "position")
  expect_error(sheet{images = {img}, colums = 2}, "sheet: unknown option 'colums'", "a typo")
  expect_error(function() lodcast.sheet(img) end, "sheet: expected a table", "not a table")
  local big = lodcast.image.new(3000, 10)
  expect_error(sheet{images = {big, big, big}, columns = 3}, "over the 8192x8192 limit", "too wide")
end)

-- Lua code that a call runs (a LOD policy, an options table's __index) cannot
-- close what the call is using: close is an error until the call ends, by
-- returning or by raising, and the objects work again after it.
test("closing an object a call is using is an error, not a crash", function()
  local v = assert(lodcast.open(HEAD_LCV))
  local r = assert(lodcast.renderer{width = 16, height = 16})
  local tf = lodcast.tf.preset("ct-bone")
  expect_error(function()
    r:render(v, {camera = head_camera(), tf = tf, lod = {policy = function() v:close(); return 0 end}})
  end, {"policy function failed", "cannot close a lodcast.Volume while a call is using it"}, "policy closes the volume")
  expect_error(function()
    lodcast.select(v, {camera = head_camera(), tf = tf, width = 16, height = 16,
                       policy = function() v:close(); return 0 end})
  end, "cannot close a lodcast.Volume while a call is using it", "select's policy closes the volume")
  local closes_renderer = setmetatable({camera = head_camera(), level = 0},
    {__index = function(_, k) if k == "tf" then r:close() end end})
  expect_error(function() r:render(v, closes_renderer) end, "cannot close a lodcast.Renderer while a call is using it",
    "__index closes the renderer")
  local closes_volume = setmetatable({camera = head_camera(), width = 16, height = 16},
    {__index = function(_, k) if k == "tf" then v:close() end end})
  expect_error(function() lodcast.reference(v, closes_volume) end, "cannot close a lodcast.Volume while a call",
    "__index closes the volume under reference")
  local img = assert(r:render(v, {camera = head_camera(), tf = tf, level = 0}))
  expect(img.width == 16, "the renderer and volume work after the failed calls")
  local colour = setmetatable({}, {__index = function() img:close(); return 0.5 end})
  expect_error(function() img:fill(0, 0, 4, 4, colour) end, "attempt to use a closed lodcast.Image", "fill's colour")
  v:close()
  r:close()
  expect_error(function() return v.dims end, "attempt to use a closed lodcast.Volume", "closed once the calls ended")
end)

---------------------------------------------------------------------------
-- Lighting, gradient opacity, jitter

test("shading, gradient_opacity and jitter: the renderer and the reference agree, and each changes the image", function()
  local r = assert(lodcast.renderer{width = SIZE, height = SIZE})
  local base = {camera = head_camera(), tf = "ct-bone", width = SIZE, height = SIZE}
  local function both(extra)
    local o = {}
    for k, v in pairs(base) do o[k] = v end
    for k, v in pairs(extra) do o[k] = v end
    local ref = assert(lodcast.reference(vol, o))
    o.width, o.height = nil, nil
    return assert(r:render(vol, o)), ref
  end
  local plain = both{}
  for _, case in ipairs{
    {"shading = true", {shading = true}},
    {"shading = {...}", {shading = {ambient = 0.3, diffuse = 0.5, specular = 0.6, shininess = 40}}},
    {"gradient_opacity", {gradient_opacity = {100, 600}}},
    {"both", {shading = {}, gradient_opacity = {100, 600}}},
  } do
    local img, ref = both(case[2])
    local d, change = lodcast.diff(img, ref), lodcast.diff(img, plain)
    expect(d.de76.mean < 0.5 and d.de76.max < 3, "%s: renderer vs reference mean %.3f max %.3f", case[1],
      d.de76.mean, d.de76.max)
    expect(change.de76.mean > 1, "%s: the image is the unshaded one (mean dE76 %.3f)", case[1], change.de76.mean)
  end
  local off = both{shading = false, gradient_opacity = false}
  expect(lodcast.diff(off, plain).de76.max == 0, "shading = false is unshaded")
  local lit = both{shading = true}
  local vtk = both{shading = {ambient = 0.1, diffuse = 0.7, specular = 0.2, shininess = 10}}
  expect(lodcast.diff(lit, vtk).de76.max == 0, "shading = true is VTK's 0.1, 0.7, 0.2, 10")
  local coarse = {step = 2}
  local j1 = both{jitter = true, step = 2}
  local j2, jref = both{jitter = true, step = 2}
  local fixed = both(coarse)
  expect(lodcast.diff(j1, j2).de76.max == 0, "jittered frames differ run to run")
  expect(lodcast.diff(j1, jref).de76.mean < 0.5, "jitter: renderer vs reference mean %.3f", lodcast.diff(j1, jref).de76.mean)
  expect(lodcast.diff(j1, fixed).de76.mean > 0.05, "jitter does not move the samples")
  r:close()
end)

test("preintegrate: the renderer and the reference agree; a thin TF spike at step 2 shows, where plain sampling misses it", function()
  local r = assert(lodcast.renderer{width = SIZE, height = SIZE})
  local spike = lodcast.tf{{0, 0, 0, 0, 0}, {0.50, 1, 0.8, 0.6, 0}, {0.51, 1, 0.8, 0.6, 1}, {0.52, 1, 0.8, 0.6, 0}}
  local o = {camera = head_camera(), tf = spike, step = 2, width = SIZE, height = SIZE}
  local fine = assert(lodcast.reference(vol, {camera = o.camera, tf = spike, step = 0.05, width = SIZE, height = SIZE}))
  o.preintegrate = true
  local ref = assert(lodcast.reference(vol, o))
  o.width, o.height = nil, nil
  local img = assert(r:render(vol, o))
  o.preintegrate = false
  local plain = assert(r:render(vol, o))
  local d, caught, missed = lodcast.diff(img, ref).de76, lodcast.diff(img, fine).de76, lodcast.diff(plain, fine).de76
  expect(d.mean < 0.5, "preintegrate: renderer vs reference mean %.3f", d.mean)
  expect(caught.mean < 0.5 * missed.mean, "against step 0.05: pre-integrated mean %.3f, plain %.3f", caught.mean,
    missed.mean)
  r:close()
end)

test("shading and gradient_opacity misuse names the option", function()
  local cases = {
    {{shading = "on"}, "option 'shading' must be a table"},
    {{shading = {ambiant = 0.1}}, "render: shading: unknown option 'ambiant'"},
    {{shading = {ambient = "x"}}, "option 'ambient' must be a number"},
    {{shading = {ambient = 1.5}}, "shading ambient 1.5 is outside 0..1"},
    {{shading = {shininess = 200}}, "shading shininess 200 is outside 0..128"},
    {{gradient_opacity = {1}}, "option 'gradient_opacity' must be {lo, hi}"},
    {{gradient_opacity = {5, 1}}, "must have 0 <= lo <= hi"},
    {{jitter = 1}, "option 'jitter' must be a boolean"},
    {{preintegrate = "yes"}, "option 'preintegrate' must be a boolean"},
  }
  for _, c in ipairs(cases) do
    expect_error(function() return render(c[1]) end, c[2], c[2])
  end
  expect_error(function()
    return lodcast.reference(vol, {camera = head_camera(), tf = "ct-bone", width = 8, height = 8, shading = 3})
  end, "reference: option 'shading' must be a table", "reference's shading")
end)

test("a TF file may light the volume: lodcast render --tf FILE.lua, --shade overrides it", function()
  local tf_file = TMP .. "/lit.lua"
  write_file(tf_file, [[
return {{0.0, 0, 0, 0, 0}, {0.3, 1, 0.9, 0.8, 0}, {0.5, 1, 0.9, 0.8, 1},
        shading = {ambient = 0.2, diffuse = 0.6, specular = 0.5, shininess = 30}}
]])
  local plain_file = TMP .. "/plain.lua"
  write_file(plain_file, "return {{0.0, 0, 0, 0, 0}, {0.3, 1, 0.9, 0.8, 0}, {0.5, 1, 0.9, 0.8, 1}}\n")
  local function cli(name, ...)
    local out = TMP .. "/" .. name .. ".png"
    local args = {}
    for i, a in ipairs{...} do args[i] = shell_quote(a) end
    local ok = os.execute(format("%s render %s -o %s --size 32x32 --eye 102.4,-420,10 --up 0,0,-1 %s >/dev/null",
      shell_quote(LODCAST), shell_quote(HEAD_LCV), shell_quote(out), table.concat(args, " ")))
    expect(ok, "lodcast render %s failed", table.concat(args, " "))
    return assert(lodcast.image.load(out))
  end
  local from_file = cli("lit-file", "--tf", tf_file)
  local plain = cli("plain-file", "--tf", plain_file)
  local same = cli("plain-shaded", "--tf", plain_file, "--shade", "0.2,0.6,0.5,30")
  local vtk = cli("plain-vtk", "--tf", plain_file, "--shade")
  local override = cli("lit-vtk", "--tf", tf_file, "--shade")
  expect(lodcast.diff(from_file, plain).de76.mean > 1, "the file's shading is not applied")
  expect(lodcast.diff(from_file, same).de76.max == 0, "the file's shading is not --shade 0.2,0.6,0.5,30")
  expect(lodcast.diff(override, vtk).de76.max == 0, "--shade does not override the file's shading")
  local bad = TMP .. "/bad-look.lua"
  write_file(bad, "return {{0, 0, 0, 0, 0}, {1, 1, 1, 1, 1}, shading = {ambient = 'x'}}\n")
  local ok = os.execute(format("%s render %s -o %s --tf %s 2>%s", shell_quote(LODCAST), shell_quote(HEAD_LCV),
    shell_quote(TMP .. "/bad.png"), shell_quote(bad), shell_quote(TMP .. "/bad.err")))
  local err = read_file(TMP .. "/bad.err")
  expect(not ok and err:find(bad, 1, true) and err:find("option 'ambient' must be a number", 1, true),
    "a bad shading in a TF file: %q", err)
  expect(not lodcast.files.exists(TMP .. "/bad.png"), "a failed render left its PNG")
end)

harness.finish()
