-- Tests of level-of-detail selection through Lua (src/lua_lod.c, lodcast.select,
-- render opts.lod and opts.selection), run as `lodcast tests/lua/test_lod.lua`
-- from the repository root. Prints "ok NAME" / "FAIL NAME: why" and
-- "N passed, N failed"; exits non-zero on a failure.
--
-- Environment (set by tests/run.sh, with fallbacks for a run by hand):
-- LODCAST_TEST_DATA (tests/data), LODCAST_TMP (scratch).

local format = string.format

package.path = lodcast.files.dirname(arg[0]) .. "/?.lua;" .. package.path
local harness = require "harness"
local test, expect, expect_error = harness.test, harness.expect, harness.expect_error


local DATA = harness.data
local TMP = harness.scratch("lua_lod")

local HEAD = DATA .. "/ct-head-64x64x93-i16/quarter.nhdr"
local SIZE = 64
local TF = "ct-skin-bone"

-- Set by the first test.
local vol, renderer

-- The whole head from the front (-y), slightly above; -z is the top of the head.
local function head_camera()
  return lodcast.camera{eye = {102.4, -420, 10}, target = {102.4, 102.4, 70}, up = {0, 0, -1}, fov = 30}
end

-- Options for lodcast.select: the head view and TF, with `extra` merged in.
local function select_opts(extra)
  local o = {camera = head_camera(), tf = TF, width = SIZE, height = SIZE}
  for k, v in pairs(extra or {}) do o[k] = v end
  return o
end

local function select(extra) return lodcast.select(vol, select_opts(extra)) end

-- Bytes of one block at level k (B = 16, two bytes a voxel).
local function level_bytes(k) return (16 >> k) ^ 3 * 2 end

local function same_levels(a, b)
  for i = 1, vol.nblocks do
    if a[i] ~= b[i] then return false, i end
  end
  return true
end

test("setup: preprocess the CT head and open a renderer", function()
  local file = TMP .. "/head.lcv"
  assert(lodcast.preprocess{input = HEAD, output = file, quiet = true})
  vol = assert(lodcast.open(file))
  expect(vol.nblocks == 96 and vol.nlevels == 5 and vol.block == 16, "head: 96 blocks of 16^3, 5 levels")
  renderer = lodcast.renderer{width = SIZE, height = SIZE}
end)

---------------------------------------------------------------------------
-- lodcast.select

test("select returns a level per block and the stats", function()
  local sel = select{policy = "tf", threshold = 0.001}
  local levels = sel.levels
  expect(#levels == vol.nblocks, "#levels %d", #levels)
  local culled, per_level, bytes, keys = 0, {}, 0, 0
  for _ in pairs(levels) do keys = keys + 1 end
  expect(keys == vol.nblocks, "levels has %d keys, a list of %d has no others", keys, vol.nblocks)
  for i = 1, vol.nblocks do
    local l = levels[i]
    if l == false then
      culled = culled + 1
    else
      expect(math.type(l) == "integer" and l >= 0 and l < vol.nlevels, "block %d: level %s", i, tostring(l))
      per_level[l] = (per_level[l] or 0) + 1
      bytes = bytes + level_bytes(l)
    end
  end
  expect(sel[1] == nil, "the selection itself has no list part")
  expect(culled == sel.culled and culled > 0, "culled %d, stats say %s (air is transparent)", culled, tostring(sel.culled))
  for k = 0, vol.nlevels - 1 do
    expect(sel.blocks_per_level[k] == (per_level[k] or 0), "blocks_per_level[%d] = %s, counted %d", k,
           tostring(sel.blocks_per_level[k]), per_level[k] or 0)
  end
  expect(sel.blocks_per_level[vol.nlevels] == nil, "blocks_per_level keyed 0..%d only", vol.nlevels - 1)
  expect(math.type(sel.bytes) == "integer" and sel.bytes == bytes, "bytes %s, counted %d", tostring(sel.bytes), bytes)
  local full = vol.nblocks * level_bytes(0)
  expect(math.abs(sel.data_reduction - full / bytes) < 1e-9 * sel.data_reduction, "data_reduction %g, want %g",
         sel.data_reduction, full / bytes)
  expect(type(sel.ms) == "number" and sel.ms >= 0, "ms %s", tostring(sel.ms))
end)

test("select: policies, levels and thresholds", function()
  local fine, coarse = select{policy = "tf", threshold = 0.0001}, select{policy = "tf", threshold = 0.1}
  expect(coarse.bytes < fine.bytes, "a larger threshold selects less (%d vs %d bytes)", coarse.bytes, fine.bytes)
  for i = 1, vol.nblocks do
    local f, c = fine.levels[i], coarse.levels[i]
    expect((f == false) == (c == false), "block %d: culling depends on the threshold", i)
    if f then expect(c >= f, "block %d finer at the larger threshold", i) end
  end
  local fixed = select{policy = "fixed", level = 2}
  expect(fixed.blocks_per_level[2] == vol.nblocks and fixed.culled == 0, "fixed level 2: all blocks at L2")
  local view = select{policy = "view", threshold = 1}
  expect(view.culled == 0, "view: the whole head is in view, %d culled", view.culled)
  local default, hybrid = select{threshold = 0.05}, select{policy = "hybrid", threshold = 0.05}
  expect(same_levels(default.levels, hybrid.levels), "the default policy is hybrid")
  local invisible = select{policy = "tf", tf = lodcast.tf{{0, 1, 1, 1, 0}, {1, 1, 1, 1, 0}}}
  expect(invisible.culled == vol.nblocks and invisible.bytes == 0 and invisible.data_reduction == math.huge,
         "an invisible TF culls everything: culled %d, bytes %d, reduction %g", invisible.culled, invisible.bytes,
         invisible.data_reduction)
end)

test("select: budget", function()
  local free = select{policy = "tf", threshold = 0.001}
  local budget = free.bytes / 2 / 2 ^ 20
  local fitted = select{policy = "tf", threshold = 0.001, budget_mb = budget}
  expect(fitted.bytes <= free.bytes / 2 and fitted.bytes > free.bytes / 4, "budget %d bytes: selected %d",
         free.bytes // 2, fitted.bytes)
  local roomy = select{policy = "tf", threshold = 0.01, budget_mb = free.bytes * 4 / 2 ^ 20}
  local loose = select{policy = "tf", threshold = 0.01}
  expect(roomy.bytes > loose.bytes and roomy.bytes <= free.bytes * 4, "room left: the fit refines (%d > %d)",
         roomy.bytes, loose.bytes)
  expect_error(function() select{policy = "tf", budget_mb = 1e-6} end, {"budget", "below the coarsest selection", "bytes"},
               "a budget below the coarsest selection")
end)

---------------------------------------------------------------------------
-- Rendering with a selection

-- blocks_per_level of render stats, 0 where a level has none
local function render_counts(stats)
  local t = {}
  for k = 0, vol.nlevels - 1 do t[k] = stats.blocks_per_level[k] or 0 end
  return t
end

test("render with lod attaches img.stats.lod", function()
  local lod = {policy = "tf", threshold = 0.01}
  local img = renderer:render(vol, {camera = head_camera(), tf = TF, lod = lod})
  local st = img.stats.lod
  expect(type(st) == "table", "stats.lod missing")
  local sel = select(lod)
  expect(st.bytes == sel.bytes and st.culled == sel.culled and st.data_reduction == sel.data_reduction,
         "render's lod stats match select's (bytes %s vs %s)", tostring(st.bytes), tostring(sel.bytes))
  expect(st.levels == nil, "stats.lod has no levels list")
  local counts = render_counts(img.stats)
  for k = 0, vol.nlevels - 1 do
    expect(st.blocks_per_level[k] == sel.blocks_per_level[k], "lod.blocks_per_level[%d]", k)
    expect(counts[k] == st.blocks_per_level[k], "the render used %d blocks at L%d, the selection %d", counts[k], k,
           st.blocks_per_level[k])
  end
  expect(img.stats.culled == st.culled, "render culled %s, selection %d", tostring(img.stats.culled), st.culled)
  expect(renderer:render(vol, {camera = head_camera(), tf = TF}).stats.lod == nil, "no lod: no stats.lod")
end)

test("render with levels = sel.levels", function()
  local lod = {policy = "hybrid", threshold = 0.05}
  local sel = select(lod)
  local a = renderer:render(vol, {camera = head_camera(), tf = TF, levels = sel.levels})
  local b = renderer:render(vol, {camera = head_camera(), tf = TF, lod = lod})
  expect(a.stats.culled == sel.culled, "culled %s vs %d", tostring(a.stats.culled), sel.culled)
  local counts = render_counts(a.stats)
  for k = 0, vol.nlevels - 1 do
    expect(counts[k] == sel.blocks_per_level[k], "L%d: %d rendered, %d selected", k, counts[k], sel.blocks_per_level[k])
  end
  local differ = 0
  for y = 0, SIZE - 1 do
    for x = 0, SIZE - 1 do
      local r1, g1, b1, a1 = a:pixel(x, y)
      local r2, g2, b2, a2 = b:pixel(x, y)
      if r1 ~= r2 or g1 ~= g2 or b1 ~= b2 or a1 ~= a2 then differ = differ + 1 end
    end
  end
  expect(differ == 0, "levels= from select and lod= with the same options differ in %d pixels", differ)
  -- a hand-made selection: everything culled but one block
  local only = {}
  for i = 1, vol.nblocks do only[i] = false end
  only[38] = 0
  local c = renderer:render(vol, {camera = head_camera(), tf = TF, levels = only})
  expect(c.stats.culled == vol.nblocks - 1 and render_counts(c.stats)[0] == 1, "one block kept, %s culled",
         tostring(c.stats.culled))
  only[3] = 7
  expect_error(function() renderer:render(vol, {camera = head_camera(), tf = TF, levels = only}) end,
               {"levels", "block 3"}, "a selection with level 7")
  only[3], only[2] = false, 1.5
  expect_error(function() renderer:render(vol, {camera = head_camera(), tf = TF, levels = only}) end,
               {"levels", "block 2"}, "a selection with a fractional level")
  only[2], only[96] = false, nil
  expect_error(function() renderer:render(vol, {camera = head_camera(), tf = TF, levels = only}) end,
               {"one level per block", "96 blocks", "95"}, "a selection with a hole at the end")
end)

---------------------------------------------------------------------------
-- Lua policy functions

test("a policy function gets the documented block fields and ctx", function()
  local calls, seen, eye = 0, {}, {102.4, -420, 10}
  local spacing, dims = vol.spacing, vol.dims
  local sel = select{threshold = 0.125, policy = function(b, ctx)
    calls = calls + 1
    expect(math.type(b.index) == "integer" and b.index == calls, "block %s called as call %d", tostring(b.index), calls)
    expect(ctx.nlevels == 5 and ctx.nblocks == 96 and ctx.threshold == 0.125,
           "ctx nlevels %s nblocks %s threshold %s", tostring(ctx.nlevels), tostring(ctx.nblocks), tostring(ctx.threshold))
    local g = b.grid_position
    expect(#g == 3 and math.type(g[1]) == "integer", "grid_position is three integers")
    expect(b.index == 1 + g[1] + 4 * (g[2] + 4 * g[3]), "block %d: grid_position %d,%d,%d is not its row-major position",
           b.index, g[1], g[2], g[3])
    local d2 = 0
    for a = 1, 3 do
      local lo = g[a] * 16 * spacing[a]
      local hi = math.min((g[a] + 1) * 16, dims[a]) * spacing[a]
      expect(math.abs(b.centre[a] - (lo + hi) / 2) < 1e-9, "block %d: centre[%d] %g, want %g", b.index, a, b.centre[a],
             (lo + hi) / 2)
      d2 = d2 + (b.centre[a] - eye[a]) ^ 2
    end
    expect(math.abs(b.distance - math.sqrt(d2)) < 1e-6, "block %d: distance %g, want %g", b.index, b.distance, math.sqrt(d2))
    expect(0 <= b.min and b.min <= b.mean and b.mean <= b.max and b.max <= 1, "block %d: min %g mean %g max %g",
           b.index, b.min, b.mean, b.max)
    local voxels, bins = 0, 0
    for i, n in ipairs(b.histogram) do
      expect(math.type(n) == "integer" and n >= 0, "histogram[%d] = %s", i, tostring(n))
      voxels, bins = voxels + n, bins + 1
    end
    local zext = math.min(16, dims[3] - g[3] * 16)
    expect(bins == 32 and voxels == 16 * 16 * zext, "block %d: %d bins, %d voxels (want 32 bins, %d voxels)", b.index,
           bins, voxels, 16 * 16 * zext)
    expect(b.rms[0] == 0, "rms[0] is %s", tostring(b.rms[0]))
    for k = 1, 4 do expect(type(b.rms[k]) == "number" and b.rms[k] >= 0, "rms[%d] = %s", k, tostring(b.rms[k])) end
    expect(b.rms[5] == nil, "rms keyed 0..4 only")
    expect(b.screen_size > 0 and type(b.in_view) == "boolean", "screen_size %s, in_view %s", tostring(b.screen_size),
           tostring(b.in_view))
    expect(b.class == "transparent" or b.class == "homogeneous" or b.class == "varying", "class %s", tostring(b.class))
    expect(b.zeta >= 0 and (b.class == "varying" or b.zeta == 0), "class %s with zeta %g", b.class, b.zeta)
    seen[b.index] = b.class
    if b.index % 3 == 0 then return nil end -- culled
    return b.index % 5
  end}
  expect(calls == 96, "called %d times for 96 blocks", calls)
  for i = 1, 96 do
    local want = i % 3 ~= 0 and i % 5
    expect(sel.levels[i] == want, "block %d: level %s, the function returned %s", i, tostring(sel.levels[i]),
           tostring(want))
  end
  local tf = select{policy = "tf", threshold = 0.001}
  for i = 1, 96 do
    expect((tf.levels[i] == false) == (seen[i] == "transparent"), "block %d: class %s but tf %s it", i, seen[i],
           tf.levels[i] == false and "culls" or "keeps")
  end
end)

-- The built-in policies, written in Lua from the documented fields.
local lua_policies = {
  tf = function(b, ctx)
    if b.class == "transparent" then return nil end
    if b.class == "homogeneous" then return ctx.nlevels - 1 end
    local k = ctx.nlevels - 1
    while k > 0 and b.zeta * b.rms[k] > ctx.threshold do k = k - 1 end
    return k
  end,
  view = function(b, ctx)
    if not b.in_view then return nil end
    local k = ctx.nlevels - 1
    while k > 0 and b.screen_size * 2 ^ k > ctx.threshold do k = k - 1 end
    return k
  end,
  hybrid = function(b, ctx)
    if b.class == "transparent" or not b.in_view then return nil end
    if b.class == "homogeneous" then return ctx.nlevels - 1 end
    local k = ctx.nlevels - 1
    while k > 0 and b.zeta * b.rms[k] * b.screen_size * 2 ^ k > ctx.threshold do k = k - 1 end
    return k
  end,
}

test("Lua versions of tf, view and hybrid select what the C ones do", function()
  local cases = {{"tf", 0.0005}, {"tf", 0.003}, {"view", 5}, {"view", 12}, {"hybrid", 0.002}, {"hybrid", 0.02}}
  local camera = lodcast.camera{eye = {60, -150, 40}, target = {102.4, 102.4, 70}, up = {0, 0, -1}, fov = 40}
  for _, case in ipairs(cases) do
    local name, threshold = case[1], case[2]
    local c = select{policy = name, threshold = threshold, camera = camera}
    local lua = select{policy = lua_policies[name], threshold = threshold, camera = camera}
    local same, at = same_levels(c.levels, lua.levels)
    expect(same, "%s at %g: block %s differs (C %s, Lua %s)", name, threshold, tostring(at), tostring(c.levels[at]),
           tostring(lua.levels[at]))
    expect(c.bytes == lua.bytes and c.culled == lua.culled, "%s at %g: stats differ", name, threshold)
    local distinct = 0
    for k = 0, vol.nlevels - 1 do distinct = distinct + (c.blocks_per_level[k] > 0 and 1 or 0) end
    expect(distinct >= 2 or c.culled > 0, "%s at %g: a trivial selection tests nothing", name, threshold)
  end
end)

test("a Lua policy may be budgeted and rendered", function()
  local lod = {policy = lua_policies.tf, threshold = 0.0005}
  local free = select(lod)
  lod.budget_mb = free.bytes / 3 / 2 ^ 20
  local fitted = select(lod)
  expect(fitted.bytes <= free.bytes / 3, "budget: %d bytes of %d", fitted.bytes, free.bytes // 3)
  local img = renderer:render(vol, {camera = head_camera(), tf = TF, lod = lod})
  expect(img.stats.lod.bytes == fitted.bytes, "render with a Lua policy: lod bytes %s", tostring(img.stats.lod.bytes))
end)

-- A policy returning `bad` at block `at`, 0 elsewhere.
local function returning(bad, at)
  return function(b) if b.index == at then return bad end return 0 end
end

test("a policy returning bad values is an error naming the block", function()
  local cases = {
    {5, 10, "5"}, {99, 1, "99"}, {-1, 96, "-1"}, {"1", 7, "1"}, {"x", 7, "x"}, {1.5, 20, "1.5"}, {true, 33, "true"},
    {{}, 40, "table"}, {0 / 0, 41, "nan"}, {math.huge, 42, "inf"},
  }
  for _, c in ipairs(cases) do
    local bad, at, shown = c[1], c[2], c[3]
    expect_error(function() select{policy = returning(bad, at)} end, {"block " .. at, shown, "0..4", "false to cull"},
                 format("returning %s at block %d", tostring(bad), at))
  end
  -- integral floats are levels
  local sel = select{policy = function() return 2.0 end}
  expect(sel.blocks_per_level[2] == 96, "returning 2.0: L2")
  -- false culls, like nil
  local culled = select{policy = function(b) if b.index <= 10 then return false end return 1 end}
  expect(culled.culled == 10 and culled.levels[10] == false and culled.levels[11] == 1, "returning false: %d culled",
         culled.culled)
  -- an error in render's lod= names the block too
  expect_error(function()
    renderer:render(vol, {camera = head_camera(), tf = TF, lod = {policy = returning(7, 3)}})
  end, {"block 3", "7"}, "render with a bad policy")
end)

test("an error inside the policy is reported with the block", function()
  local err = expect_error(function()
    select{policy = function(b) if b.index == 12 then error("deliberate failure") end return 0 end}
  end, {"block 12", "deliberate failure"}, "error() at block 12")
  expect(err:find("test_lod.lua", 1, true), "the message names where: %q", err)
  local trace = err:find("stack traceback:", 1, true)
  expect(trace and err:find("test_lod.lua:%d+: in function", trace), "the policy's traceback is kept: %q", err)
  expect_error(function() select{policy = function(b) return b.no_such_field.x end} end, {"block 1", "no_such_field"},
               "indexing nil at block 1")
  expect_error(function() select{policy = function(b) if b.index == 4 then error({code = 1}) end return 0 end} end,
               {"block 4", "table"}, "an error object that is not a string")
  -- the state is usable afterwards
  expect(#select{policy = "tf"}.levels == 96, "select works after a failed policy")
end)

test("an unchanged selection comes from the volume's cache", function()
  local lod = {policy = "hybrid", threshold = 1e-3, budget_mb = 0.2}
  local a = select(lod)
  local b = select(lod)
  expect(a.cached == false and b.cached == true, "select: first made (%s), then cached (%s)", tostring(a.cached),
         tostring(b.cached))
  expect(same_levels(a.levels, b.levels) and a.bytes == b.bytes, "the cached selection is the first one")
  local moved = select{policy = "hybrid", threshold = 1e-3, budget_mb = 0.2,
                       camera = {eye = {102.4, -300, 10}, target = {102.4, 102.4, 70}, up = {0, 0, -1}, fov = 30}}
  expect(moved.cached == false, "a new camera: a new selection")
  local frames = {}
  for i = 1, 2 do
    frames[i] = renderer:render(vol, {camera = head_camera(), tf = TF, lod = lod})
  end
  expect(frames[1].stats.lod.cached == true and frames[2].stats.lod.cached == true, "render's lod: from the cache")
  local d = lodcast.diff(frames[1], frames[2])
  expect(d.de76.max == 0, "an unchanged frame gives the same image (max Delta E %g)", d.de76.max)
  local fn = select{policy = function() return 0 end}
  expect(fn.cached == false and select{policy = function() return 0 end}.cached == false,
         "a function policy is never cached")
  -- prefetched selections are kept too: the next frames find theirs
  local function cam_at(y) return {eye = {102.4, y, 10}, target = {102.4, 102.4, 70}, up = {0, 0, -1}, fov = 30} end
  local img = renderer:render(vol, {camera = cam_at(-410), tf = TF, lod = lod, prefetch = {cam_at(-400), cam_at(-390)}})
  expect(img.stats.lod.cached == false, "a new camera's frame is selected anew")
  local nxt = renderer:render(vol, {camera = cam_at(-400), tf = TF, lod = lod, prefetch = {cam_at(-390), cam_at(-380)}})
  expect(nxt.stats.lod.cached == true, "the next frame finds the selection prefetched for it")
  expect(select{policy = "hybrid", threshold = 1e-3, budget_mb = 0.2, camera = cam_at(-380)}.cached == true,
         "and so does the camera it prefetched")
  local other <close> = assert(lodcast.open(vol.path))
  expect(lodcast.select(other, select_opts(lod)).cached == false, "another volume has its own cache")
end)

test("bad policy names and option types are errors", function()
  expect_error(function() select{policy = "fastest"} end, {"unknown policy", "fastest"}, "unknown policy name")
  expect_error(function() select{policy = 42} end, "policy must be a name or a function", "policy 42")
  expect_error(function() select{threshold = "abc"} end, "option 'threshold' must be a number", "threshold a word")
  expect_error(function() select{threshold = {}} end, "option 'threshold' must be a number", "threshold a table")
  expect_error(function() select{threshold = -1} end, "threshold must be a finite number >= 0", "threshold -1")
  expect_error(function() select{threshold = 0 / 0} end, "threshold", "threshold NaN")
  expect_error(function() select{budget_mb = "lots"} end, "option 'budget_mb' must be a number", "budget a word")
  expect_error(function() select{budget_mb = true} end, "option 'budget_mb' must be a number", "budget a boolean")
  expect_error(function() select{budget_mb = math.huge} end, "budget_mb must be a finite number", "budget inf")
  expect_error(function() select{policy = "fixed", level = 1.5} end, {"level", "integer"}, "level 1.5")
  expect_error(function() select{policy = "fixed", level = 5} end, "0..4", "level 5")
  expect_error(function() lodcast.select(vol) end, "table expected", "no options")
  expect_error(function() lodcast.select(vol, {tf = TF}) end, "camera", "no camera")
  expect_error(function()
    renderer:render(vol, {camera = head_camera(), tf = TF, lod = {policy = "nope"}})
  end, {"unknown policy", "nope"}, "render with an unknown policy")
  expect_error(function() renderer:render(vol, {camera = head_camera(), tf = TF, lod = "tf"}) end,
               "option 'lod' must be a table", "lod not a table")
end)

if vol then vol:close() end
harness.finish()
