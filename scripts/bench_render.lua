-- make bench-render: ms per frame of an orbit (median, min, max), samples per
-- second, and the CPU reference renderer's time for the first frame, for each
-- dataset at L0 and at a uniform L1. Usage: lodcast scripts/bench_render.lua
-- [FRAMES] [SIZE]; datasets are preprocessed into a temporary folder.
local measure = dofile(lodcast.files.dirname(arg[0]) .. "/measure.lua")
local median = measure.median
local frames = tonumber(arg[1]) or 36
local size = tonumber(arg[2]) or 512
local tmp = os.getenv("TMPDIR") or "/tmp"
local work = string.format("%s/lodcast-bench-render-%d", tmp, os.time())
assert(os.execute("mkdir -p " .. work))

local datasets = {
  {name = "bonsai", input = "tests/data/bonsai-256-u8/bonsai.nii.gz",
   tf = lodcast.tf{{0.00, 0, 0, 0, 0}, {0.12, 0.2, 0.5, 0.1, 0}, {0.25, 0.3, 0.7, 0.2, 0.1},
                   {0.45, 0.7, 0.5, 0.3, 0.5}, {1.00, 1, 1, 1, 0.9}}},
  {name = "ct-chest", input = "samples/data/ct-chest-256x256x133-u8/LIDC2.mha", tf = lodcast.tf.preset("ct-skin-bone")},
}

local renderer = assert(lodcast.renderer{width = size, height = size})
print(string.format("lodcast render benchmark: %dx%d, orbit of %d frames, step 0.5, ii", size, size, frames))
print("device: " .. renderer.device)
print(string.format("%-9s %-5s %9s %9s %9s %12s %12s %10s", "dataset", "level", "median ms", "min ms",
  "max ms", "Msamples/s", "ref ms (f1)", "ref/median"))
for _, d in ipairs(datasets) do
  local file = work .. "/" .. d.name .. ".lcv"
  assert(lodcast.preprocess{input = d.input, output = file, quiet = true})
  local vol = assert(lodcast.open(file))
  local centre, radius = measure.centre_radius(vol)
  local cams = lodcast.path.orbit{frames = frames, radius = 2.6 * radius, elevation = 20, target = centre}
  for _, level in ipairs{0, 1} do
    local times, samples = {}, 0
    local first
    for i, cam in ipairs(cams) do
      local img = renderer:render(vol, {camera = cam, tf = d.tf, step = 0.5, sampling = "ii", level = level})
      -- the first frame builds the kernel and uploads the atlas: report it apart
      if i == 1 then first = img.stats.ms.total else times[#times + 1] = img.stats.ms.render end
      samples = samples + img.stats.samples
    end
    local ms_sum = 0
    for _, t in ipairs(times) do ms_sum = ms_sum + t end
    local ref = lodcast.reference(vol, {width = size, height = size, camera = cams[1], tf = d.tf, step = 0.5})
    local med = median(times)
    print(string.format("%-9s L%-4d %9.1f %9.1f %9.1f %12.1f %12.1f %9.1fx", d.name, level, med,
      math.min(table.unpack(times)), math.max(table.unpack(times)),
      samples / (ms_sum + first) / 1000, ref.stats.ms.total, ref.stats.ms.total / med))
  end
  vol:close()
end
os.execute("rm -rf " .. work)
