-- The bundled CT chest at each uniform level of detail, L0 (full resolution)
-- to Lmax (one value per block), each with its CIE76 Delta E against the CPU
-- reference renderer at the same view: a table on stdout and a labelled sheet.
--
--   lodcast samples/levels.lua [OUT]
--
-- OUT defaults to out/levels.png; the brick file ct-chest.lcv is made beside it
-- on the first run. Delta E is CIE76 (thesis eq. 2.8) per pixel, summarised as
-- mean, 99th percentile and max over the image.

local sheet = lodcast.sheet

local out = arg[1] or "out/levels.png"
local SIZE = 192
local TF = "ct-skin-bone"

local files = lodcast.files
local script_dir = files.dirname(arg[0])
local INPUT = script_dir .. "/data/ct-chest-256x256x133-u8/LIDC2.mha"
local out_dir = files.dirname(out)

files.mkdir(out_dir)
local vol = files.prepped(INPUT, out_dir .. "/ct-chest.lcv")

-- From the front (+y here; the file's direction matrix is not applied, so -z
-- is the head), a little to the side and above.
local centre = {}
for i = 1, 3 do centre[i] = vol.dims[i] * vol.spacing[i] / 2 end
local camera = lodcast.camera{
  eye = {centre[1] + 300, centre[2] + 820, centre[3] - 160},
  target = centre, up = {0, 0, -1}, fov = 28,
}

local reference = assert(lodcast.reference(vol, {camera = camera, tf = TF, width = SIZE, height = SIZE}))
print(string.format("reference (CPU, L0, double precision): %.0f ms", reference.stats.ms.total))

local renderer = lodcast.renderer{width = SIZE, height = SIZE}
local images, labels = {reference}, {"reference"}
print(string.format("%-5s %12s %9s  %8s %8s %8s", "level", "atlas bytes", "ms", "dE mean", "dE p99", "dE max"))
for level = 0, vol.levels - 1 do
  local img = renderer:render(vol, {camera = camera, tf = TF, level = level})
  local d = lodcast.diff(img, reference).de76
  print(string.format("L%-4d %12d %9.1f  %8.3f %8.3f %8.3f", level, img.stats.atlas_bytes,
                      img.stats.ms.total, d.mean, d.p99, d.max))
  images[#images + 1] = img
  labels[#labels + 1] = string.format("L%d  dE76 mean %.2f\np99 %.1f  max %.1f", level, d.mean, d.p99, d.max)
end
assert(sheet{images = images, labels = labels, columns = 3, label_scale = 1,
             title = "CT chest, uniform levels; CIE76 Delta E against the CPU reference"}:save(out))
print("wrote " .. out)
