-- What lighting costs: ms per frame (img.stats.ms.render, the kernel) of the
-- orbit of scripts/bench_render.lua at L0, ii, step 0.5, for each dataset,
-- unshaded or with one of the looks below. To show that unshaded frames pay
-- nothing, run it under the binary before the change and after it, in turns,
-- and compare the medians of the same run:
--
--   lodcast scripts/bench_shade.lua MODE [FRAMES] [SIZE] [DIR]
--
-- MODE is plain (unshaded: what a binary without lighting runs too), shaded
-- (VTK's lighting), gradient (lighting and gradient opacity) or jitter
-- (unshaded, jittered). DIR keeps the preprocessed datasets between runs
-- (default $TMPDIR/lodcast-bench-shade). Prints one line per dataset: the mode,
-- the median, min and max ms of frames 2..FRAMES (the first builds the kernel
-- and uploads the atlas), and every frame's ms.
local measure = dofile(lodcast.files.dirname(arg[0]) .. "/measure.lua")
local mode = arg[1]
local looks = {plain = {}, shaded = {shading = true}, gradient = {shading = true, gradient_opacity = {2, 20}},
               jitter = {jitter = true}}
assert(looks[mode], "usage: lodcast scripts/bench_shade.lua plain|shaded|gradient|jitter [FRAMES] [SIZE] [DIR]")
local frames = tonumber(arg[2]) or 12
local size = tonumber(arg[3]) or 512
local dir = arg[4] or (os.getenv("TMPDIR") or "/tmp") .. "/lodcast-bench-shade"
lodcast.files.mkdir(dir)

local datasets = { -- as scripts/bench_render.lua
  {name = "bonsai", input = "tests/data/bonsai-256-u8/bonsai.nii.gz",
   tf = lodcast.tf{{0.00, 0, 0, 0, 0}, {0.12, 0.2, 0.5, 0.1, 0}, {0.25, 0.3, 0.7, 0.2, 0.1},
                   {0.45, 0.7, 0.5, 0.3, 0.5}, {1.00, 1, 1, 1, 0.9}}},
  {name = "ct-chest", input = "samples/data/ct-chest-256x256x133-u8/LIDC2.mha", tf = lodcast.tf.preset("ct-skin-bone")},
}

local renderer = assert(lodcast.renderer{width = size, height = size})
for _, d in ipairs(datasets) do
  local vol = assert(lodcast.files.prepped(d.input, dir .. "/" .. d.name .. ".lcv"))
  local centre, radius = measure.centre_radius(vol)
  local cams = lodcast.path.orbit{frames = frames, radius = 2.6 * radius, elevation = 20, target = centre}
  local times = {}
  for i, cam in ipairs(cams) do
    local opts = {camera = cam, tf = d.tf, step = 0.5, sampling = "ii", level = 0}
    for k, v in pairs(looks[mode]) do opts[k] = v end
    local img = renderer:render(vol, opts)
    if i > 1 then times[#times + 1] = img.stats.ms.render end
  end
  local each = {}
  for i, t in ipairs(times) do each[i] = string.format("%.0f", t) end
  print(string.format("%-9s %-8s %dx%d median %8.1f min %8.1f max %8.1f ms: %s", d.name, mode, size, size,
    measure.median(times), math.min(table.unpack(times)), math.max(table.unpack(times)), table.concat(each, " ")))
  vol:close()
end
