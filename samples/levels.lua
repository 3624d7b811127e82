-- The bundled CT chest at each uniform level of detail, L0 (full resolution)
-- to Lmax (one value per block), each with its CIE76 Delta E against the CPU
-- reference renderer at the same view: a table on stdout and a labelled sheet.
--
--   lodcast samples/levels.lua [OUT]
--
-- OUT defaults to out/levels.png; the brick file ct-chest.lcv is made beside it
-- on the first run. Delta E is CIE76 (thesis eq. 2.8) per pixel, summarised as
-- mean, 99th percentile and max over the image. On a terminal a bar shows
-- the progress (lodcast.progress; `lodcast --quiet` turns it off).

local sheet = lodcast.sheet

local out = arg[1] or "out/levels.png"
local SIZE = 192
local TF = "ct-skin-bone"

package.path = lodcast.files.dirname(arg[0]) .. "/?.lua;" .. package.path
local chest = require "chest"
local out_dir = lodcast.files.dirname(out)

local vol = chest.open(out_dir)

local eye, centre, up = chest.front_view(vol)
local camera = lodcast.camera{eye = eye, target = centre, up = up, fov = 28}

-- The reference (the slow step) and each level, under a bar on a terminal;
-- the table is printed once they are done, so the bar never cuts its lines.
local bar <close> = lodcast.progress(vol.nlevels + 1, "levels")
local reference = assert(lodcast.reference(vol, {camera = camera, tf = TF, width = SIZE, height = SIZE}))
bar:step()

local renderer = lodcast.renderer{width = SIZE, height = SIZE}
local images, labels = {reference}, {"reference"}
local rows = {string.format("%-5s %12s %9s  %8s %8s %8s", "level", "atlas bytes", "ms", "dE mean", "dE p99", "dE max")}
for level = 0, vol.nlevels - 1 do
  local img = renderer:render(vol, {camera = camera, tf = TF, level = level})
  local d = lodcast.diff(img, reference).de76
  rows[#rows + 1] = string.format("L%-4d %12d %9.1f  %8.3f %8.3f %8.3f", level, img.stats.atlas_bytes,
                                  img.stats.ms.total, d.mean, d.p99, d.max)
  images[#images + 1] = img
  labels[#labels + 1] = string.format("L%d  dE76 mean %.2f\np99 %.1f  max %.1f", level, d.mean, d.p99, d.max)
  bar:step()
end
bar:done()
print(string.format("reference (CPU, L0, double precision): %.0f ms", reference.stats.ms.total))
print(table.concat(rows, "\n"))
assert(sheet{images = images, labels = labels, columns = 3, label_scale = 1,
             title = "CT chest, uniform levels; CIE76 Delta E against the CPU reference"}:save(out))
print("wrote " .. out)
