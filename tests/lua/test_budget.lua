-- Tests of the LOD budget's two modes (src/lod.c fit_budget, src/lua_lod.c
-- budget=): fill (budget_mb = MB, budget = MB, or budget = {mb =, fill = true})
-- spends what a policy leaves of the budget on refining blocks; a cap
-- (budget = {mb =, fill = false}, `render --budget MB --no-fill`) only
-- coarsens the policy's choice where it is over. Run as
-- `lodcast tests/lua/test_budget.lua` from the repository root; prints
-- "ok NAME" / "FAIL NAME: why" and "N passed, N failed"; exits non-zero on a
-- failure.
--
-- Environment (set by tests/run.sh, with fallbacks for a run by hand):
-- LODCAST (the binary), LODCAST_TEST_DATA (tests/data), LODCAST_TMP (scratch).

local format = string.format

package.path = lodcast.files.dirname(arg[0]) .. "/?.lua;" .. package.path
local harness = require "harness"
local test, expect, expect_error = harness.test, harness.expect, harness.expect_error

local quote = lodcast.files.shell_quote
local LODCAST = os.getenv("LODCAST") or "build/lodcast"
local TMP = harness.scratch("lua_budget")
local HEAD = harness.data .. "/ct-head-64x64x93-i16/quarter.nhdr"
local HEAD_LCV = TMP .. "/head.lcv"
local SIZE = 64
local FOCUS = 30 -- blocks the focus policy wants at full resolution
local MB = 1048576

local vol, renderer
local camera = lodcast.camera{eye = {102.4, -420, 10}, target = {102.4, 102.4, 70}, up = {0, 0, -1}, fov = 30}

-- The focus policy: L0 for the FOCUS blocks nearest the centre of the head
-- (by index, so the choice depends on nothing else), the coarsest level for
-- every other block.
local focus_set
local function focus(block, ctx)
  return focus_set[block.index] and 0 or ctx.nlevels - 1
end

local function select(lod)
  local o = {camera = camera, tf = "ct-skin-bone", width = SIZE, height = SIZE}
  for k, v in pairs(lod) do o[k] = v end
  return lodcast.select(vol, o)
end

test("setup: the CT head, its focus blocks", function()
  assert(lodcast.preprocess{input = HEAD, output = HEAD_LCV, quiet = true})
  vol = assert(lodcast.open(HEAD_LCV))
  renderer = lodcast.renderer{width = SIZE, height = SIZE}
  local g = vol.grid
  local order = {}
  for i = 1, vol.nblocks do
    local x, y, z = (i - 1) % g[1], (i - 1) // g[1] % g[2], (i - 1) // (g[1] * g[2])
    local dx, dy, dz = x - (g[1] - 1) / 2, y - (g[2] - 1) / 2, z - (g[3] - 1) / 2
    order[i] = {i = i, d = dx * dx + dy * dy + dz * dz}
  end
  table.sort(order, function(a, b) return a.d < b.d or (a.d == b.d and a.i < b.i) end)
  focus_set = {}
  for k = 1, FOCUS do focus_set[order[k].i] = true end
  expect(vol.nblocks > 2 * FOCUS, "%d blocks", vol.nblocks)
end)

test("no budget: the policy's own choice, exactly its 30 L0 blocks", function()
  local sel = select{policy = focus}
  expect(sel.blocks_per_level[0] == FOCUS and sel.culled == 0, "L0 %d, culled %d", sel.blocks_per_level[0], sel.culled)
end)

test("a large budget with fill = false gives the policy exactly its choice", function()
  local free, capped = select{policy = focus}, select{policy = focus, budget = {mb = 64, fill = false}}
  expect(capped.blocks_per_level[0] == FOCUS, "L0 %d, not %d", capped.blocks_per_level[0], FOCUS)
  expect(capped.bytes == free.bytes, "bytes %d, the policy's %d", capped.bytes, free.bytes)
  for i = 1, vol.nblocks do
    expect(capped.levels[i] == free.levels[i], "block %d: %s, the policy chose %s", i, tostring(capped.levels[i]),
           tostring(free.levels[i]))
  end
end)

test("the same budget with fill (the default) refines past the policy's choice", function()
  local filled = select{policy = focus, budget = {mb = 64, fill = true}}
  local as_mb, as_number = select{policy = focus, budget_mb = 64}, select{policy = focus, budget = 64}
  local base = select{policy = focus}
  expect(filled.blocks_per_level[0] > FOCUS and filled.bytes > base.bytes, "fill: L0 %d, %d bytes (policy: %d)",
         filled.blocks_per_level[0], filled.bytes, base.bytes)
  expect(filled.bytes <= 64 * MB, "fill stays within the budget")
  for i = 1, vol.nblocks do
    expect(as_mb.levels[i] == filled.levels[i] and as_number.levels[i] == filled.levels[i],
           "block %d: budget_mb = 64 and budget = 64 fill as {mb = 64} does", i)
  end
end)

test("a small budget with fill = false still coarsens to fit, the atlas within it", function()
  local base = select{policy = focus}
  local budget = 0.1 -- MB: less than the policy's choice needs
  expect(base.bytes > budget * MB, "the policy's %d bytes must exceed the budget", base.bytes)
  local lod = {policy = focus, budget = {mb = budget, fill = false}}
  local sel = select(lod)
  expect(sel.blocks_per_level[0] < FOCUS and sel.bytes <= budget * MB, "L0 %d, %d bytes", sel.blocks_per_level[0],
         sel.bytes)
  local img = renderer:render(vol, {camera = camera, tf = "ct-skin-bone", lod = lod})
  expect(img.stats.atlas_bytes <= budget * MB, "atlas %d bytes over a budget of %d", img.stats.atlas_bytes,
         math.floor(budget * MB))
  -- fill under the same small budget coarsens the same way: nothing is left to spend
  local filled = select{policy = focus, budget = {mb = budget}}
  expect(filled.bytes <= budget * MB and filled.bytes >= sel.bytes, "fill %d bytes, cap %d", filled.bytes, sel.bytes)
end)

test("selections of fill and cap are told apart by the LOD cache", function()
  local lod = {policy = "hybrid", threshold = 1e-3}
  local base = select(lod)
  lod.budget = {mb = 64, fill = true}
  local filled = select(lod)
  lod.budget = {mb = 64, fill = false}
  local capped = select(lod)
  expect(capped.bytes == base.bytes and filled.bytes > base.bytes, "hybrid: base %d, cap %d, fill %d", base.bytes,
         capped.bytes, filled.bytes)
end)

test("budget misuse is an error", function()
  expect_error(function() select{budget = 8, budget_mb = 8} end, "budget or budget_mb, not both", "both")
  expect_error(function() select{budget = "8"} end, "budget must be a number of MB", "a string")
  expect_error(function() select{budget = {fill = false}} end, "budget needs mb", "no mb")
  expect_error(function() select{budget = {mb = 8, fil = false}} end, "unknown option 'fil'", "unknown key")
  expect_error(function() select{budget = {mb = 8, fill = "no"}} end, "fill", "fill not a boolean")
end)

-- `lodcast render ... --budget MB [--no-fill]`: the summary's blocks per level.
local function cli_levels(extra)
  local cmd = format("%s render %s -o %s --size %dx%d %s 2>&1", quote(LODCAST), quote(HEAD_LCV),
                     quote(TMP .. "/cli.png"), SIZE, SIZE, extra)
  local p = io.popen(cmd)
  local out = p:read("a")
  local ok = p:close()
  return ok, out, out:match("blocks per level ([%d/]+)")
end

test("render --no-fill: the hybrid policy's levels under a large budget; --budget alone fills", function()
  local ok1, out1, plain = cli_levels("--lod hybrid")
  local ok2, out2, capped = cli_levels("--lod hybrid --budget 64 --no-fill")
  local ok3, out3, filled = cli_levels("--lod hybrid --budget 64")
  expect(ok1 and ok2 and ok3 and plain and capped and filled, "runs: %s | %s | %s", out1, out2, out3)
  expect(capped == plain, "--no-fill %s, the policy's %s", capped, plain)
  expect(filled ~= plain, "--budget alone fills: %s, the policy's %s", filled, plain)
  expect(out2:find("budget 64 MB (no fill)", 1, true), "summary: %s", out2)
  local ok4, out4 = cli_levels("--lod hybrid --no-fill")
  expect(not ok4 and out4:find("--no-fill needs --budget", 1, true), "--no-fill alone: %s", out4)
end)

vol:close()
harness.finish()
