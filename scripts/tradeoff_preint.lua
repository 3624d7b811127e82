-- What pre-integrated TF tables buy and cost (docs/TRADEOFF.md, "Pre-integrated
-- TF tables"): per dataset and TF, per step, kernel ms and Delta E against a
-- fine reference, plain sampling against `preintegrate = true`.
--
--   lodcast scripts/tradeoff_preint.lua [DATASET...] [--runs=N] [--out=DIR] [--size=N]
--
-- DATASET is ct-chest or bonsai (both by default), with the camera of
-- scripts/tradeoff.lua and two TFs: the dataset's own ("default") and a sharp
-- one ("spike": opacity 1 at one value, 0 one stored value either side,
-- SPIKE[name] of the range). Steps 0.5, 1, 2, 4, at L0, ii, SIZE x SIZE
-- (default 256). The fine reference is the CPU reference at step 0.05,
-- pre-integrated (each segment integrated in double: at that step it has
-- converged where plain sampling has not yet for the spike; the table's
-- header line gives the plain reference's distance to it). Kernel ms: the
-- median over --runs (default 3) of img.stats.ms.render, plain and
-- pre-integrated frames rendered in turns; bake ms: the first
-- frame's img.stats.ms.upload at that step (the TF tables are baked anew when
-- the step changes; the atlas is resident already). It prints markdown
-- tables and writes, in DIR (default out/tradeoff):
--
--   DATASET_preint.md                                     the tables
--   DATASET_spike_step2_{plain,preint}.png, ..._reference.png   the spike at step 2

local format = string.format
local files = lodcast.files
local common = dofile(files.dirname(arg[0]) .. "/tradeoff_common.lua")
local measure = dofile(files.dirname(arg[0]) .. "/measure.lua")

local USAGE = "usage: lodcast scripts/tradeoff_preint.lua [ct-chest] [bonsai] [--runs=N] [--out=DIR] [--size=N]"
local opt = {runs = 3, out = "out/tradeoff", size = 256}
local wanted = common.parse_args(arg, "tradeoff_preint", USAGE, opt, {runs = common.integer_in(1, 100),
                                 out = common.nonempty, size = common.integer_in(16, 2048)})

local STEPS = {0.5, 1, 2, 4}
local REF_STEP = 0.05
local SPIKE = {["ct-chest"] = 0.40, bonsai = 0.30}

local function spike_tf(v)
  local d = 1 / 255
  return lodcast.tf{{0, 0, 0, 0, 0}, {v - d, 1, 0.8, 0.6, 0}, {v, 1, 0.8, 0.6, 1}, {v + d, 1, 0.8, 0.6, 0}}
end

local function de(d) return format("%.2f | %.2f", d.de76.mean, d.de76.p99) end

files.mkdir(opt.out)
local renderer = assert(lodcast.renderer{width = opt.size, height = opt.size})
for _, name in ipairs(wanted) do
  local vol, camera = common.open_dataset(name, opt.out)
  local lines = {}
  for _, tfcase in ipairs{{"default", common.DATASETS[name].tf}, {"spike", spike_tf(SPIKE[name])}} do
    local what, tf = tfcase[1], tfcase[2]
    print(format("%s %s: references at step %g", name, what, REF_STEP))
    local function reference(pre)
      return assert(lodcast.reference(vol, {camera = camera, tf = tf, step = REF_STEP, width = opt.size,
                                            height = opt.size, preintegrate = pre}))
    end
    local ref, plain_ref = reference(true), reference(false)
    lines[#lines + 1] = format("%s, TF %s, %dx%d, L0, ii; Delta E (CIE76) mean | p99 against the pre-integrated " ..
                               "reference at step %g (the plain reference there: mean %.2f, p99 %.2f from it); " ..
                               "kernel ms: median of %d", name, what == "spike" and format("spike at %g", SPIKE[name])
                               or "default", opt.size, opt.size, REF_STEP, lodcast.diff(plain_ref, ref).de76.mean,
                               lodcast.diff(plain_ref, ref).de76.p99, opt.runs)
    lines[#lines + 1] = ""
    lines[#lines + 1] = "| step | plain ms | pre-integrated ms | bake ms | plain dE76 mean | p99 | pre-integrated mean | p99 |"
    lines[#lines + 1] = "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
    if what == "spike" then assert(ref:save(format("%s/%s_spike_step2_reference.png", opt.out, name))) end
    for _, step in ipairs(STEPS) do
      -- plain and pre-integrated frames in turns, so that the machine's load falls on both alike; the
      -- first round bakes the tables (and at the first step builds the kernels) and is left out
      local times, imgs, bake = {{}, {}}, {}, nil
      for run = 1, opt.runs + 1 do
        for m, pre in ipairs{false, true} do
          if imgs[m] then imgs[m]:close() end
          imgs[m] = assert(renderer:render(vol, {camera = camera, tf = tf, step = step, level = 0, preintegrate = pre}))
          if run == 1 and pre then bake = imgs[m].stats.ms.upload end
          if run > 1 then times[m][#times[m] + 1] = imgs[m].stats.ms.render end
        end
      end
      local ms, diffs = {}, {}
      for m, pre in ipairs{false, true} do
        ms[m], diffs[m] = measure.median(times[m]), lodcast.diff(imgs[m], ref)
        if what == "spike" and step == 2 then
          assert(imgs[m]:save(format("%s/%s_spike_step2_%s.png", opt.out, name, pre and "preint" or "plain")))
        end
        imgs[m]:close()
      end
      lines[#lines + 1] = format("| %g | %.0f | %.0f | %.0f | %s | %s |", step, ms[1], ms[2], bake, de(diffs[1]),
                                 de(diffs[2]))
      print(lines[#lines])
    end
    lines[#lines + 1] = ""
    ref:close()
    plain_ref:close()
  end
  local f = assert(io.open(format("%s/%s_preint.md", opt.out, name), "w"))
  assert(f:write(table.concat(lines, "\n")))
  f:close()
  vol:close()
end
