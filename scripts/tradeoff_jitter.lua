-- What jittered first-sample offsets buy and cost (docs/TRADEOFF.md, "Jitter"):
-- per dataset and view, per step, frame ms and Delta E against a fine reference,
-- without and with `jitter = true`.
--
--   lodcast scripts/tradeoff_jitter.lua [DATASET...] [--runs=N] [--out=DIR] [--size=N]
--
-- DATASET is ct-chest or bonsai (both by default). Views: "overview" (the
-- dataset's camera and TF of scripts/tradeoff.lua) and "close-up" (its eye a
-- fifth of the way to the target, and a sharp TF, opacity 0 to 0.9 between 0.30
-- and 0.34 of the value range: a surface, where unjittered samples at the same
-- depths along neighbouring rays draw wood-grain rings). Steps 0.5, 1, 2, at
-- L0, ii, at SIZE x SIZE (default 512). The reference is the CPU reference of
-- the same view at step 0.1, unjittered (fine enough that neither jitter nor
-- rings are in it). Frame ms is the median over --runs (default 3) of
-- img.stats.ms.render (the kernel). It prints a markdown table and writes, in
-- DIR (default out/tradeoff):
--
--   DATASET_jitter.md                      the table
--   DATASET_closeup_step0.5_{plain,jitter}.png   the close-up at step 0.5

local format = string.format
local files = lodcast.files
local common = dofile(files.dirname(arg[0]) .. "/tradeoff_common.lua")
local measure = dofile(files.dirname(arg[0]) .. "/measure.lua")

local USAGE = "usage: lodcast scripts/tradeoff_jitter.lua [ct-chest] [bonsai] [--runs=N] [--out=DIR] [--size=N]"
local opt = {runs = 3, out = "out/tradeoff", size = 512}
local wanted = common.parse_args(arg, "tradeoff_jitter", USAGE, opt, {runs = common.integer_in(1, 100),
                                 out = common.nonempty, size = common.integer_in(16, 2048)})

local STEPS = {0.5, 1, 2}
local REF_STEP = 0.1
local SURFACE = lodcast.tf{{0.0, 0, 0, 0, 0}, {0.30, 0.9, 0.8, 0.6, 0}, {0.34, 0.9, 0.8, 0.6, 0.9}, {1, 1, 1, 1, 1}}

local function closeup(camera)
  local eye = {}
  for a = 1, 3 do eye[a] = camera.target[a] + 0.2 * (camera.eye[a] - camera.target[a]) end
  return lodcast.camera{eye = eye, target = camera.target, up = camera.up, fov = camera.fov}
end

files.mkdir(opt.out)
local renderer = assert(lodcast.renderer{width = opt.size, height = opt.size})
for _, name in ipairs(wanted) do
  local vol, camera = common.open_dataset(name, opt.out)
  local views = {{"overview", camera, common.DATASETS[name].tf}, {"close-up", closeup(camera), SURFACE}}
  local lines = {format("%s, %dx%d, L0, ii; Delta E (CIE76) against the reference at step %g; ms: median of %d",
                        name, opt.size, opt.size, REF_STEP, opt.runs),
                 "", "| view | step | jitter | kernel ms | dE76 mean | dE76 p99 | dE76 max |",
                 "| --- | ---: | --- | ---: | ---: | ---: | ---: |"}
  for _, v in ipairs(views) do
    local what, cam, tf = v[1], v[2], v[3]
    print(format("%s %s: reference at step %g", name, what, REF_STEP))
    local ref = assert(lodcast.reference(vol, {camera = cam, tf = tf, step = REF_STEP, width = opt.size,
                                               height = opt.size}))
    for _, step in ipairs(STEPS) do
      for _, jitter in ipairs{false, true} do
        local times, img = {}, nil
        for run = 1, opt.runs + 1 do -- the first run builds the kernel and uploads the atlas
          if img then img:close() end
          img = assert(renderer:render(vol, {camera = cam, tf = tf, step = step, level = 0, jitter = jitter}))
          if run > 1 then times[#times + 1] = img.stats.ms.render end
        end
        local d = lodcast.diff(img, ref)
        lines[#lines + 1] = format("| %s | %g | %s | %.0f | %.2f | %.2f | %.1f |", what, step, jitter and "on" or "off",
                                   measure.median(times), d.de76.mean, d.de76.p99, d.de76.max)
        print(lines[#lines])
        if what == "close-up" and step == 0.5 then
          assert(img:save(format("%s/%s_closeup_step0.5_%s.png", opt.out, name, jitter and "jitter" or "plain")))
        end
        img:close()
      end
    end
    ref:close()
  end
  local f = assert(io.open(format("%s/%s_jitter.md", opt.out, name), "w"))
  assert(f:write(table.concat(lines, "\n") .. "\n"))
  f:close()
  vol:close()
end
