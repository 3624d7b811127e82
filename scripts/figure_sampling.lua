-- make figure-sampling: the thesis's figure 5.5 redone, full, native and
-- adaptive sampling side by side.
--
--   lodcast scripts/figure_sampling.lua [--size=N] [--reduction=R] [--runs=N] [--out=DIR] [--lodcast=BIN]
--
-- For the bundled CT chest and the bonsai, with one camera and TF each: "full"
-- renders every block at L0 with fixed steps; "native" renders a hybrid
-- selection at R:1 data reduction (default 8) with fixed steps; "adaptive"
-- renders the same selection stepping 2^level base steps in coarse blocks
-- (thesis eq. 3.26-3.27). Each is compared with the CPU reference (L0,
-- trilinear, double precision) of the same view: mean and 99th-percentile CIE76
-- Delta E; ms is the kernel's time (img.stats.ms.render), median of --runs
-- renders. Writes DIR/sampling.png (default out/figure-sampling): per dataset
-- the reference, the three renders and their Delta E heat maps (`lodcast diff
-- --heatmap`, 0..20), each labelled with its figures, which it also prints.
local format = string.format
local files = lodcast.files

local measure = dofile(lodcast.files.dirname(arg[0]) .. "/measure.lua")
local median = measure.median
local opt = {size = 384, reduction = 8, runs = 5, out = "out/figure-sampling"}
for _, a in ipairs(arg) do
  local key, value = a:match("^%-%-(%w+)=(.*)$")
  if not key or opt[key] == nil and key ~= "lodcast" then error("figure_sampling: bad argument " .. a, 0) end
  opt[key] = tonumber(value) or value
end
local lodcast_bin = opt.lodcast or os.getenv("LODCAST") or "build/lodcast"
files.mkdir(opt.out)

local BONSAI_TF = lodcast.tf{{0.00, 0, 0, 0, 0}, {0.12, 0.2, 0.5, 0.1, 0}, {0.25, 0.3, 0.7, 0.2, 0.1},
                             {0.45, 0.7, 0.5, 0.3, 0.5}, {1.00, 1, 1, 1, 0.9}}
local DATASETS = {
  {name = "ct-chest", input = "samples/data/ct-chest-256x256x133-u8/LIDC2.mha", tf = "ct-skin-bone",
   eye = {300, -820, 160}, up = {0, 0, 1}}, -- from the front (LPS: -y), a little to the left and above
  {name = "bonsai", input = "tests/data/bonsai-256-u8/bonsai.nii.gz", tf = BONSAI_TF, eye = {250, 520, 160},
   up = {0, 0, 1}},
}

-- Renders opts runs times; the last image and the median kernel ms.
local function timed(r, vol, opts)
  local ms, img = {}, nil
  for i = 1, opt.runs do
    if img then img:close() end
    img = assert(r:render(vol, opts))
    ms[i] = img.stats.ms.render
  end
  return img, median(ms)
end

local r = assert(lodcast.renderer{width = opt.size, height = opt.size})
print(format("figure 5.5: full, native and adaptive sampling, %dx%d, hybrid selection at %g:1, step 0.5, ii, "
  .. "kernel ms median of %d; device %s", opt.size, opt.size, opt.reduction, opt.runs, r.device))
print(format("%-9s %-9s %9s %9s %10s %12s", "dataset", "sampling", "ms", "samples", "dE76 mean", "dE76 p99"))
local tiles, labels = {}, {}
for _, d in ipairs(DATASETS) do
  local brick = format("%s/%s.lcv", opt.out, d.name)
  local vol = assert(files.prepped(d.input, brick))
  local c = measure.centre_radius(vol)
  local camera = lodcast.camera{eye = {c[1] + d.eye[1], c[2] + d.eye[2], c[3] + d.eye[3]}, target = c, up = d.up,
                                fov = 30}
  local full_mb = lodcast.select(vol, {camera = camera, tf = d.tf, width = opt.size, height = opt.size,
                                       policy = "fixed", level = 0}).bytes / 2 ^ 20
  local lod = {policy = "hybrid", threshold = 0, budget_mb = full_mb / opt.reduction}
  local ref = assert(lodcast.reference(vol, {camera = camera, tf = d.tf, width = opt.size, height = opt.size}))
  local ref_path = format("%s/%s_reference.png", opt.out, d.name)
  assert(ref:save(ref_path))
  local row = {ref}
  local row_labels = {d.name .. " reference"}
  local heat = {}
  for _, s in ipairs{{"full", {level = 0}}, {"native", {lod = lod}}, {"adaptive", {lod = lod, adaptive = true}}} do
    local opts = {camera = camera, tf = d.tf}
    for k, v in pairs(s[2]) do opts[k] = v end
    local img, ms = timed(r, vol, opts)
    local path = format("%s/%s_%s.png", opt.out, d.name, s[1])
    assert(img:save(path))
    local e = lodcast.diff(img, ref).de76
    local heat_path = format("%s/%s_%s_heat.png", opt.out, d.name, s[1])
    assert(os.execute(format("%s diff %s %s --heatmap %s --max 20 > /dev/null", files.shell_quote(lodcast_bin),
      files.shell_quote(path), files.shell_quote(ref_path), files.shell_quote(heat_path))))
    print(format("%-9s %-9s %9.1f %9d %10.3f %12.3f", d.name, s[1], ms, img.stats.samples, e.mean, e.p99))
    row[#row + 1] = img
    row_labels[#row_labels + 1] = format("%s %.0f ms dE %.2f", s[1], ms, e.mean)
    heat[#heat + 1] = assert(lodcast.image.load(heat_path))
  end
  for i, img in ipairs(row) do
    tiles[#tiles + 1], labels[#labels + 1] = img, row_labels[i]
  end
  tiles[#tiles + 1], labels[#labels + 1] = lodcast.image.new(opt.size, opt.size, {1, 1, 1}), ""
  for i, img in ipairs(heat) do
    tiles[#tiles + 1], labels[#labels + 1] = img, "dE76 0..20 " .. ({"full", "native", "adaptive"})[i]
  end
  vol:close()
end
local sheet = lodcast.sheet{images = tiles, labels = labels, columns = 4, background = {1, 1, 1},
                            label_color = {0, 0, 0}, title = "full, native and adaptive sampling (thesis fig. 5.5)"}
local out = opt.out .. "/sampling.png"
assert(sheet:save(out))
print("wrote " .. out)
